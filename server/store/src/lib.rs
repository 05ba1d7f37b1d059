//! SQLite persistence of co-design studies (WAL, versioned migrations): studies and their
//! configuration, the design set and clustering they search, every evaluation as soon as it
//! finishes, closed generations, and flight logs recorded on demand.
//!
//! One process runs studies on a database at a time (it holds the [`RunnerLock`]); any number
//! of readers, and `study stop` from another terminal, work alongside it: in WAL mode readers
//! never block the writer and the writer never blocks readers.

pub mod error;
pub mod lock;
mod migrations;
pub mod paths;
pub mod records;
mod store;

pub use error::StoreError;
pub use lock::{LockHolder, RunnerLock};
pub use migrations::SCHEMA_VERSION;
pub use paths::default_database_path;
pub use records::{
    ClusteringRow, EvaluationRow, GenerationRow, NewClustering, NewDesignSet, NewEvaluation,
    NewGeneration, NewStudy, PopulationMember, StudyProgress, StudyRow, StudyState,
};
pub use store::slurm::{ExecutorRow, SlurmTaskRow, SlurmTaskState};
pub use store::{DEFAULT_BUSY_TIMEOUT, Store, StoreOptions};
