//! The Slurm executor: a generation's missing evaluations as one job array.
//!
//! The missing indices are cut into chunks of `chunk` evaluations; chunk `c` is written as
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
//! submits only what is missing. Results never depend on any of this: an outcome is stored only
//! for an index still missing, and it is the same outcome the local executor would compute.

pub mod sbatch;
pub mod scheduler;
mod settings;

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use sha2::{Digest, Sha256};

use super::batch::{BatchSpec, Expected, label, read_results};
use super::{Executor, Sink, Work};
use crate::config::StudyConfig;
use crate::error::StudyError;
use crate::protocol::{ARRAY_TASK_ID, WorkerFiles, worker_command_line};
use crate::records::{SlurmTaskRow, SlurmTaskState, StudyRow};
pub use sbatch::{Sbatch, sbatch_available};
use scheduler::{ArrayJob, JobState, QueueStates, Scheduler, TaskId};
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

/// A chunk as followed by the runner.
struct Chunk {
    row: SlurmTaskRow,
    /// When the scheduler first said COMPLETED while no results file was there.
    completed_without_file: Option<Instant>,
}

/// Runs evaluations as Slurm job arrays.
pub struct SlurmExecutor {
    settings: SlurmSettings,
    batch: BatchSpec,
    worker: PathBuf,
    /// The robot record the workers rebuild the robot from (`None`: the built-in robot).
    robot_record: Option<PathBuf>,
    /// This study's folder in the work directory.
    dir: PathBuf,
    scheduler: Box<dyn Scheduler>,
    polling: Polling,
    log: Box<dyn FnMut(&str) + Send>,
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
        let digest = Sha256::digest(format!("{}\n{}", study.created_at, study.config_json));
        let tag: String = digest[..4].iter().map(|b| format!("{b:02x}")).collect();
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
                jc_design::io::write_atomic(&path, json.as_bytes())
                    .map_err(|e| fail(format!("cannot write {}: {e}", path.display())))?;
                Some(path)
            }
            _ => None,
        };
        Ok(Self {
            settings,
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

/// The batch file of a chunk (`chunk` a number, or the shell's [`ARRAY_TASK_ID`]).
fn batch_path(dir: &str, chunk: impl std::fmt::Display) -> String {
    format!("{dir}/chunk-{chunk}.json")
}

/// The results file the worker writes for a chunk.
fn results_path(dir: &str, chunk: impl std::fmt::Display) -> String {
    format!("{dir}/chunk-{chunk}.out.json")
}

/// [`results_path`] of a numbered chunk in `dir`.
fn results_file(dir: &Path, chunk: u32) -> PathBuf {
    PathBuf::from(results_path(&dir.display().to_string(), chunk))
}

/// The name of the job arrays of a generation; checked when following a job, since a
/// controller started afresh numbers its jobs from 1 again.
fn job_name(study: i64, generation: u64) -> String {
    format!("jc-study{study}-gen{generation}")
}

impl Executor for SlurmExecutor {
    fn evaluate(&mut self, work: &Work<'_>, sink: &mut dyn Sink) -> Result<(), StudyError> {
        let study = work.study;
        let generation = work.generation;
        let fail = |message: String| StudyError::Slurm { study, message };
        let dir = self.generation_dir(generation);
        std::fs::create_dir_all(&dir)
            .map_err(|e| fail(format!("cannot create {}: {e}", dir.display())))?;
        let mut chunks = self.plan(work, sink)?;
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
                self.ingest_ready(work, sink, &mut chunks, &dir)?;
                return Ok(());
            }
            self.ingest_ready(work, sink, &mut chunks, &dir)?;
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

impl SlurmExecutor {
    /// The chunks of a generation: those stored by an earlier run (re-attached) that still
    /// hold a missing index, and new ones for the missing indices no chunk holds.
    fn plan(&mut self, work: &Work<'_>, sink: &mut dyn Sink) -> Result<Vec<Chunk>, StudyError> {
        let stored = sink
            .store()
            .slurm_tasks(work.study, Some(work.generation))?;
        let mut covered = BTreeSet::new();
        let mut next = 0;
        let mut chunks = Vec::new();
        for row in stored {
            next = next.max(row.chunk + 1);
            if !row.indices.iter().any(|&i| sink.is_missing(i)) {
                if row.state != SlurmTaskState::Ingested {
                    sink.store().update_slurm_task(
                        work.study,
                        work.generation,
                        row.chunk,
                        SlurmTaskState::Ingested,
                        None,
                        false,
                    )?;
                }
                continue;
            }
            covered.extend(row.indices.iter().copied());
            let mut row = row;
            if row.state == SlurmTaskState::Ingested {
                // Stored as ingested yet an index is missing (its rows were removed): run again.
                row.state = SlurmTaskState::New;
            }
            chunks.push(Chunk {
                row,
                completed_without_file: None,
            });
        }
        let uncovered: Vec<usize> = work
            .missing
            .iter()
            .copied()
            .filter(|i| !covered.contains(i))
            .collect();
        if !uncovered.is_empty() {
            let defined: Vec<(u32, Vec<usize>)> = uncovered
                .chunks(self.settings.chunk)
                .enumerate()
                .map(|(k, c)| (next + k as u32, c.to_vec()))
                .collect();
            sink.store()
                .define_slurm_tasks(work.study, work.generation, &defined)?;
            let rows = sink
                .store()
                .slurm_tasks(work.study, Some(work.generation))?;
            let fresh: BTreeSet<u32> = defined.iter().map(|(c, _)| *c).collect();
            chunks.extend(
                rows.into_iter()
                    .filter(|r| fresh.contains(&r.chunk))
                    .map(|row| Chunk {
                        row,
                        completed_without_file: None,
                    }),
            );
        }
        if chunks.iter().any(|c| c.row.state.in_flight()) {
            let jobs: BTreeSet<&str> = chunks
                .iter()
                .filter(|c| c.row.state.in_flight())
                .filter_map(|c| c.row.job_id.as_deref())
                .collect();
            let jobs: Vec<&str> = jobs.into_iter().collect();
            (self.log)(&format!(
                "generation {}: re-attaching to Slurm job {}",
                work.generation,
                jobs.join(", ")
            ));
        }
        Ok(chunks)
    }

    /// Ingests the results file of every chunk that has one.
    fn ingest_ready(
        &mut self,
        work: &Work<'_>,
        sink: &mut dyn Sink,
        chunks: &mut [Chunk],
        dir: &Path,
    ) -> Result<(), StudyError> {
        for c in chunks.iter_mut() {
            if c.row.state == SlurmTaskState::Ingested {
                continue;
            }
            let path = results_file(dir, c.row.chunk);
            let text = match std::fs::read_to_string(&path) {
                Ok(t) => t,
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => continue,
                Err(e) => {
                    return Err(StudyError::Slurm {
                        study: work.study,
                        message: format!("cannot read {}: {e}", path.display()),
                    });
                }
            };
            let expected: Vec<Expected<'_>> = c
                .row
                .indices
                .iter()
                .map(|&index| Expected {
                    index,
                    label: label(work.study, work.generation, index),
                    candidate: &work.candidates[index],
                })
                .collect();
            match read_results(&text, &expected) {
                Ok(outcomes) => {
                    for (index, outcome, wall_s) in outcomes {
                        sink.deliver(index, outcome, wall_s)?;
                    }
                    c.row.state = SlurmTaskState::Ingested;
                    sink.store().update_slurm_task(
                        work.study,
                        work.generation,
                        c.row.chunk,
                        SlurmTaskState::Ingested,
                        None,
                        false,
                    )?;
                }
                Err(reason) => {
                    // Not this chunk's results (a stale file, or written by another version):
                    // set it aside and evaluate the chunk again.
                    let aside = path.with_extension("rejected.json");
                    let _ = std::fs::rename(&path, &aside);
                    (self.log)(&format!(
                        "generation {}: ignoring {} ({reason}); moved to {}",
                        work.generation,
                        path.display(),
                        aside.display()
                    ));
                    if !c.row.state.in_flight() {
                        c.row.state = SlurmTaskState::Lost;
                        c.row.failures += 1;
                        sink.store().update_slurm_task(
                            work.study,
                            work.generation,
                            c.row.chunk,
                            SlurmTaskState::Lost,
                            None,
                            true,
                        )?;
                    }
                }
            }
        }
        Ok(())
    }

    /// Submits, as one job array, every chunk that has to run (new, failed, lost, cancelled).
    fn submit_needed(
        &mut self,
        work: &Work<'_>,
        sink: &mut dyn Sink,
        chunks: &mut [Chunk],
        dir: &Path,
    ) -> Result<(), StudyError> {
        let fail = |message: String| StudyError::Slurm {
            study: work.study,
            message,
        };
        let due: Vec<usize> = (0..chunks.len())
            .filter(|&k| {
                matches!(
                    chunks[k].row.state,
                    SlurmTaskState::New
                        | SlurmTaskState::Failed
                        | SlurmTaskState::Lost
                        | SlurmTaskState::Cancelled
                )
            })
            .collect();
        if due.is_empty() {
            return Ok(());
        }
        for &k in &due {
            let c = &chunks[k].row;
            if c.failures > self.settings.retries {
                return Err(fail(format!(
                    "array task {} of generation {} (evaluations {:?}) failed {} times (last Slurm state {}); see {}",
                    c.chunk,
                    work.generation,
                    c.indices,
                    c.failures,
                    c.slurm_state.as_deref().unwrap_or("unknown"),
                    dir.join(format!(
                        "chunk-{}.job-{}.log",
                        c.chunk,
                        c.job_id.as_deref().unwrap_or("?")
                    ))
                    .display()
                )));
            }
            let requests: Vec<_> = c
                .indices
                .iter()
                .map(|&i| {
                    self.batch
                        .request(label(work.study, work.generation, i), &work.candidates[i])
                })
                .collect();
            let text = self.batch.batch_text(&requests)?;
            let path = PathBuf::from(batch_path(&dir.display().to_string(), c.chunk));
            jc_design::io::write_atomic(&path, text.as_bytes())
                .map_err(|e| fail(format!("cannot write {}: {e}", path.display())))?;
        }
        let script = dir.join("task.sh");
        let dir_text = dir.display().to_string();
        let text = format!(
            "#!/bin/sh\n# One array task of a jetcodesign study: evaluates chunk {ARRAY_TASK_ID} of this folder.\n{}\n",
            worker_command_line(
                &self.worker,
                &WorkerFiles {
                    batch: &batch_path(&dir_text, ARRAY_TASK_ID),
                    out: &results_path(&dir_text, ARRAY_TASK_ID),
                    robot_record: self.robot_record.as_deref(),
                },
                self.settings.cpus_per_task,
            )
        );
        jc_design::io::write_atomic(&script, text.as_bytes())
            .map_err(|e| fail(format!("cannot write {}: {e}", script.display())))?;
        let ids: Vec<u32> = due.iter().map(|&k| chunks[k].row.chunk).collect();
        let name = job_name(work.study, work.generation);
        let job = self
            .scheduler
            .submit(&ArrayJob {
                name: &name,
                dir,
                script: &script,
                tasks: &ids,
                cpus_per_task: self.settings.cpus_per_task,
                partition: self.settings.partition.as_deref(),
                extra_args: &self.settings.extra_args,
            })
            .map_err(fail)?;
        sink.store()
            .record_slurm_submission(work.study, work.generation, &ids, &job)?;
        for &k in &due {
            let row = &mut chunks[k].row;
            row.job_id = Some(job.clone());
            row.state = SlurmTaskState::Pending;
            row.slurm_state = None;
            row.submissions += 1;
            chunks[k].completed_without_file = None;
        }
        (self.log)(&format!(
            "generation {}: submitted Slurm job {job} ({} array task{} of up to {} evaluation{})",
            work.generation,
            ids.len(),
            if ids.len() == 1 { "" } else { "s" },
            self.settings.chunk,
            if self.settings.chunk == 1 { "" } else { "s" },
        ));
        Ok(())
    }

    /// Updates the in-flight chunks from Slurm's view; a task that ended without results
    /// becomes failed (or lost, when Slurm forgot it), to be submitted again.
    fn follow(
        &mut self,
        work: &Work<'_>,
        sink: &mut dyn Sink,
        chunks: &mut [Chunk],
        dir: &Path,
        states: &QueueStates,
    ) -> Result<(), StudyError> {
        let name = job_name(work.study, work.generation);
        for c in chunks.iter_mut() {
            if !c.row.state.in_flight() {
                continue;
            }
            let Some(job) = c.row.job_id.clone() else {
                continue;
            };
            let slurm: Option<JobState> = states
                .get(&(job.clone(), Some(c.row.chunk)))
                .or_else(|| {
                    states
                        .get(&(job.clone(), None))
                        .filter(|t| t.state.is_terminal())
                })
                .filter(|t| t.name == name)
                .map(|t| t.state.clone());
            // Looked at after asking the scheduler: a task writes its file before it ends.
            let has_file = results_file(dir, c.row.chunk).exists();
            let (state, failed) = match &slurm {
                _ if has_file => continue, // ingested on the next pass
                None => (SlurmTaskState::Lost, true),
                Some(JobState::Completed) => {
                    let since = *c.completed_without_file.get_or_insert_with(Instant::now);
                    if since.elapsed() < self.polling.file_grace {
                        (SlurmTaskState::Running, false)
                    } else {
                        (SlurmTaskState::Failed, true)
                    }
                }
                Some(s) if s.is_terminal() => (SlurmTaskState::Failed, true),
                Some(s) if s.is_running() => (SlurmTaskState::Running, false),
                Some(_) => (SlurmTaskState::Pending, false),
            };
            let slurm_name = slurm.as_ref().map(JobState::name);
            if state != c.row.state || slurm_name != c.row.slurm_state.as_deref() || failed {
                sink.store().update_slurm_task(
                    work.study,
                    work.generation,
                    c.row.chunk,
                    state,
                    slurm_name,
                    failed,
                )?;
                if failed {
                    c.row.failures += 1;
                    (self.log)(&format!(
                        "generation {}: array task {job}_{} ended {} without results; submitting it again",
                        work.generation,
                        c.row.chunk,
                        slurm_name.unwrap_or("(forgotten by Slurm)")
                    ));
                }
                c.row.state = state;
                if let Some(n) = slurm_name {
                    c.row.slurm_state = Some(n.to_string());
                }
            }
        }
        Ok(())
    }

    /// Leaves the in-flight tasks running (the runner is interrupted): a resumed run
    /// re-attaches to them and ingests what they wrote meanwhile.
    fn detach(&mut self, work: &Work<'_>, chunks: &[Chunk]) {
        let mut jobs: Vec<&str> = chunks
            .iter()
            .filter(|c| c.row.state.in_flight())
            .filter_map(|c| c.row.job_id.as_deref())
            .collect();
        jobs.sort();
        jobs.dedup();
        if !jobs.is_empty() {
            (self.log)(&format!(
                "generation {}: leaving Slurm job {} running; resuming the study picks up its results (`study stop` cancels it)",
                work.generation,
                jobs.join(", ")
            ));
        }
    }

    /// Cancels the in-flight tasks (the study is stopping); they run again on resume.
    fn cancel(
        &mut self,
        work: &Work<'_>,
        sink: &mut dyn Sink,
        chunks: &mut [Chunk],
    ) -> Result<(), StudyError> {
        let mut tasks: Vec<TaskId> = Vec::new();
        for c in chunks.iter_mut() {
            if !c.row.state.in_flight() {
                continue;
            }
            if let Some(job) = &c.row.job_id {
                tasks.push(TaskId {
                    job: job.clone(),
                    task: c.row.chunk,
                });
            }
            c.row.state = SlurmTaskState::Cancelled;
            sink.store().update_slurm_task(
                work.study,
                work.generation,
                c.row.chunk,
                SlurmTaskState::Cancelled,
                None,
                false,
            )?;
        }
        if !tasks.is_empty() {
            self.scheduler
                .cancel(&tasks)
                .map_err(|message| StudyError::Slurm {
                    study: work.study,
                    message,
                })?;
            let names: Vec<String> = tasks.iter().map(TaskId::to_string).collect();
            (self.log)(&format!(
                "generation {}: cancelled Slurm task{} {}",
                work.generation,
                if tasks.len() == 1 { "" } else { "s" },
                names.join(" ")
            ));
        }
        Ok(())
    }
}
