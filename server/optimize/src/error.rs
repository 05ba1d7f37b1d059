//! Error type of the optimisation crate.

use thiserror::Error;

/// Everything that can go wrong when configuring or driving the optimiser.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum OptimizeError {
    /// The population size breaks NSGA-II's pairing (must be even and at least 4).
    #[error(
        "settings.population_size = {value}: must be even and >= 4 (pairs of parents, binary tournaments)"
    )]
    PopulationSize {
        /// The rejected value.
        value: usize,
    },
    /// A numeric setting is out of its allowed range.
    #[error("settings.{field} = {value}: {reason}")]
    Setting {
        /// Name of the setting.
        field: &'static str,
        /// The rejected value.
        value: f64,
        /// What the value must satisfy.
        reason: &'static str,
    },
    /// The search space has no genes.
    #[error("search space has no genes")]
    EmptySpace,
    /// A gene of the search space is ill-defined.
    #[error("search space gene {index}: {reason}")]
    Gene {
        /// Position of the gene.
        index: usize,
        /// What is wrong with it.
        reason: String,
    },
    /// A genome does not fit the search space.
    #[error("{what} {individual}: {reason}")]
    Genome {
        /// Which collection the genome belongs to ("population", "offspring", ...).
        what: &'static str,
        /// Position of the genome in that collection.
        individual: usize,
        /// What is wrong with it.
        reason: String,
    },
    /// An evaluation is unusable (non-finite objectives, negative violation, ...).
    #[error("{what} {individual}: evaluation {reason}")]
    Evaluation {
        /// Which collection the evaluation belongs to.
        what: &'static str,
        /// Position of the individual in that collection.
        individual: usize,
        /// What is wrong with it.
        reason: String,
    },
    /// A collection has the wrong number of elements.
    #[error("{what}: expected {expected} elements, got {got}")]
    Length {
        /// Which collection.
        what: &'static str,
        /// Required length.
        expected: usize,
        /// Actual length.
        got: usize,
    },
    /// A point of an indicator's input is malformed.
    #[error("{what} point {index}: {reason}")]
    Point {
        /// Which point set ("front", "reference_front", "points", "reference").
        what: &'static str,
        /// Position of the point.
        index: usize,
        /// What is wrong with it.
        reason: String,
    },
    /// Preference weights of a decision rule are unusable.
    #[error("weights: {reason}")]
    Weights {
        /// What is wrong with them.
        reason: String,
    },
}
