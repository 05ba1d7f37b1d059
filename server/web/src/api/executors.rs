//! Where a study's evaluations run: `GET /api/executors` (what this server offers), the
//! executor keys of `POST /api/studies`, and the Slurm view of a study's detail.

use std::collections::BTreeMap;

use axum::Json;
use jc_store::{SlurmTaskRow, Store};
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

/// Largest Slurm chunk, CPUs per task and retry count a study may ask for.
const MAX_SLURM_COUNT: u64 = 10_000;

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

/// The executor of a `POST /api/studies` body (local when `executor` is absent). The work
/// directory is the default next to the database and the worker is this server's binary:
/// the server never takes paths from a request, and sbatch arguments naming files are refused.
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
        let n = v
            .as_u64()
            .filter(|n| *n <= MAX_SLURM_COUNT)
            .ok_or_else(|| {
                ApiError::invalid(
                    key,
                    format!("{key} must be an integer from 0 to {MAX_SLURM_COUNT}, not {v}"),
                )
            })?;
        Ok(Some(n))
    };
    let kind = string("executor")?.unwrap_or_else(|| "local".into());
    let slurm_keys: Vec<&str> = EXECUTOR_KEYS[1..]
        .iter()
        .copied()
        .filter(|k| get(k).is_some())
        .collect();
    match kind.as_str() {
        "local" => {
            if let Some(k) = slurm_keys.first() {
                return Err(ApiError::invalid(
                    *k,
                    format!("{k} needs \"executor\": \"slurm\""),
                ));
            }
            Ok(ExecutorSettings::Local)
        }
        "slurm" => {
            if !sbatch_available() {
                return Err(ApiError::invalid(
                    "executor",
                    "the Slurm executor needs sbatch on the server's PATH, and it is not there",
                ));
            }
            let defaults = SlurmSettings::default();
            let extra = string("slurm_extra")?
                .map(|e| SlurmSettings::split_extra(&e))
                .unwrap_or_default();
            if let Some(a) = extra.iter().find(|a| a.contains('/')) {
                return Err(ApiError::invalid(
                    "slurm_extra",
                    format!(
                        "'{a}': sbatch arguments naming files are not accepted over HTTP (use the command line)"
                    ),
                ));
            }
            let settings = SlurmSettings {
                partition: string("slurm_partition")?.filter(|p| !p.is_empty()),
                chunk: count("slurm_chunk")?.map_or(defaults.chunk, |n| n as usize),
                cpus_per_task: count("slurm_cpus_per_task")?
                    .map_or(defaults.cpus_per_task, |n| n as usize),
                extra_args: extra,
                workdir: None,
                worker: None,
                retries: count("slurm_retries")?.map_or(defaults.retries, |n| n as u32),
            };
            settings.validate().map_err(|(field, reason)| {
                ApiError::invalid(field, format!("{field}: {reason}"))
            })?;
            Ok(ExecutorSettings::Slurm(settings))
        }
        other => Err(ApiError::invalid(
            "executor",
            format!("unknown executor '{other}' (expected local or slurm)"),
        )),
    }
}

/// What a study's detail says about its executor.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ExecutorView {
    pub kind: &'static str,
    /// The Slurm options (Slurm studies only).
    pub slurm: Option<SlurmSettings>,
    /// The array tasks of the latest generation that went to Slurm.
    pub slurm_generation: Option<u64>,
    /// Its job ids (a re-submitted task is in a job of its own).
    pub slurm_jobs: Vec<String>,
    pub slurm_tasks: Vec<SlurmTaskRow>,
    /// How many of those tasks are in each state (`pending`, `running`, `ingested`, …).
    pub slurm_task_states: BTreeMap<String, usize>,
}

/// The executor view of study `id`.
pub fn executor_view(store: &Store, id: i64) -> Result<ExecutorView, ApiError> {
    let settings = ExecutorSettings::load(store, id)?;
    let tasks = store.slurm_tasks(id, None)?;
    let generation = tasks.iter().map(|t| t.generation).max();
    let tasks: Vec<SlurmTaskRow> = tasks
        .into_iter()
        .filter(|t| Some(t.generation) == generation)
        .collect();
    let mut jobs: Vec<String> = tasks.iter().filter_map(|t| t.job_id.clone()).collect();
    jobs.sort_by_key(|j| (j.len(), j.clone()));
    jobs.dedup();
    let mut states = BTreeMap::new();
    for t in &tasks {
        *states.entry(t.state.to_string()).or_insert(0) += 1;
    }
    Ok(ExecutorView {
        kind: settings.kind(),
        slurm: match settings {
            ExecutorSettings::Slurm(s) => Some(s),
            ExecutorSettings::Local => None,
        },
        slurm_generation: generation,
        slurm_jobs: jobs,
        slurm_tasks: tasks,
        slurm_task_states: states,
    })
}
