//! Multi-objective optimisation, independent of what is optimised: search spaces, Pareto
//! utilities, quality indicators, a deterministic ask/tell NSGA-II, ZDT benchmark problems and
//! a generation loop for cheap objectives ([`minimize`]) and decision making on a front
//! ([`decision`]: knees, compromise programming, pseudo-weights). The co-design studies built
//! on it live in `jc-study`.

pub mod decision;
pub mod error;
pub mod hypervolume;
pub mod minimize;
pub mod nsga2;
mod operators;
pub mod pareto;
pub mod problems;
pub mod space;
pub mod steady;

pub use error::OptimizeError;
pub use hypervolume::{hypervolume_2d, igd};
pub use minimize::{RunResult, run, run_with_observer};
pub use nsga2::{Individual, Nsga2, Nsga2Settings, Ranking, rank};
pub use pareto::{
    Evaluation, constrained_dominates, constrained_non_dominated_sort, crowding_distance,
    dominates, fast_non_dominated_sort, non_dominated, sort_by_dominance,
};
pub use space::{Gene, GeneValue, Genome, SearchSpace};
