//! What the Slurm executor needs from a batch scheduler — submit a job array, ask for the
//! states of its tasks, cancel tasks — as a trait, so that the executor's state machine runs
//! against the real cluster ([`Sbatch`](super::sbatch::Sbatch)) or a fake one in tests.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt;
use std::path::Path;

/// A job (or array task) state, as Slurm names it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum JobState {
    Pending,
    Configuring,
    Running,
    Completing,
    Suspended,
    Requeued,
    Completed,
    Failed,
    Cancelled,
    Timeout,
    NodeFail,
    OutOfMemory,
    Preempted,
    BootFail,
    Deadline,
    Revoked,
    SpecialExit,
    /// A state this build does not know (treated as waiting).
    Other(String),
}

/// Slurm's names of the known states.
const NAMES: [(&str, JobState); 17] = [
    ("PENDING", JobState::Pending),
    ("CONFIGURING", JobState::Configuring),
    ("RUNNING", JobState::Running),
    ("COMPLETING", JobState::Completing),
    ("SUSPENDED", JobState::Suspended),
    ("REQUEUED", JobState::Requeued),
    ("COMPLETED", JobState::Completed),
    ("FAILED", JobState::Failed),
    ("CANCELLED", JobState::Cancelled),
    ("TIMEOUT", JobState::Timeout),
    ("NODE_FAIL", JobState::NodeFail),
    ("OUT_OF_MEMORY", JobState::OutOfMemory),
    ("PREEMPTED", JobState::Preempted),
    ("BOOT_FAIL", JobState::BootFail),
    ("DEADLINE", JobState::Deadline),
    ("REVOKED", JobState::Revoked),
    ("SPECIAL_EXIT", JobState::SpecialExit),
];

impl JobState {
    /// The state named `name` (`RUNNING`, `CANCELLED`, …); `squeue` may append a reason
    /// (`CANCELLED by 0`), which is ignored.
    pub fn parse(name: &str) -> Self {
        let word = name.split_whitespace().next().unwrap_or("");
        NAMES
            .iter()
            .find(|(n, _)| *n == word)
            .map(|(_, s)| s.clone())
            .unwrap_or_else(|| Self::Other(word.to_string()))
    }

    /// Slurm's name of the state (what is stored with a task).
    pub fn name(&self) -> &str {
        match self {
            Self::Other(s) => s,
            known => NAMES
                .iter()
                .find(|(_, s)| s == known)
                .map_or("", |(n, _)| n),
        }
    }

    /// Whether the task has ended (successfully or not).
    pub fn is_terminal(&self) -> bool {
        matches!(
            self,
            Self::Completed
                | Self::Failed
                | Self::Cancelled
                | Self::Timeout
                | Self::NodeFail
                | Self::OutOfMemory
                | Self::Preempted
                | Self::BootFail
                | Self::Deadline
                | Self::Revoked
                | Self::SpecialExit
        )
    }

    /// Whether the task holds a node (running or finishing).
    pub fn is_running(&self) -> bool {
        matches!(self, Self::Running | Self::Completing)
    }
}

impl fmt::Display for JobState {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// One array task, as `scancel` names it (`JOB_TASK`).
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub struct TaskId {
    pub job: String,
    pub task: u32,
}

impl fmt::Display for TaskId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}_{}", self.job, self.task)
    }
}

/// What the scheduler reports for one record.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TaskStatus {
    pub state: JobState,
    /// The job's name, checked by the executor: a controller started afresh numbers its jobs
    /// from 1 again, so an id alone may name another job.
    pub name: String,
}

/// Records by (job id, array index). Index `None` is an array's own record, which alone stands
/// for tasks cancelled while pending.
pub type QueueStates = BTreeMap<(String, Option<u32>), TaskStatus>;

/// One job array to submit: `script` run once per index of `tasks`, with the array index in
/// `$SLURM_ARRAY_TASK_ID`, in folder `dir`, its output in `dir/chunk-%a.job-%A.log`.
#[derive(Debug, Clone, Copy)]
pub struct ArrayJob<'a> {
    pub name: &'a str,
    pub dir: &'a Path,
    pub script: &'a Path,
    pub tasks: &'a [u32],
    pub cpus_per_task: usize,
    pub partition: Option<&'a str>,
    /// More submission options, passed as given.
    pub extra_args: &'a [String],
}

/// A batch scheduler holding job arrays. Errors are messages for the user.
pub trait Scheduler: Send {
    /// Submits an array; returns its job id.
    fn submit(&mut self, job: &ArrayJob<'_>) -> Result<String, String>;
    /// The records of the tasks of `jobs`; a task missing from the answer is not known to the
    /// scheduler (any more). `Ok(None)`: the scheduler could not be asked this time.
    fn query(&mut self, jobs: &BTreeSet<String>) -> Result<Option<QueueStates>, String>;
    /// Cancels these tasks.
    fn cancel(&mut self, tasks: &[TaskId]) -> Result<(), String>;
    /// CPUs of `partition` (the default one when `None`), the steady-state runner's budget of
    /// tasks in flight; `None` when the scheduler cannot say.
    fn cpus(&mut self, partition: Option<&str>) -> Option<usize> {
        let _ = partition;
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn states_parse_and_print_back() {
        for (name, state) in &NAMES {
            assert_eq!(JobState::parse(name), *state);
            assert_eq!(state.name(), *name);
        }
        assert_eq!(JobState::parse("CANCELLED by 1000"), JobState::Cancelled);
        assert_eq!(
            JobState::parse("RESV_DEL_HOLD"),
            JobState::Other("RESV_DEL_HOLD".into())
        );
        assert_eq!(JobState::Other("X".into()).to_string(), "X");
        let terminal = NAMES.iter().filter(|(_, s)| s.is_terminal()).count();
        assert_eq!(terminal, 11);
        assert!(!JobState::Other("X".into()).is_terminal());
        assert!(JobState::Completing.is_running() && !JobState::Pending.is_running());
    }
}
