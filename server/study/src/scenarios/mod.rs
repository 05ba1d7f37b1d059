//! Scenario sets and what is computed over them (`docs/scenarios.md`): a set names the
//! uncertainties of the plant a design meets (its jet, masses, sensors, air) with their
//! distributions, ranges and sources; a draw turns a set into N concrete scenarios by Latin
//! hypercube; the statistics summarise one objective over the scenarios that flew.
//!
//! - [`set`]: the set file (TOML), its checks and its content hash; the built-in `lab`.
//! - [`draw`]: N scenarios from a set, a count and a seed.
//! - [`statistics`]: mean, standard deviation, extremes and CVaR.
//! - [`stress`]: one design flown on every scenario of a draw, in parallel, and its statistics.
//! - [`stored`]: a stress test's result as answered and stored in the study database.

pub mod draw;
pub mod set;
pub mod statistics;
pub mod stored;
pub mod stress;

pub use draw::{MAX_SCENARIOS, Scenario, draw, draw_values};
pub use set::{BUILTIN_SETS, ScenarioSet};
pub use statistics::{DEFAULT_ALPHA, Summary, summarize};

/// Bad scenario input: a set file, a count, an α.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    #[error("{file}: {cause}")]
    Syntax { file: String, cause: String },
    #[error("{file}: {field}: {reason}")]
    Field {
        file: String,
        field: String,
        reason: String,
    },
    #[error("cannot read scenario set {file}: {cause}")]
    Read { file: String, cause: String },
    #[error("scenario set '{name}' is neither a built-in set ({builtin}) nor an existing file")]
    NoSuchSet { name: String, builtin: String },
    #[error("scenario count {count} must be 1 to {max}")]
    Count { count: usize, max: usize },
    #[error("scenario {index} is not in a draw of {count} (indices 0 to {})", count.saturating_sub(1))]
    Index { index: usize, count: usize },
    #[error("CVaR alpha {0} must be in (0, 1]")]
    Alpha(f64),
    #[error("thread pool: {0}")]
    Threads(String),
}
