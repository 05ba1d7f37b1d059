//! Where a generation's missing evaluations run: the local thread pool ([`local`], the
//! default) or a Slurm cluster ([`slurm`]). An executor only computes outcomes and hands each
//! one to the runner's [`Sink`] as soon as it has it; the runner checks and stores them the
//! same way whichever executor produced them, so the choice never changes a study's results.

pub mod batch;
pub mod flights;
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

/// One evaluation of a steady-state run: child `key` of the study, stored as (generation,
/// index).
#[derive(Debug, Clone)]
pub struct Job {
    pub key: u64,
    pub generation: u64,
    pub index: usize,
    pub candidate: Candidate,
}

/// The runner's side of a steady-state run: hands out the next children, integrates each
/// finished one at once.
pub trait StreamSink: Send {
    /// Up to `free` children to start now (fewer, or none, when the budget is spent).
    fn next_jobs(&mut self, free: usize) -> Result<Vec<Job>, StudyError>;
    /// Checks, stores and integrates the outcome of child `key` at once.
    fn deliver(&mut self, key: u64, outcome: Evaluated, wall_s: f64) -> Result<(), StudyError>;
    /// As [`Sink::stop_requested`].
    fn stop_requested(&mut self) -> Result<bool, StudyError>;
    /// As [`Sink::interrupted`].
    fn interrupted(&self) -> bool;
    /// The study database.
    fn store(&mut self) -> &mut dyn StudyStore;
}

/// A [`Sink`] over one job of a [`StreamSink`], for executors without their own streaming.
struct OneJob<'a> {
    inner: &'a mut dyn StreamSink,
    job: &'a Job,
    delivered: bool,
}

impl Sink for OneJob<'_> {
    fn deliver(&mut self, index: usize, outcome: Evaluated, wall_s: f64) -> Result<(), StudyError> {
        if self.delivered || index != self.job.index {
            return Ok(());
        }
        self.delivered = true;
        self.inner.deliver(self.job.key, outcome, wall_s)
    }
    fn is_missing(&self, index: usize) -> bool {
        !self.delivered && index == self.job.index
    }
    fn stop_requested(&mut self) -> Result<bool, StudyError> {
        self.inner.stop_requested()
    }
    fn interrupted(&self) -> bool {
        self.inner.interrupted()
    }
    fn store(&mut self) -> &mut dyn StudyStore {
        self.inner.store()
    }
}

/// Runs evaluations somewhere.
pub trait Executor {
    /// How many evaluations run at once in a steady-state run.
    fn slots(&self) -> usize {
        1
    }

    /// Runs a steady-state study: keeps up to [`Executor::slots`] children of `sink` in
    /// flight and delivers each as it finishes, until the sink has no more or asks to stop
    /// (the running ones are then delivered, or left to a resumed run).
    ///
    /// The default runs one child at a time through [`Executor::evaluate`] (one slot).
    fn evaluate_stream(
        &mut self,
        study: i64,
        population: usize,
        sink: &mut dyn StreamSink,
    ) -> Result<(), StudyError> {
        loop {
            if sink.stop_requested()? {
                return Ok(());
            }
            let Some(job) = sink.next_jobs(1)?.into_iter().next() else {
                return Ok(());
            };
            // A generation-sized slice with the child at its index (the others are never read).
            let candidates = vec![job.candidate.clone(); population];
            let missing = [job.index];
            let work = Work {
                study,
                generation: job.generation,
                missing: &missing,
                candidates: &candidates,
                prune: None,
            };
            let mut one = OneJob {
                inner: &mut *sink,
                job: &job,
                delivered: false,
            };
            self.evaluate(&work, &mut one)?;
            if !one.delivered {
                return Ok(());
            }
        }
    }

    /// Evaluates `work.missing`, delivering each outcome to `sink` as soon as it is known.
    /// Returns when all are delivered, or earlier (some undelivered) when the sink asks to stop.
    fn evaluate(&mut self, work: &Work<'_>, sink: &mut dyn Sink) -> Result<(), StudyError>;

    /// Whether the executor honours [`Work::prune`]. The runner never hands a pruning rule to
    /// one that does not: a study's rows must not depend on where it ran.
    fn prunes(&self) -> bool {
        false
    }
}
