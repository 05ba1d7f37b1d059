//! The executor a study runs on: the stored settings ([`ExecutorSettings`]) and the one place
//! that turns a user's choice — `study run`'s flags or `POST /api/studies`'s keys, which carry
//! the same names ([`ExecutorRequest`]) — into them, so the command line and the API accept and
//! refuse the same things with the same reasons.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use super::slurm::{SlurmSettings, sbatch_available};
use crate::error::StudyError;
use crate::persist::ExecutorRecords;
use crate::records::ExecutorRow;

/// The executor a study runs on, stored with the study (not in its configuration: it does
/// not take part in the results), so that a resume uses the same one.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ExecutorSettings {
    /// The local thread pool.
    #[default]
    Local,
    /// Job arrays on a Slurm cluster.
    Slurm(SlurmSettings),
}

impl ExecutorSettings {
    /// Whether a study on this executor prunes ([`crate::pruning`]), given what was asked
    /// (`None`: on wherever the executor can prune). The Slurm worker flies whole flights, so
    /// asking for pruning there is an error.
    pub fn pruning(&self, requested: Option<bool>) -> Result<bool, StudyError> {
        match (self, requested) {
            (Self::Local, r) => Ok(r.unwrap_or(true)),
            (Self::Slurm(_), Some(true)) => Err(StudyError::Setting {
                field: "pruning",
                value: "true".into(),
                reason: "the Slurm executor flies every evaluation in full (turn pruning off)"
                    .into(),
            }),
            (Self::Slurm(_), _) => Ok(false),
        }
    }

    /// `local` or `slurm`.
    pub fn kind(&self) -> &'static str {
        match self {
            Self::Local => "local",
            Self::Slurm(_) => "slurm",
        }
    }

    /// The executor stored with a study (the local pool when none is).
    pub fn load(store: &dyn ExecutorRecords, study: i64) -> Result<Self, StudyError> {
        let Some(row) = store.executor(study)? else {
            return Ok(Self::Local);
        };
        let what = || format!("study {study} executor settings");
        match row.kind.as_str() {
            "local" => Ok(Self::Local),
            "slurm" => Ok(Self::Slurm(
                serde_json::from_str(&row.settings_json).map_err(StudyError::json(what()))?,
            )),
            other => Err(StudyError::Inconsistent {
                study,
                reason: format!("unknown executor '{other}'"),
            }),
        }
    }

    /// Stores these settings with a study.
    pub fn save(&self, store: &dyn ExecutorRecords, study: i64) -> Result<(), StudyError> {
        let settings_json = match self {
            Self::Local => "{}".to_string(),
            Self::Slurm(s) => {
                serde_json::to_string(s).map_err(StudyError::json("Slurm settings"))?
            }
        };
        store.set_executor(
            study,
            &ExecutorRow {
                kind: self.kind().into(),
                settings_json,
            },
        )?;
        Ok(())
    }
}

/// Largest Slurm chunk, CPUs per task and retry count a study may ask for.
pub const MAX_SLURM_COUNT: u64 = 10_000;

/// Who asks: the command line may name files on this machine, a request over HTTP may not
/// (the server never reads or runs a path it was sent).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Origin {
    CommandLine,
    Http,
}

/// The executor options as a user gives them, each `None` when not given. The field names are
/// the API's keys; the command-line flags are the same with dashes (`slurm_chunk` →
/// `--slurm-chunk`).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ExecutorRequest {
    /// `local` (the default) or `slurm`.
    pub executor: Option<String>,
    /// Slurm partition; the cluster's default when not given.
    pub slurm_partition: Option<String>,
    /// Evaluations per array task (default 4).
    pub slurm_chunk: Option<u64>,
    /// CPUs per array task, also the worker's threads (default 1).
    pub slurm_cpus_per_task: Option<u64>,
    /// More sbatch arguments, split at white space.
    pub slurm_extra: Option<String>,
    /// How often a failed or vanished task is submitted again (default 3).
    pub slurm_retries: Option<u64>,
    /// The worker binary as the nodes see it (command line only; absolute).
    pub slurm_worker: Option<PathBuf>,
    /// Shared work directory (command line only; absolute).
    pub workdir: Option<PathBuf>,
}

/// Why an [`ExecutorRequest`] was refused, with the option at fault.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RequestError {
    /// The option, as an API key (`slurm_chunk`); [`RequestError::flag`] gives the flag.
    pub field: &'static str,
    pub problem: Problem,
}

/// What is wrong with an option.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Problem {
    /// A Slurm option given without the Slurm executor.
    NeedsSlurm,
    /// `executor` is neither `local` nor `slurm`.
    UnknownExecutor(String),
    /// The Slurm executor was asked for where `sbatch` is not on the PATH.
    NoSbatch,
    /// The value is out of range or malformed.
    Invalid(String),
}

impl RequestError {
    fn invalid(field: &'static str, reason: impl Into<String>) -> Self {
        Self {
            field,
            problem: Problem::Invalid(reason.into()),
        }
    }

    /// The option as a command-line flag (`--slurm-chunk`).
    pub fn flag(&self) -> String {
        format!("--{}", self.field.replace('_', "-"))
    }

    /// The message, naming options as `origin` does (flags, or API keys).
    pub fn message(&self, origin: Origin) -> String {
        let name = match origin {
            Origin::CommandLine => self.flag(),
            Origin::Http => self.field.to_string(),
        };
        match (&self.problem, origin) {
            (Problem::NeedsSlurm, Origin::CommandLine) => {
                format!("{name} needs --executor slurm")
            }
            (Problem::NeedsSlurm, Origin::Http) => format!("{name} needs \"executor\": \"slurm\""),
            (Problem::UnknownExecutor(kind), _) => {
                format!("{name}: unknown executor '{kind}' (expected local or slurm)")
            }
            (Problem::NoSbatch, _) => format!(
                "{name} slurm: sbatch is not on the PATH (run on a Slurm submit host, or see scripts/slurm.sh for a one-node test cluster)"
            ),
            (Problem::Invalid(reason), _) => format!("{name}: {reason}"),
        }
    }
}

impl ExecutorRequest {
    /// The Slurm options that were given, as API keys.
    fn slurm_options_given(&self) -> impl Iterator<Item = &'static str> + '_ {
        [
            ("slurm_partition", self.slurm_partition.is_some()),
            ("slurm_chunk", self.slurm_chunk.is_some()),
            ("slurm_cpus_per_task", self.slurm_cpus_per_task.is_some()),
            ("slurm_extra", self.slurm_extra.is_some()),
            ("slurm_retries", self.slurm_retries.is_some()),
            ("slurm_worker", self.slurm_worker.is_some()),
            ("workdir", self.workdir.is_some()),
        ]
        .into_iter()
        .filter_map(|(key, given)| given.then_some(key))
    }

    /// Checks the request and fills in the defaults. The checks, in order: the executor's
    /// name; Slurm options only with `slurm`; over HTTP no worker, work directory or sbatch
    /// argument naming a file; counts from 1 (retries from 0) to [`MAX_SLURM_COUNT`]; the
    /// partition and sbatch arguments ([`SlurmSettings::validate`]); the worker is a file;
    /// `sbatch` on the PATH.
    pub fn resolve(&self, origin: Origin) -> Result<ExecutorSettings, RequestError> {
        let kind = self.executor.as_deref().map(str::trim).unwrap_or("local");
        match kind {
            "local" => {
                if let Some(field) = self.slurm_options_given().next() {
                    return Err(RequestError {
                        field,
                        problem: Problem::NeedsSlurm,
                    });
                }
                return Ok(ExecutorSettings::Local);
            }
            "slurm" => {}
            other => {
                return Err(RequestError {
                    field: "executor",
                    problem: Problem::UnknownExecutor(other.to_string()),
                });
            }
        }
        let extra_args = self
            .slurm_extra
            .as_deref()
            .map(SlurmSettings::split_extra)
            .unwrap_or_default();
        if origin == Origin::Http {
            for (field, given) in [
                ("slurm_worker", self.slurm_worker.is_some()),
                ("workdir", self.workdir.is_some()),
            ] {
                if given {
                    return Err(RequestError::invalid(
                        field,
                        "paths are not accepted over HTTP (use the command line)",
                    ));
                }
            }
            if let Some(a) = extra_args.iter().find(|a| a.contains('/')) {
                return Err(RequestError::invalid(
                    "slurm_extra",
                    format!(
                        "'{a}': sbatch arguments naming files are not accepted over HTTP (use the command line)"
                    ),
                ));
            }
        }
        let count = |field: &'static str, value: Option<u64>, default: u64| {
            let n = value.unwrap_or(default);
            if n > MAX_SLURM_COUNT {
                return Err(RequestError::invalid(
                    field,
                    format!("{n} is more than {MAX_SLURM_COUNT}"),
                ));
            }
            Ok(n)
        };
        let defaults = SlurmSettings::default();
        let settings = SlurmSettings {
            partition: self
                .slurm_partition
                .as_deref()
                .map(str::trim)
                .filter(|p| !p.is_empty())
                .map(String::from),
            chunk: count("slurm_chunk", self.slurm_chunk, defaults.chunk as u64)? as usize,
            cpus_per_task: count(
                "slurm_cpus_per_task",
                self.slurm_cpus_per_task,
                defaults.cpus_per_task as u64,
            )? as usize,
            extra_args,
            workdir: self.workdir.clone(),
            worker: self.slurm_worker.clone(),
            retries: count("slurm_retries", self.slurm_retries, defaults.retries as u64)? as u32,
        };
        settings
            .validate()
            .map_err(|(field, reason)| RequestError::invalid(field, reason))?;
        if let Some(w) = &settings.worker
            && !w.is_file()
        {
            return Err(RequestError::invalid(
                "slurm_worker",
                format!("no such file {}", w.display()),
            ));
        }
        if !sbatch_available() {
            return Err(RequestError {
                field: "executor",
                problem: Problem::NoSbatch,
            });
        }
        Ok(ExecutorSettings::Slurm(settings))
    }
}
