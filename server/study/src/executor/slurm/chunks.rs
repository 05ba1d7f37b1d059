//! The chunks of a generation on Slurm and their life cycle, one step each: planned (stored
//! ones re-attached, new ones defined), submitted as one array, followed through the
//! scheduler's states, ingested from their results files, and cancelled or left running when
//! the run stops. [`super::SlurmExecutor`]'s loop calls these steps in turn.
//!
//! A chunk holds flights ([`crate::executor::flights`]): evaluation indices for a nominal study,
//! (evaluation, scenario) flight numbers for a robust one, whose evaluations are delivered once
//! all their scenarios are in.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::time::Instant;

use super::SlurmExecutor;
use super::scheduler::{ArrayJob, JobState, QueueStates, TaskId};
use crate::error::StudyError;
use crate::executor::batch::{Expected, ExpectedFlight, flight_label, read_flights};
use crate::executor::flights::Reduction;
use crate::executor::{Sink, Work};
use crate::protocol::{ARRAY_TASK_ID, WorkerFiles, worker_command_line};
use crate::records::{SlurmTaskRow, SlurmTaskState};

/// A chunk as followed by the runner.
pub(super) struct Chunk {
    pub(super) row: SlurmTaskRow,
    /// When the scheduler first said COMPLETED while no results file was there.
    pub(super) completed_without_file: Option<Instant>,
}

/// The batch file of a chunk (`chunk` a number, or the shell's [`ARRAY_TASK_ID`]).
pub(super) fn batch_path(dir: &str, chunk: impl std::fmt::Display) -> String {
    format!("{dir}/chunk-{chunk}.json")
}

/// The results file the worker writes for a chunk.
pub(super) fn results_path(dir: &str, chunk: impl std::fmt::Display) -> String {
    format!("{dir}/chunk-{chunk}.out.json")
}

/// [`results_path`] of a numbered chunk in `dir`.
pub(super) fn results_file(dir: &Path, chunk: u32) -> PathBuf {
    PathBuf::from(results_path(&dir.display().to_string(), chunk))
}

/// The name of the job arrays of a generation; checked when following a job, since a
/// controller started afresh numbers its jobs from 1 again.
pub(super) fn job_name(study: i64, generation: u64) -> String {
    format!("jc-study{study}-gen{generation}")
}

/// `: WHY` from a task's log: the worker's last `Error: …` line (a backtrace may follow it),
/// else the log's last line; nothing without a log.
fn last_words(log: &Path) -> String {
    let Ok(text) = std::fs::read_to_string(log) else {
        return String::new();
    };
    let mut lines = text.lines().map(str::trim).filter(|l| !l.is_empty());
    let error = text
        .lines()
        .rev()
        .map(str::trim)
        .find(|l| l.starts_with("Error: "));
    error
        .or_else(|| lines.next_back())
        .map(|l| format!(": {l}"))
        .unwrap_or_default()
}

/// Writes `text` to `path` atomically; the error names the file.
pub(super) fn write_file(path: &Path, text: &str) -> Result<(), String> {
    jc_design::io::write_atomic(path, text.as_bytes())
        .map_err(|e| format!("cannot write {}: {e}", path.display()))
}

impl SlurmExecutor {
    /// Writes `dir/task.sh`, the script every array task of `dir` runs: it evaluates the batch
    /// file numbered by the task's [`ARRAY_TASK_ID`]. `what` names the task in its comment.
    pub(super) fn write_task_script(&self, dir: &Path, what: &str) -> Result<PathBuf, String> {
        let script = dir.join("task.sh");
        let dir_text = dir.display().to_string();
        let text = format!(
            "#!/bin/sh\n# {what}: evaluates chunk {ARRAY_TASK_ID} of this folder.\n{}\n",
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
        write_file(&script, &text)?;
        Ok(script)
    }

    /// The chunks of a generation: those stored by an earlier run (re-attached) that still
    /// hold a flight of a missing evaluation, and new ones for the flights of the missing
    /// evaluations no chunk holds. A stored chunk already ingested is taken again from its
    /// results file when that is still there (the scenarios of an evaluation a stopped run had
    /// not completed), else flown again.
    pub(super) fn plan(
        &mut self,
        work: &Work<'_>,
        sink: &mut dyn Sink,
    ) -> Result<Vec<Chunk>, StudyError> {
        let stored = sink
            .store()
            .slurm_tasks(work.study, Some(work.generation))?;
        let mut covered = BTreeSet::new();
        let mut next = 0;
        let mut chunks = Vec::new();
        for row in stored {
            next = next.max(row.chunk + 1);
            if !row
                .indices
                .iter()
                .any(|&f| sink.is_missing(self.flights.evaluation(f)))
            {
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
            .flat_map(|&i| self.flights.flights_of(i))
            .filter(|f| !covered.contains(f))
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

    /// Ingests the results file of every chunk that has one; an evaluation is delivered once
    /// `reduction` has all its flights.
    pub(super) fn ingest_ready(
        &mut self,
        work: &Work<'_>,
        sink: &mut dyn Sink,
        chunks: &mut [Chunk],
        dir: &Path,
        reduction: &mut Reduction,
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
            let hash = self.batch.robust().map(|r| r.set_sha256.as_str());
            let expected: Vec<ExpectedFlight<'_>> = c
                .row
                .indices
                .iter()
                .map(|&flight| {
                    let index = self.flights.evaluation(flight);
                    let scenario = self.flights.scenario(flight);
                    ExpectedFlight {
                        evaluation: Expected {
                            index,
                            label: flight_label(work.study, work.generation, index, scenario),
                            candidate: &work.candidates[index],
                        },
                        scenario: scenario.zip(hash),
                    }
                })
                .collect();
            match read_flights(&text, &expected) {
                Ok(flights) => {
                    for flight in flights {
                        if let Some((index, outcome, wall_s)) = reduction.take(flight) {
                            sink.deliver(index, outcome, wall_s)?;
                        }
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
    pub(super) fn submit_needed(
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
                let log = dir.join(format!(
                    "chunk-{}.job-{}.log",
                    c.chunk,
                    c.job_id.as_deref().unwrap_or("?")
                ));
                let what = match self.flights.per_evaluation() {
                    1 => format!("evaluations {:?}", c.indices),
                    _ => format!(
                        "(evaluation, scenario) flights {:?}",
                        c.indices
                            .iter()
                            .map(|&f| (
                                self.flights.evaluation(f),
                                self.flights.scenario(f).unwrap_or(0)
                            ))
                            .collect::<Vec<_>>()
                    ),
                };
                return Err(fail(format!(
                    "array task {} of generation {} ({what}) failed {} times (last Slurm state {}){}; see {}",
                    c.chunk,
                    work.generation,
                    c.failures,
                    c.slurm_state.as_deref().unwrap_or("unknown"),
                    last_words(&log),
                    log.display()
                )));
            }
            let requests: Vec<_> = c
                .indices
                .iter()
                .map(|&f| {
                    let i = self.flights.evaluation(f);
                    let scenario = self.flights.scenario(f);
                    self.batch.flight_request(
                        flight_label(work.study, work.generation, i, scenario),
                        &work.candidates[i],
                        scenario,
                    )
                })
                .collect();
            let text = self.batch.batch_text(&requests)?;
            let path = PathBuf::from(batch_path(&dir.display().to_string(), c.chunk));
            write_file(&path, &text).map_err(fail)?;
        }
        let script = self
            .write_task_script(dir, "One array task of a jetcodesign study")
            .map_err(fail)?;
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
            "generation {}: submitted Slurm job {job} ({} array task{} of up to {} {}{})",
            work.generation,
            ids.len(),
            if ids.len() == 1 { "" } else { "s" },
            self.settings.chunk,
            if self.batch.robust().is_some() {
                "scenario flight"
            } else {
                "evaluation"
            },
            if self.settings.chunk == 1 { "" } else { "s" },
        ));
        Ok(())
    }

    /// Updates the in-flight chunks from Slurm's view; a task that ended without results
    /// becomes failed (or lost, when Slurm forgot it), to be submitted again.
    pub(super) fn follow(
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
    pub(super) fn detach(&mut self, work: &Work<'_>, chunks: &[Chunk]) {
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
    pub(super) fn cancel(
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
