//! The Slurm executor: a generation's missing evaluations as one job array.
//!
//! The missing evaluations' flights ([`crate::executor::flights`]: one per evaluation, or one
//! per (evaluation, scenario) of a robust study) are cut into chunks of `chunk` flights; chunk `c` is written as
//! `chunk-c.json` in the generation's folder of the shared work directory and evaluated by
//! array task `c` (`jetcodesign evaluate --batch chunk-c.json --out chunk-c.out.json`). The
//! runner follows the array (`squeue`), ingests each results file as soon as it appears (every
//! evaluation stored at once, as in a local run), submits failed or vanished tasks again (a new
//! array holding only their indices) up to `retries` times, and cancels the job (`scancel`) when
//! the study is stopped. An interrupted runner (Ctrl-C, a server shutting down) leaves the job
//! running instead, so that no work is lost: the resumed study re-attaches to it.
//!
//! Chunks, job ids and task states are kept in the database (`slurm_tasks`), so a runner that
//! restarts re-attaches to the tasks still queued or running, ingests the files they left, and
//! submits only what is missing. A robust evaluation is delivered once all its scenarios are in,
//! reduced in scenario order as the local evaluator reduces them. Results never depend on any of this: an outcome is stored only
//! for an index still missing, and it is the same outcome the local executor would compute.

mod chunks;
pub mod sbatch;
pub mod scheduler;
mod settings;
mod stream;

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use jc_design::digest::sha256_hex;

use super::batch::BatchSpec;
use super::flights::{FlightPlan, Reduction};
use super::{Executor, Sink, Work};
use crate::config::StudyConfig;
use crate::error::StudyError;
use crate::records::{SlurmTaskState, StudyRow};
pub use sbatch::{Sbatch, sbatch_available};
use scheduler::Scheduler;
pub use settings::SlurmSettings;

/// How the executor paces itself (the defaults suit a real cluster; tests with a fake
/// scheduler shorten them).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Polling {
    /// How often results files are looked for.
    pub file: Duration,
    /// How often the scheduler is asked about the tasks.
    pub queue: Duration,
    /// How long a task reported COMPLETED may take to show its results file (shared
    /// filesystems cache directory listings).
    pub file_grace: Duration,
    /// How long the scheduler may stay unreachable before the run fails.
    pub patience: Duration,
}

impl Default for Polling {
    fn default() -> Self {
        Self {
            file: Duration::from_millis(200),
            queue: Duration::from_secs(1),
            file_grace: Duration::from_secs(10),
            patience: Duration::from_secs(120),
        }
    }
}

/// Runs evaluations as Slurm job arrays.
pub struct SlurmExecutor {
    settings: SlurmSettings,
    batch: BatchSpec,
    /// How evaluations are numbered as flights (the array's tasks).
    flights: FlightPlan,
    worker: PathBuf,
    /// The robot record the workers rebuild the robot from (`None`: the built-in robot).
    robot_record: Option<PathBuf>,
    /// This study's folder in the work directory.
    dir: PathBuf,
    scheduler: Box<dyn Scheduler>,
    polling: Polling,
    log: Box<dyn FnMut(&str) + Send>,
    /// Steady-state tasks in flight.
    slots: usize,
}

impl SlurmExecutor {
    /// The executor of `study` (configuration `config`) in database `db`, on the cluster of
    /// the Slurm commands on the PATH.
    pub fn new(
        study: &StudyRow,
        config: &StudyConfig,
        settings: SlurmSettings,
        db: &Path,
    ) -> Result<Self, StudyError> {
        Self::with_scheduler(study, config, settings, db, Box::new(Sbatch))
    }

    /// The executor on another scheduler (a fake one in tests).
    pub fn with_scheduler(
        study: &StudyRow,
        config: &StudyConfig,
        settings: SlurmSettings,
        db: &Path,
        scheduler: Box<dyn Scheduler>,
    ) -> Result<Self, StudyError> {
        let fail = |message: String| StudyError::Slurm {
            study: study.id,
            message,
        };
        settings
            .validate()
            .map_err(|(field, reason)| fail(format!("{field}: {reason}")))?;
        let batch = BatchSpec::new(config, study.id)?;
        let worker = match &settings.worker {
            Some(w) => w.clone(),
            None => std::env::current_exe()
                .map_err(|e| fail(format!("cannot find the running binary: {e}")))?,
        };
        if !worker.is_file() {
            return Err(fail(format!(
                "the worker binary {} does not exist",
                worker.display()
            )));
        }
        let workdir = match &settings.workdir {
            Some(d) => d.clone(),
            None => {
                let mut name = db.as_os_str().to_owned();
                name.push(".slurm");
                PathBuf::from(name)
            }
        };
        // The folder name ties it to this very study (not another database's study `id`).
        // The first 4 bytes of the digest (8 hex digits).
        let digest = sha256_hex(format!("{}\n{}", study.created_at, study.config_json).as_bytes());
        let tag = &digest[..8];
        let dir = workdir.join(format!("study-{}-{tag}", study.id));
        std::fs::create_dir_all(&dir)
            .map_err(|e| fail(format!("cannot create {}: {e}", dir.display())))?;
        let dir = dir
            .canonicalize()
            .map_err(|e| fail(format!("{}: {e}", dir.display())))?;
        // A study of another robot than the built-in one hands its record to the workers, which
        // rebuild the robot from it and refuse changed files as the runner does.
        let robot_record = match &study.robot_json {
            Some(json) if !crate::runner::study_robot(study)?.source().is_builtin() => {
                let path = dir.join("robot.json");
                chunks::write_file(&path, json).map_err(fail)?;
                Some(path)
            }
            _ => None,
        };
        let mut scheduler = scheduler;
        let slots = scheduler
            .cpus(settings.partition.as_deref())
            .map_or(1, |cpus| (cpus / settings.cpus_per_task).max(1));
        Ok(Self {
            slots,
            settings,
            flights: FlightPlan::new(batch.robust()),
            batch,
            worker,
            dir,
            robot_record,
            scheduler,
            polling: Polling::default(),
            log: Box::new(|_| {}),
        })
    }

    /// Changes how often files and the scheduler are looked at.
    pub fn set_polling(&mut self, polling: Polling) {
        self.polling = polling;
    }

    /// Where notes such as "submitted job 12" go (nowhere by default).
    pub fn set_log(&mut self, log: Box<dyn FnMut(&str) + Send>) {
        self.log = log;
    }

    /// This study's folder in the work directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    fn generation_dir(&self, generation: u64) -> PathBuf {
        self.dir.join(format!("generation-{generation:04}"))
    }
}

impl Executor for SlurmExecutor {
    /// The partition's CPUs over the CPUs per task (1 when Slurm cannot say).
    fn slots(&self) -> usize {
        self.slots
    }

    fn evaluate_stream(
        &mut self,
        study: i64,
        _population: usize,
        sink: &mut dyn super::StreamSink,
    ) -> Result<(), StudyError> {
        self.stream(study, sink)
    }

    fn evaluate(&mut self, work: &Work<'_>, sink: &mut dyn Sink) -> Result<(), StudyError> {
        let study = work.study;
        let generation = work.generation;
        let fail = |message: String| StudyError::Slurm { study, message };
        let dir = self.generation_dir(generation);
        std::fs::create_dir_all(&dir)
            .map_err(|e| fail(format!("cannot create {}: {e}", dir.display())))?;
        let mut chunks = self.plan(work, sink)?;
        let mut reduction = Reduction::new(self.batch.robust());
        let mut last_queue: Option<Instant> = None;
        let mut unreachable_since: Option<Instant> = None;
        loop {
            if sink.stop_requested()? {
                if sink.interrupted() {
                    self.detach(work, &chunks);
                } else {
                    self.cancel(work, sink, &mut chunks)?;
                }
                // Whatever finished meanwhile is kept.
                self.ingest_ready(work, sink, &mut chunks, &dir, &mut reduction)?;
                return Ok(());
            }
            self.ingest_ready(work, sink, &mut chunks, &dir, &mut reduction)?;
            if chunks
                .iter()
                .all(|c| c.row.state == SlurmTaskState::Ingested)
            {
                return Ok(());
            }
            self.submit_needed(work, sink, &mut chunks, &dir)?;
            if last_queue.is_none_or(|t| t.elapsed() >= self.polling.queue) {
                last_queue = Some(Instant::now());
                let jobs: BTreeSet<String> = chunks
                    .iter()
                    .filter(|c| c.row.state.in_flight())
                    .filter_map(|c| c.row.job_id.clone())
                    .collect();
                if !jobs.is_empty() {
                    match self.scheduler.query(&jobs).map_err(fail)? {
                        Some(states) => {
                            unreachable_since = None;
                            self.follow(work, sink, &mut chunks, &dir, &states)?;
                        }
                        None => {
                            let since = *unreachable_since.get_or_insert_with(Instant::now);
                            if since.elapsed() > self.polling.patience {
                                return Err(fail(format!(
                                    "squeue has failed for {} s (is slurmctld reachable?); the tasks may still run: resume the study to re-attach",
                                    self.polling.patience.as_secs()
                                )));
                            }
                        }
                    }
                }
            }
            std::thread::sleep(self.polling.file);
        }
    }
}
