//! What a study needs from its database, as traits over plain records ([`crate::records`]):
//! the runner, the executors and the reports are written against these, and `jc-store`
//! implements them over SQLite. The split follows the tables: the study rows and the basis
//! they search ([`StudyRecords`]), evaluations, closed generations and flight logs
//! ([`EvaluationRecords`]), where evaluations run ([`ExecutorRecords`]), and the stress tests
//! of stored evaluations ([`StressRecords`]).
//!
//! Every method fails with a [`PersistError`], which wraps the backend's own error so a caller
//! that knows the backend (the web layer mapping "no such study" to 404) can look inside.

use std::error::Error;
use std::fmt;
use std::path::Path;

use crate::records::{
    ClusteringRow, EvaluationRow, ExecutorRow, GenerationRow, NewClustering, NewDesignSet,
    NewEvaluation, NewGeneration, NewStressResult, NewStudy, SlurmTaskRow, SlurmTaskState,
    StressKey, StressResultRow, StudyProgress, StudyRow, StudyState,
};

/// A failure of the study database, whatever implements it.
#[derive(Debug)]
pub struct PersistError(Box<dyn Error + Send + Sync + 'static>);

impl PersistError {
    /// Wraps a backend's error.
    pub fn new(source: impl Error + Send + Sync + 'static) -> Self {
        Self(Box::new(source))
    }

    /// The backend's error, if it is an `E`.
    pub fn downcast_ref<E: Error + 'static>(&self) -> Option<&E> {
        self.0.downcast_ref()
    }

    /// The backend's error by value, if it is an `E` (else `self` back).
    pub fn downcast<E: Error + 'static>(self) -> Result<E, Self> {
        self.0.downcast().map(|e| *e).map_err(Self)
    }
}

impl fmt::Display for PersistError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        // Transparent: the backend's message already names the database and the record.
        self.0.fmt(f)
    }
}

impl Error for PersistError {
    fn source(&self) -> Option<&(dyn Error + 'static)> {
        self.0.source()
    }
}

/// Shorthand for the traits' results.
pub type PersistResult<T> = Result<T, PersistError>;

/// Studies and the design basis (design set, clustering) they search.
pub trait StudyRecords {
    /// Records the design set and clustering (reusing identical ones) and creates a `queued`
    /// study on them, atomically; returns the study id.
    fn create_study(
        &mut self,
        design_set: &NewDesignSet,
        clustering: &NewClustering,
        study: &NewStudy,
    ) -> PersistResult<i64>;
    /// One study (an unknown id is an error).
    fn study(&self, id: i64) -> PersistResult<StudyRow>;
    /// Marks a study running under process `pid` and clears its stop request and error.
    fn mark_running(&self, id: i64, pid: u32) -> PersistResult<()>;
    /// Sets a study's state (and error text, for `failed`).
    fn set_state(&self, id: i64, state: StudyState, error: Option<&str>) -> PersistResult<()>;
    /// Records why a study finishes early (its stop rule fired); the runner then marks it
    /// finished. Cleared when the study is marked running.
    fn set_finish_reason(&self, id: i64, reason: &str) -> PersistResult<()>;
    /// Whether a stop was requested (by another process, e.g. `study stop`).
    fn stop_requested(&self, id: i64) -> PersistResult<bool>;
    /// Fixes the hypervolume reference point; one already fixed is kept. Returns the point in force.
    fn fix_reference_point(&self, id: i64, point: [f64; 2]) -> PersistResult<[f64; 2]>;
    /// How far a study has come.
    fn progress(&self, id: i64) -> PersistResult<StudyProgress>;
    /// A clustering with its design set.
    fn clustering(&self, id: i64) -> PersistResult<ClusteringRow>;
}

/// Evaluations, closed generations and replay logs.
pub trait EvaluationRecords {
    /// Records a finished evaluation; returns its id. A second one for the same
    /// (study, generation, index) is refused.
    fn insert_evaluation(&mut self, evaluation: &NewEvaluation) -> PersistResult<i64>;
    /// Every evaluation of a study, by generation then index.
    fn evaluations(&self, study: i64) -> PersistResult<Vec<EvaluationRow>>;
    /// The evaluations of one generation of a study, by index.
    fn generation_evaluations(
        &self,
        study: i64,
        generation: u64,
    ) -> PersistResult<Vec<EvaluationRow>>;
    /// One evaluation (an unknown id is an error).
    fn evaluation(&self, id: i64) -> PersistResult<EvaluationRow>;
    /// Records a closed generation; one already recorded is kept. Returns whether it was written.
    fn close_generation(&self, generation: &NewGeneration) -> PersistResult<bool>;
    /// The closed generations of a study, in order.
    fn generations(&self, study: i64) -> PersistResult<Vec<GenerationRow>>;
    /// Stores (or replaces) the flight log of an evaluation.
    fn put_flight_log(&self, evaluation: i64, format: &str, data: &[u8]) -> PersistResult<()>;
    /// The stored flight log of an evaluation as (format, data), if one was recorded.
    fn flight_log(&self, evaluation: i64) -> PersistResult<Option<(String, Vec<u8>)>>;
    /// Records child `child` of a steady-state study with its genome when it is submitted
    /// (the same child again with the same genome is accepted and changes nothing).
    fn record_submission(&self, study: i64, child: u64, genes_json: &str) -> PersistResult<()> {
        let _ = (study, child, genes_json);
        Err(PersistError::new(std::io::Error::other(
            "this study database cannot hold steady-state studies",
        )))
    }
    /// The submitted children of a steady-state study as (child, genes JSON), in child order.
    fn submissions(&self, study: i64) -> PersistResult<Vec<(u64, String)>> {
        let _ = study;
        Ok(Vec::new())
    }
}

/// Where a study's evaluations run, and the Slurm array tasks of its generations.
pub trait ExecutorRecords {
    /// Records (or replaces) the executor a study runs on.
    fn set_executor(&self, study: i64, executor: &ExecutorRow) -> PersistResult<()>;
    /// The executor a study runs on; `None` for the default (the local thread pool).
    fn executor(&self, study: i64) -> PersistResult<Option<ExecutorRow>>;
    /// Defines new chunks of a generation (state `new`), all or none.
    fn define_slurm_tasks(
        &mut self,
        study: i64,
        generation: u64,
        chunks: &[(u32, Vec<usize>)],
    ) -> PersistResult<()>;
    /// Records that `chunks` of a generation were submitted as job array `job_id`.
    fn record_slurm_submission(
        &mut self,
        study: i64,
        generation: u64,
        chunks: &[u32],
        job_id: &str,
    ) -> PersistResult<()>;
    /// Records a chunk's new state (and what Slurm last said); `failed` counts one failure.
    fn update_slurm_task(
        &self,
        study: i64,
        generation: u64,
        chunk: u32,
        state: SlurmTaskState,
        slurm_state: Option<&str>,
        failed: bool,
    ) -> PersistResult<()>;
    /// The chunks of one generation of a study (every generation with `None`), by
    /// generation then chunk.
    fn slurm_tasks(&self, study: i64, generation: Option<u64>) -> PersistResult<Vec<SlurmTaskRow>>;
}

/// The stress tests of stored evaluations (`docs/scenarios.md`). The defaults are those of a
/// database that keeps none: nothing stored, and recording refused.
pub trait StressRecords {
    /// Records a finished stress test. One already stored under the same key is kept (the
    /// flights are deterministic, so it is the same result). Returns the stored row's id and
    /// whether this call wrote it.
    fn insert_stress_result(&self, result: &NewStressResult) -> PersistResult<(i64, bool)> {
        let _ = result;
        Err(PersistError::new(std::io::Error::other(
            "this study database cannot hold stress results",
        )))
    }
    /// The stress test stored under `key`, if any.
    fn stress_result(&self, key: &StressKey) -> PersistResult<Option<StressResultRow>> {
        let _ = key;
        Ok(None)
    }
    /// The stress tests of evaluation `evaluation` of study `study`, oldest first.
    fn stress_results(&self, study: i64, evaluation: i64) -> PersistResult<Vec<StressResultRow>> {
        let _ = (study, evaluation);
        Ok(Vec::new())
    }
}

/// A whole study database.
pub trait StudyStore:
    StudyRecords + EvaluationRecords + ExecutorRecords + StressRecords + Send
{
    /// Where the database lives (messages, the runner lock, the Slurm work directory that
    /// defaults to `<database>.slurm` next to it).
    fn location(&self) -> &Path;
}

/// Proof that this process is the only runner of a database (`jc-store`'s runner lock).
pub trait RunnerLease {
    /// Whether the lease is the one of the database at `location`.
    fn covers(&self, location: &Path) -> bool;
    /// What the lease is, for messages (e.g. the lock file).
    fn describe(&self) -> String;
}
