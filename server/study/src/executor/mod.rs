//! Where a generation's missing evaluations run: the local thread pool ([`local`], the
//! default) or a Slurm cluster ([`slurm`]). An executor only computes outcomes and hands each
//! one to the runner's [`Sink`] as soon as it has it; the runner checks and stores them the
//! same way whichever executor produced them, so the choice never changes a study's results.

pub mod batch;
pub mod local;
pub mod settings;
pub mod slurm;

use crate::error::StudyError;
use crate::evaluator::{Candidate, Evaluated};
use crate::persist::StudyStore;
use crate::pruning::PruneRule;

pub use local::LocalExecutor;
pub use settings::{ExecutorRequest, ExecutorSettings, Origin};
pub use slurm::{SlurmExecutor, SlurmSettings};

/// The evaluations one generation still needs.
#[derive(Debug, Clone, Copy)]
pub struct Work<'a> {
    pub study: i64,
    pub generation: u64,
    /// Indices (within the generation) without a stored evaluation, ascending.
    pub missing: &'a [usize],
    /// Every candidate of the generation, by index.
    pub candidates: &'a [Candidate],
    /// When set, flights that cannot survive selection are stopped early
    /// ([`crate::pruning`]); executors that cannot prune must refuse the work (see
    /// [`Executor::prunes`]).
    pub prune: Option<&'a PruneRule>,
}

/// The runner's side of an executor: stores outcomes, says when to stop.
pub trait Sink: Send {
    /// Checks and stores the outcome of evaluation `index` at once; an index that is not
    /// missing (stored earlier, or delivered twice) is ignored, so nothing is stored twice.
    fn deliver(&mut self, index: usize, outcome: Evaluated, wall_s: f64) -> Result<(), StudyError>;
    /// Whether evaluation `index` still has to be delivered.
    fn is_missing(&self, index: usize) -> bool;
    /// Whether the study should stop (Ctrl-C or its database stop flag); once true, stays true.
    fn stop_requested(&mut self) -> Result<bool, StudyError>;
    /// Whether the stop comes from the interrupt (Ctrl-C, a server shutting down: the runner
    /// goes away and the study is resumed later) rather than from the stop flag (the user
    /// stops the study). Remote work may be left running in the first case, to be picked up
    /// on resume; in the second it is cancelled.
    fn interrupted(&self) -> bool;
    /// The study database, for an executor's own records (e.g. Slurm job ids).
    fn store(&mut self) -> &mut dyn StudyStore;
}

/// Runs evaluations somewhere.
pub trait Executor {
    /// Evaluates `work.missing`, delivering each outcome to `sink` as soon as it is known.
    /// Returns when all are delivered, or earlier (some undelivered) when the sink asks to stop.
    fn evaluate(&mut self, work: &Work<'_>, sink: &mut dyn Sink) -> Result<(), StudyError>;

    /// Whether the executor honours [`Work::prune`]. The runner never hands a pruning rule to
    /// one that does not: a study's rows must not depend on where it ran.
    fn prunes(&self) -> bool {
        false
    }
}
