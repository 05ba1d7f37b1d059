//! Steady-state NSGA-II: the (μ + 1) variant of [`Nsga2`] for asynchronous evaluation. One
//! child is bred at a time from the current population ([`Nsga2::breed_one`]) and, once
//! evaluated, joins it; the pool of μ + 1 is then reduced back to μ by dropping the individual
//! NSGA-II's own truncation would drop ([`Nsga2::reduce_index`]): the last front, and in it the
//! smallest crowding distance (the later one among ties, as [`Nsga2::survive`]'s stable sort).
//!
//! Randomness: child number `birth` (0, 1, …) draws from stream [`STEADY_STREAM_BASE`] +
//! `birth` of the seed, disjoint from the generational streams, so the only state to replay is
//! the population, which the integration sequence rebuilds.

use std::collections::HashSet;

use rand::RngExt;

use crate::error::OptimizeError;
use crate::nsga2::{Individual, MAX_REJECTIONS_PER_MEMBER, Nsga2, rank, tournament};
use crate::operators::{crossover, mutate};
use crate::pareto::Evaluation;
use crate::space::Genome;

/// First random stream of the steady-state children (generational runs use 0 ..= generations).
pub const STEADY_STREAM_BASE: u64 = 1 << 40;

impl Nsga2 {
    /// Index (in `pool`, μ + 1 individuals) of the one the (μ + 1 → μ) reduction drops: the
    /// one [`Nsga2::survive`] would leave out of `pool`, by constrained non-domination rank,
    /// then crowding distance, then position.
    pub fn reduce_index(&self, pool: &[Individual]) -> Result<usize, OptimizeError> {
        let mu = self.settings().population_size;
        if pool.len() != mu + 1 {
            return Err(OptimizeError::Length {
                what: "steady-state pool",
                expected: mu + 1,
                got: pool.len(),
            });
        }
        self.check_individuals(pool, "steady-state pool")?;
        let evaluations: Vec<Evaluation> = pool.iter().map(|p| p.evaluation.clone()).collect();
        let ranking = rank(&evaluations);
        let last = ranking.fronts.last().ok_or(OptimizeError::Length {
            what: "steady-state pool fronts",
            expected: 1,
            got: 0,
        })?;
        // `survive` sorts a front by decreasing crowding, stably, and cuts at the end: the
        // dropped one has the smallest crowding, the largest index among equals.
        let mut worst = last[0];
        for &i in &last[1..] {
            if ranking.crowding[i] <= ranking.crowding[worst] {
                worst = i;
            }
        }
        Ok(worst)
    }

    /// Reduces `pool` (μ + 1) to μ in place, keeping the order of the others; returns the
    /// dropped individual.
    pub fn reduce(&self, pool: &mut Vec<Individual>) -> Result<Individual, OptimizeError> {
        let i = self.reduce_index(pool)?;
        Ok(pool.remove(i))
    }

    /// Child number `birth` of the steady-state run, bred from the evaluated `population` (μ):
    /// two binary tournaments (by constrained domination, then crowding) on uniformly drawn
    /// positions, SBX and mutation as in [`Nsga2::offspring`]; the first of the two children
    /// is kept. With duplicate elimination, a child equal to a member of `population` or of
    /// `pending` (bred, not yet evaluated) is drawn again (at most 100 × μ times).
    pub fn breed_one(
        &self,
        population: &[Individual],
        pending: &[Genome],
        birth: u64,
    ) -> Result<Genome, OptimizeError> {
        let mu = self.settings().population_size;
        if population.len() != mu {
            return Err(OptimizeError::Length {
                what: "population",
                expected: mu,
                got: population.len(),
            });
        }
        self.check_individuals(population, "population")?;
        for (i, g) in pending.iter().enumerate() {
            self.space().check_genome(g, "pending", i)?;
        }
        let evaluations: Vec<Evaluation> =
            population.iter().map(|p| p.evaluation.clone()).collect();
        let ranking = rank(&evaluations);
        let variation = self.variation();
        let mut rng = self.stream(STEADY_STREAM_BASE.saturating_add(birth));
        let seen: HashSet<Vec<u64>> = population
            .iter()
            .map(|p| p.genome.key())
            .chain(pending.iter().map(Genome::key))
            .collect();
        let mut rejections = 0;
        loop {
            let mut winners = [0usize; 2];
            for w in &mut winners {
                let a = rng.random_range(0..mu);
                let b = rng.random_range(0..mu);
                *w = tournament(a, b, &evaluations, &ranking, &mut rng);
            }
            let (mut child, _) = crossover(
                self.space(),
                &population[winners[0]].genome,
                &population[winners[1]].genome,
                &variation,
                &mut rng,
            );
            mutate(self.space(), &mut child, &variation, &mut rng);
            if !self.settings().eliminate_duplicates
                || !seen.contains(&child.key())
                || rejections >= MAX_REJECTIONS_PER_MEMBER * mu
            {
                return Ok(child);
            }
            rejections += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nsga2::Nsga2Settings;
    use crate::space::{Gene, GeneValue, SearchSpace};

    fn nsga2(mu: usize) -> Nsga2 {
        let space = SearchSpace::new(vec![Gene::Real {
            low: 0.0,
            high: 1.0,
        }]);
        Nsga2::new(
            space,
            Nsga2Settings {
                population_size: mu,
                seed: 5,
                ..Nsga2Settings::default()
            },
        )
        .unwrap()
    }

    fn ind(x: f64, objectives: Option<[f64; 2]>, violation: f64) -> Individual {
        Individual {
            genome: Genome {
                values: vec![GeneValue::Real(x)],
            },
            evaluation: match objectives {
                Some(o) => Evaluation::feasible(o.to_vec()),
                None => Evaluation::infeasible(violation),
            },
        }
    }

    /// The individual `survive` leaves out of pool[..μ] + pool[μ..].
    fn left_out_by_survive(n: &Nsga2, pool: &[Individual]) -> usize {
        let mu = pool.len() - 1;
        let kept = n.survive(pool[..mu].to_vec(), pool[mu..].to_vec()).unwrap();
        let mut used = vec![false; pool.len()];
        for k in kept {
            let i = (0..pool.len()).find(|&i| !used[i] && pool[i] == k).unwrap();
            used[i] = true;
        }
        used.iter().position(|u| !u).unwrap()
    }

    #[test]
    fn the_dominated_point_is_dropped() {
        // Front 0: (0,4) (1,2) (4,0) and (2,1); (3,3) is dominated by (1,2) and (2,1).
        let n = nsga2(4);
        let pool = vec![
            ind(0.1, Some([0.0, 4.0]), 0.0),
            ind(0.2, Some([3.0, 3.0]), 0.0),
            ind(0.3, Some([1.0, 2.0]), 0.0),
            ind(0.4, Some([4.0, 0.0]), 0.0),
            ind(0.5, Some([2.0, 1.0]), 0.0),
        ];
        assert_eq!(n.reduce_index(&pool).unwrap(), 1);
        assert_eq!(left_out_by_survive(&n, &pool), 1);
    }

    #[test]
    fn the_most_crowded_point_of_a_single_front_is_dropped() {
        // One front on the line f0 + f1 = 10. Extremes get infinite crowding; the interior
        // crowding (range-normalised, 2 objectives of range 10) of x is
        // (f0(next) - f0(prev)) / 10 + (f1(prev) - f1(next)) / 10 = 2 (gap) / 10:
        // at 1: (2 - 0) -> 0.4; at 2: (5 - 1) -> 0.8; at 5: (10 - 2) -> 1.6. Drop f0 = 1.
        let n = nsga2(4);
        let pool = vec![
            ind(0.1, Some([0.0, 10.0]), 0.0),
            ind(0.2, Some([5.0, 5.0]), 0.0),
            ind(0.3, Some([10.0, 0.0]), 0.0),
            ind(0.4, Some([2.0, 8.0]), 0.0),
            ind(0.5, Some([1.0, 9.0]), 0.0),
        ];
        assert_eq!(n.reduce_index(&pool).unwrap(), 4);
        assert_eq!(left_out_by_survive(&n, &pool), 4);
    }

    #[test]
    fn infeasible_goes_first_worst_violation_then_later_position() {
        let n = nsga2(4);
        let mut pool = vec![
            ind(0.1, Some([1.0, 1.0]), 0.0),
            ind(0.2, None, 0.5),
            ind(0.3, Some([0.0, 2.0]), 0.0),
            ind(0.4, None, 2.0),
            ind(0.5, None, 0.7),
        ];
        assert_eq!(n.reduce_index(&pool).unwrap(), 3);
        assert_eq!(left_out_by_survive(&n, &pool), 3);
        // Equal worst violations: the later one goes (survive's stable order).
        pool[1] = ind(0.2, None, 2.0);
        assert_eq!(n.reduce_index(&pool).unwrap(), 3);
        assert_eq!(left_out_by_survive(&n, &pool), 3);
        let dropped = n.reduce(&mut pool).unwrap();
        assert_eq!(dropped.genome.values, vec![GeneValue::Real(0.4)]);
        assert_eq!(pool.len(), 4);
        assert!(n.reduce_index(&pool).is_err());
    }

    #[test]
    fn reduction_agrees_with_survive_on_random_pools() {
        use rand::SeedableRng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        for mu in [4usize, 6, 10] {
            let n = nsga2(mu);
            for _ in 0..300 {
                let pool: Vec<Individual> = (0..=mu)
                    .map(|i| {
                        let x = i as f64 / (mu + 1) as f64;
                        if rng.random_bool(0.15) {
                            // Coarse violations, so that ties happen.
                            ind(x, None, rng.random_range(1..4) as f64)
                        } else {
                            // A coarse grid, so that duplicates and ties happen too.
                            let a = rng.random_range(0..6) as f64;
                            let b = rng.random_range(0..6) as f64;
                            ind(x, Some([a, b]), 0.0)
                        }
                    })
                    .collect();
                assert_eq!(
                    n.reduce_index(&pool).unwrap(),
                    left_out_by_survive(&n, &pool),
                    "{pool:?}"
                );
            }
        }
    }

    #[test]
    fn breeding_is_seeded_by_birth_and_avoids_duplicates() {
        let n = nsga2(4);
        let population = vec![
            ind(0.1, Some([0.0, 4.0]), 0.0),
            ind(0.4, Some([1.0, 2.0]), 0.0),
            ind(0.6, Some([2.0, 1.0]), 0.0),
            ind(0.9, None, 1.0),
        ];
        let a = n.breed_one(&population, &[], 7).unwrap();
        assert_eq!(a, n.breed_one(&population, &[], 7).unwrap());
        let b = n.breed_one(&population, &[], 8).unwrap();
        assert_ne!(a, b);
        // A pending genome equal to the child forces a redraw.
        let c = n
            .breed_one(&population, std::slice::from_ref(&a), 7)
            .unwrap();
        assert_ne!(a, c);
        for g in [&a, &b, &c] {
            n.space().check_genome(g, "child", 0).unwrap();
            assert!(population.iter().all(|p| p.genome != *g));
        }
        assert!(n.breed_one(&population[..3], &[], 0).is_err());
    }
}
