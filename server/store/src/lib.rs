//! SQLite persistence of co-design studies (WAL, versioned migrations): studies and their
//! configuration, the design set and clustering they search, every evaluation as soon as it
//! finishes, closed generations, flight logs recorded on demand, the Slurm tasks of a
//! study's generations, campaigns (the studies presets × seeds of one comparison) and the
//! stress tests of stored evaluations. It implements `jc-study`'s persistence interface
//! (`jc_study::persist`) and stores its plain records (re-exported here); one module per
//! table group.
//!
//! One process runs studies on a database at a time (it holds the [`RunnerLock`]); any number
//! of readers, and `study stop` from another terminal, work alongside it: in WAL mode readers
//! never block the writer and the writer never blocks readers.

mod campaigns;
mod clusterings;
mod db;
pub mod error;
mod evaluations;
mod flight_logs;
mod generations;
pub mod lock;
mod migrations;
pub mod paths;
mod persist;
mod slurm;
mod store;
mod stress_results;
mod studies;

/// The records, defined by the study's persistence interface.
pub use jc_study::records;

pub use error::StoreError;
pub use jc_study::PrunedBound;
pub use lock::{LockHolder, RunnerLock};
pub use migrations::SCHEMA_VERSION;
pub use paths::default_database_path;
pub use records::{
    CampaignRow, ClusteringRow, EvaluationRow, ExecutorRow, GenerationRow, NewCampaign,
    NewClustering, NewDesignSet, NewEvaluation, NewGeneration, NewStressResult, NewStudy,
    PopulationMember, SlurmTaskRow, SlurmTaskState, StressKey, StressResultRow, StudyProgress,
    StudyRow, StudyState,
};
pub use store::{DEFAULT_BUSY_TIMEOUT, Store, StoreOptions};
