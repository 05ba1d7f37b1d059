//! Where a study's evaluations run: `GET /api/executors` (what this server offers), the
//! executor keys of `POST /api/studies`.

use axum::Json;
use jc_study::executor::settings::{ExecutorRequest, MAX_SLURM_COUNT, Origin};
use jc_study::executor::slurm::sbatch_available;
use jc_study::{ExecutorSettings, SlurmSettings};
use serde::Serialize;
use serde_json::{Map, Value};

use crate::error::ApiError;

/// The executor keys `POST /api/studies` accepts.
pub const EXECUTOR_KEYS: [&str; 6] = [
    "executor",
    "slurm_partition",
    "slurm_chunk",
    "slurm_cpus_per_task",
    "slurm_extra",
    "slurm_retries",
];

/// `GET /api/executors`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Executors {
    /// `local`, and `slurm` when `sbatch` is on this server's PATH.
    pub executors: Vec<&'static str>,
    pub slurm_available: bool,
    /// The Slurm options a study gets when it names none.
    pub slurm_defaults: SlurmSettings,
}

/// `GET /api/executors`: what the new-study form may offer.
pub async fn list() -> Json<Executors> {
    let slurm_available = sbatch_available();
    let mut executors = vec!["local"];
    if slurm_available {
        executors.push("slurm");
    }
    Json(Executors {
        executors,
        slurm_available,
        slurm_defaults: SlurmSettings::default(),
    })
}

/// The executor of a `POST /api/studies` body (local when `executor` is absent), checked by
/// the study's own [`ExecutorRequest::resolve`] as the command line's flags are: the work
/// directory is the default next to the database and the worker is this server's binary (the
/// server never takes paths from a request, and sbatch arguments naming files are refused).
pub fn parse_executor(body: &Map<String, Value>) -> Result<ExecutorSettings, ApiError> {
    let get = |key: &str| body.get(key).filter(|v| !v.is_null());
    let string = |key: &'static str| -> Result<Option<String>, ApiError> {
        match get(key) {
            None => Ok(None),
            Some(Value::String(s)) => Ok(Some(s.trim().to_string())),
            Some(v) => Err(ApiError::invalid(
                key,
                format!("{key} must be a string, not {v}"),
            )),
        }
    };
    let count = |key: &'static str| -> Result<Option<u64>, ApiError> {
        let Some(v) = get(key) else { return Ok(None) };
        v.as_u64().map(Some).ok_or_else(|| {
            ApiError::invalid(
                key,
                format!("{key} must be an integer from 0 to {MAX_SLURM_COUNT}, not {v}"),
            )
        })
    };
    let request = ExecutorRequest {
        executor: string("executor")?,
        slurm_partition: string("slurm_partition")?,
        slurm_chunk: count("slurm_chunk")?,
        slurm_cpus_per_task: count("slurm_cpus_per_task")?,
        slurm_extra: string("slurm_extra")?,
        slurm_retries: count("slurm_retries")?,
        slurm_worker: None,
        workdir: None,
    };
    request
        .resolve(Origin::Http)
        .map_err(|e| ApiError::invalid(e.field, e.message(Origin::Http)))
}
