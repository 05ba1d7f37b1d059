//! Generation loop for the common case of a cheap, pure objective function.

use crate::error::OptimizeError;
use crate::nsga2::{Individual, Nsga2, Nsga2Settings};
use crate::pareto::Evaluation;
use crate::space::{Genome, SearchSpace};
use rayon::prelude::*;

/// Final state of a finished run.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RunResult {
    /// The last surviving population, best first.
    pub population: Vec<Individual>,
    /// Number of objective-function calls made.
    pub evaluations: usize,
}

/// Runs NSGA-II for `settings.generations` generations after the initial population.
///
/// Genomes are evaluated in parallel with rayon; results are collected in genome order,
/// so the outcome does not depend on the number of threads.
pub fn run<F>(
    problem: F,
    space: SearchSpace,
    settings: Nsga2Settings,
) -> Result<RunResult, OptimizeError>
where
    F: Fn(&Genome) -> Evaluation + Sync,
{
    run_with_observer(problem, space, settings, |_, _| {})
}

/// Like [`run`], calling `observe(generation, population)` after each generation closes
/// (generation 0 is the evaluated initial population).
pub fn run_with_observer<F, O>(
    problem: F,
    space: SearchSpace,
    settings: Nsga2Settings,
    mut observe: O,
) -> Result<RunResult, OptimizeError>
where
    F: Fn(&Genome) -> Evaluation + Sync,
    O: FnMut(usize, &[Individual]),
{
    let generations = settings.generations;
    let nsga2 = Nsga2::new(space, settings)?;
    let evaluate = |genomes: Vec<Genome>| -> Vec<Individual> {
        genomes
            .into_par_iter()
            .map(|genome| {
                let evaluation = problem(&genome);
                Individual { genome, evaluation }
            })
            .collect()
    };
    let mut evaluations = nsga2.settings().population_size;
    let mut population = evaluate(nsga2.initial_population());
    // Survival with no offspring only orders the initial population; it also validates it.
    population = nsga2.survive(population, Vec::new())?;
    observe(0, &population);
    for generation in 0..generations {
        let children = evaluate(nsga2.offspring(&population, generation as u64)?);
        evaluations += children.len();
        population = nsga2.survive(population, children)?;
        observe(generation + 1, &population);
    }
    Ok(RunResult {
        population,
        evaluations,
    })
}
