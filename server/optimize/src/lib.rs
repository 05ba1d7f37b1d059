//! NSGA-II multi-objective optimisation for co-design studies: Pareto utilities,
//! quality indicators, a deterministic ask/tell NSGA-II, ZDT benchmark problems, and the
//! persisted, resumable co-design studies built on them.

pub mod error;
pub mod hypervolume;
pub mod nsga2;
mod operators;
pub mod pareto;
pub mod problems;
pub mod runner;
pub mod space;
pub mod study;

pub use error::OptimizeError;
pub use hypervolume::{hypervolume_2d, igd};
pub use nsga2::{Individual, Nsga2, Nsga2Settings, Ranking, rank};
pub use pareto::{
    Evaluation, constrained_dominates, constrained_non_dominated_sort, crowding_distance,
    dominates, fast_non_dominated_sort, non_dominated, sort_by_dominance,
};
pub use runner::{RunResult, run, run_with_observer};
pub use space::{Gene, GeneValue, Genome, SearchSpace};
