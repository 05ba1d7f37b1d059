//! NSGA-II (Deb et al. 2002) with an ask/tell interface: the caller evaluates genomes
//! (in parallel, in any order) and hands the evaluations back.
//!
//! Randomness: the initial population draws from stream 0 of a ChaCha8 generator seeded
//! with `settings.seed`, and the offspring of generation `g` from stream `g + 1`. Nothing
//! else is random, so a study stopped anywhere resumes bit-identically from (seed,
//! generation, population) alone; no generator state needs saving.

use crate::error::OptimizeError;
use crate::operators::{Variation, crossover, mutate};
use crate::pareto::{
    Evaluation, constrained_dominates, constrained_non_dominated_sort, crowding_distance,
};
use crate::space::{Genome, SearchSpace};
use rand::seq::SliceRandom;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::HashSet;

/// NSGA-II parameters; every field has the default of Deb's paper (and pymoo).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Nsga2Settings {
    /// Individuals per generation (μ = λ); even and >= 4.
    pub population_size: usize,
    /// Generations after the initial population (used by [`crate::minimize::run`]).
    pub generations: usize,
    /// Seed of every random choice.
    pub seed: u64,
    /// Probability that a pair of parents is crossed over (else copied).
    pub crossover_probability: f64,
    /// SBX distribution index η_c.
    pub sbx_eta: f64,
    /// Probability that SBX touches a given real variable of a crossed pair.
    pub sbx_variable_probability: f64,
    /// Probability that the two SBX children exchange a variable.
    pub sbx_swap_probability: f64,
    /// Polynomial mutation distribution index η_m.
    pub mutation_eta: f64,
    /// Probability that an offspring is considered for mutation at all (1 in Deb's
    /// original; pymoo's default polynomial mutation uses 0.9).
    pub mutation_individual_probability: f64,
    /// Per-gene mutation probability of an offspring considered for mutation; `None`
    /// means 1 / number of genes.
    pub mutation_probability: Option<f64>,
    /// Re-draw offspring identical to a parent or to an earlier offspring (saves evaluations).
    pub eliminate_duplicates: bool,
}

impl Default for Nsga2Settings {
    fn default() -> Self {
        Self {
            population_size: 100,
            generations: 200,
            seed: 0,
            crossover_probability: 0.9,
            sbx_eta: 15.0,
            sbx_variable_probability: 0.5,
            sbx_swap_probability: 0.5,
            mutation_eta: 20.0,
            mutation_individual_probability: 1.0,
            mutation_probability: None,
            eliminate_duplicates: true,
        }
    }
}

impl Nsga2Settings {
    /// Checks every field's range.
    pub fn validate(&self) -> Result<(), OptimizeError> {
        if self.population_size < 4 || !self.population_size.is_multiple_of(2) {
            return Err(OptimizeError::PopulationSize {
                value: self.population_size,
            });
        }
        let probabilities = [
            ("crossover_probability", Some(self.crossover_probability)),
            (
                "sbx_variable_probability",
                Some(self.sbx_variable_probability),
            ),
            ("sbx_swap_probability", Some(self.sbx_swap_probability)),
            (
                "mutation_individual_probability",
                Some(self.mutation_individual_probability),
            ),
            ("mutation_probability", self.mutation_probability),
        ];
        for (field, value) in probabilities {
            if let Some(value) = value
                && !(0.0..=1.0).contains(&value)
            {
                return Err(OptimizeError::Setting {
                    field,
                    value,
                    reason: "must be a probability in [0, 1]",
                });
            }
        }
        for (field, value) in [
            ("sbx_eta", self.sbx_eta),
            ("mutation_eta", self.mutation_eta),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(OptimizeError::Setting {
                    field,
                    value,
                    reason: "distribution index must be finite and >= 0",
                });
            }
        }
        Ok(())
    }
}

/// A genome with its evaluation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Individual {
    /// The candidate.
    pub genome: Genome,
    /// Its objectives and constraint violation.
    pub evaluation: Evaluation,
}

/// Non-domination rank (0 = best front) and crowding distance of each individual.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Ranking {
    /// Front index per individual.
    pub rank: Vec<usize>,
    /// Crowding distance per individual within its front (0 for infeasible fronts).
    pub crowding: Vec<f64>,
    /// The fronts as index lists, best first.
    pub fronts: Vec<Vec<usize>>,
}

/// Ranks evaluations by constrained non-dominated sorting and crowding distance.
///
/// Infeasible fronts (equal violation) get crowding 0: their objectives are not consulted.
pub fn rank(evaluations: &[Evaluation]) -> Ranking {
    let fronts = constrained_non_dominated_sort(evaluations);
    let mut rank = vec![0; evaluations.len()];
    let mut crowding = vec![0.0; evaluations.len()];
    let objectives: Vec<Vec<f64>> = evaluations.iter().map(|e| e.objectives.clone()).collect();
    for (r, front) in fronts.iter().enumerate() {
        for &i in front {
            rank[i] = r;
        }
        // Feasible points always precede infeasible ones, so a front is all one or the other.
        if evaluations[front[0]].is_feasible() {
            for (&i, d) in front.iter().zip(crowding_distance(&objectives, front)) {
                crowding[i] = d;
            }
        }
    }
    Ranking {
        rank,
        crowding,
        fronts,
    }
}

/// Rejected offspring allowed per population member before duplicates are accepted, so
/// tiny categorical spaces cannot loop forever.
pub(crate) const MAX_REJECTIONS_PER_MEMBER: usize = 100;

/// A configured NSGA-II optimiser; holds no mutable state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Nsga2 {
    space: SearchSpace,
    settings: Nsga2Settings,
}

impl Nsga2 {
    /// Validates the space and settings.
    pub fn new(space: SearchSpace, settings: Nsga2Settings) -> Result<Self, OptimizeError> {
        space.validate()?;
        settings.validate()?;
        Ok(Self { space, settings })
    }

    /// The search space.
    pub fn space(&self) -> &SearchSpace {
        &self.space
    }

    /// The settings.
    pub fn settings(&self) -> &Nsga2Settings {
        &self.settings
    }

    /// Per-gene mutation probability in force (the setting, or 1 / number of genes).
    pub fn mutation_probability(&self) -> f64 {
        self.settings
            .mutation_probability
            .unwrap_or(1.0 / self.space.len() as f64)
    }

    /// The random stream of a stage: 0 for the initial population, g + 1 for generation g's offspring.
    pub(crate) fn stream(&self, stream: u64) -> ChaCha8Rng {
        let mut rng = ChaCha8Rng::seed_from_u64(self.settings.seed);
        rng.set_stream(stream);
        rng
    }

    /// The initial population: a Latin hypercube sample of `population_size` genomes.
    pub fn initial_population(&self) -> Vec<Genome> {
        self.space
            .latin_hypercube(self.settings.population_size, &mut self.stream(0))
    }

    /// Offspring (`population_size` genomes) bred from the evaluated `population` of
    /// generation `generation` (0 = the initial population): binary tournaments by
    /// constrained domination then crowding, crossover, mutation.
    ///
    /// The population's order is part of the input (tournaments draw positions): keep the
    /// order returned by [`Nsga2::initial_population`] / [`Nsga2::survive`] when storing it.
    pub fn offspring(
        &self,
        population: &[Individual],
        generation: u64,
    ) -> Result<Vec<Genome>, OptimizeError> {
        let mu = self.settings.population_size;
        if population.len() != mu {
            return Err(OptimizeError::Length {
                what: "population",
                expected: mu,
                got: population.len(),
            });
        }
        self.check_individuals(population, "population")?;
        let evaluations: Vec<Evaluation> =
            population.iter().map(|p| p.evaluation.clone()).collect();
        let ranking = rank(&evaluations);
        let variation = self.variation();
        let mut rng = self.stream(generation.saturating_add(1));

        let mut seen: HashSet<Vec<u64>> = population.iter().map(|p| p.genome.key()).collect();
        let mut children = Vec::with_capacity(mu);
        let mut pool: Vec<usize> = Vec::new();
        let mut rejections = 0;
        while children.len() < mu {
            // Two shuffled copies of the population feed the tournaments, so every
            // individual enters exactly two per pair of copies (Deb's scheme).
            if pool.len() < 4 {
                for _ in 0..2 {
                    let mut copy: Vec<usize> = (0..mu).collect();
                    copy.shuffle(&mut rng);
                    pool.extend(copy);
                }
            }
            let mut winners = [0usize; 2];
            for w in &mut winners {
                let a = pool.pop().unwrap_or(0);
                let b = pool.pop().unwrap_or(0);
                *w = tournament(a, b, &evaluations, &ranking, &mut rng);
            }
            let (c1, c2) = crossover(
                &self.space,
                &population[winners[0]].genome,
                &population[winners[1]].genome,
                &variation,
                &mut rng,
            );
            for mut child in [c1, c2] {
                mutate(&self.space, &mut child, &variation, &mut rng);
                if children.len() == mu {
                    break;
                }
                let fresh = seen.insert(child.key());
                if fresh
                    || !self.settings.eliminate_duplicates
                    || rejections >= MAX_REJECTIONS_PER_MEMBER * mu
                {
                    children.push(child);
                } else {
                    rejections += 1;
                }
            }
        }
        Ok(children)
    }

    /// Elitist (μ+λ) survival: the best `population_size` of parents and offspring by
    /// constrained non-domination rank, then crowding distance; returned best first.
    pub fn survive(
        &self,
        parents: Vec<Individual>,
        offspring: Vec<Individual>,
    ) -> Result<Vec<Individual>, OptimizeError> {
        let mu = self.settings.population_size;
        self.check_individuals(&parents, "parents")?;
        self.check_individuals(&offspring, "offspring")?;
        let mut pool = parents;
        pool.extend(offspring);
        if pool.len() < mu {
            return Err(OptimizeError::Length {
                what: "parents + offspring",
                expected: mu,
                got: pool.len(),
            });
        }
        let evaluations: Vec<Evaluation> = pool.iter().map(|p| p.evaluation.clone()).collect();
        let ranking = rank(&evaluations);
        let mut chosen: Vec<usize> = Vec::with_capacity(mu);
        for front in &ranking.fronts {
            let mut front = front.clone();
            // Larger crowding first; the stable sort keeps index order among ties.
            front.sort_by(|&a, &b| ranking.crowding[b].total_cmp(&ranking.crowding[a]));
            let room = mu - chosen.len();
            chosen.extend(front.into_iter().take(room));
            if chosen.len() == mu {
                break;
            }
        }
        let mut slots: Vec<Option<Individual>> = pool.into_iter().map(Some).collect();
        Ok(chosen.into_iter().filter_map(|i| slots[i].take()).collect())
    }

    pub(crate) fn variation(&self) -> Variation {
        Variation {
            crossover_probability: self.settings.crossover_probability,
            sbx_eta: self.settings.sbx_eta,
            sbx_variable_probability: self.settings.sbx_variable_probability,
            sbx_swap_probability: self.settings.sbx_swap_probability,
            mutation_eta: self.settings.mutation_eta,
            mutation_individual_probability: self.settings.mutation_individual_probability,
            mutation_probability: self.mutation_probability(),
        }
    }

    /// Checks genomes fit the space and evaluations are usable and consistent.
    pub(crate) fn check_individuals(
        &self,
        individuals: &[Individual],
        what: &'static str,
    ) -> Result<(), OptimizeError> {
        let mut n_objectives: Option<usize> = None;
        for (i, ind) in individuals.iter().enumerate() {
            self.space.check_genome(&ind.genome, what, i)?;
            let e = &ind.evaluation;
            let fail = |reason: String| OptimizeError::Evaluation {
                what,
                individual: i,
                reason,
            };
            if !(e.violation.is_finite() && e.violation >= 0.0) {
                return Err(fail(format!(
                    "violation {} must be finite and >= 0",
                    e.violation
                )));
            }
            if !e.is_feasible() {
                continue;
            }
            if e.objectives.is_empty() {
                return Err(fail("is feasible but has no objectives".into()));
            }
            if let Some(v) = e.objectives.iter().find(|v| !v.is_finite()) {
                return Err(fail(format!(
                    "objective {v} is not finite (mark failed candidates infeasible instead)"
                )));
            }
            match n_objectives {
                None => n_objectives = Some(e.objectives.len()),
                Some(n) if n != e.objectives.len() => {
                    return Err(fail(format!(
                        "has {} objectives, earlier feasible individuals have {n}",
                        e.objectives.len()
                    )));
                }
                Some(_) => {}
            }
        }
        Ok(())
    }
}

/// Binary tournament: the constrained-dominating one wins, else the less crowded, else a coin.
pub(crate) fn tournament(
    a: usize,
    b: usize,
    evaluations: &[Evaluation],
    ranking: &Ranking,
    rng: &mut ChaCha8Rng,
) -> usize {
    if constrained_dominates(&evaluations[a], &evaluations[b]) {
        return a;
    }
    if constrained_dominates(&evaluations[b], &evaluations[a]) {
        return b;
    }
    let (ca, cb) = (ranking.crowding[a], ranking.crowding[b]);
    if ca > cb {
        a
    } else if cb > ca {
        b
    } else if rng.random_bool(0.5) {
        a
    } else {
        b
    }
}
