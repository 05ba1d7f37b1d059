//! Steady-state studies on Slurm: every child is its own one-task array job, submitted as soon
//! as a slot frees (up to [`SlurmExecutor::slots`](super::SlurmExecutor) in flight). Child
//! (generation g, index i) is task i of a job named like a generation's, in the generation's
//! folder, so the batch, results and log files are named as a generational study's. Nothing
//! about these jobs is stored: a resumed study submits its in-flight children again, and a
//! results file left by an earlier run (checked label, design and weights) is taken as it is.
//! A robust study's child is one task flying its N scenarios (a batch of N scenario requests on
//! the task's CPUs): a child holds one slot, as on the local pool, and its scenarios are reduced
//! as a generation's ([`crate::executor::flights::Reduction`]).

use std::collections::{BTreeMap, BTreeSet};
use std::path::PathBuf;
use std::time::Instant;

use super::SlurmExecutor;
use super::chunks::{batch_path, job_name, results_file, write_file};
use super::scheduler::{ArrayJob, JobState, TaskId};
use crate::error::StudyError;
use crate::executor::batch::{Expected, ExpectedFlight, flight_label, read_flights};
use crate::executor::flights::Reduction;
use crate::executor::{Job, StreamSink};

struct InFlight {
    job: Job,
    /// The Slurm job id; `None` until submitted (or when a results file was already there).
    slurm: Option<String>,
    submissions: u32,
    completed_without_file: Option<Instant>,
}

impl SlurmExecutor {
    pub(super) fn stream(
        &mut self,
        study: i64,
        sink: &mut dyn StreamSink,
    ) -> Result<(), StudyError> {
        let fail = |message: String| StudyError::Slurm { study, message };
        let mut running: BTreeMap<u64, InFlight> = BTreeMap::new();
        let mut last_queue: Option<Instant> = None;
        let mut unreachable_since: Option<Instant> = None;
        loop {
            self.ingest_children(study, sink, &mut running)?;
            if sink.stop_requested()? {
                let tasks: Vec<TaskId> = running
                    .values()
                    .filter_map(|r| {
                        Some(TaskId {
                            job: r.slurm.clone()?,
                            task: r.job.index as u32,
                        })
                    })
                    .collect();
                if !tasks.is_empty() {
                    if sink.interrupted() {
                        (self.log)(&format!(
                            "steady-state: leaving {} Slurm task{} running; a resumed study takes their results",
                            tasks.len(),
                            if tasks.len() == 1 { "" } else { "s" }
                        ));
                    } else {
                        self.scheduler.cancel(&tasks).map_err(fail)?;
                    }
                }
                return Ok(());
            }
            let free = self.slots.saturating_sub(running.len());
            if free > 0 {
                for job in sink.next_jobs(free)? {
                    let key = job.key;
                    let mut child = InFlight {
                        job,
                        slurm: None,
                        submissions: 0,
                        completed_without_file: None,
                    };
                    if !results_file(
                        &self.generation_dir(child.job.generation),
                        child.job.index as u32,
                    )
                    .exists()
                    {
                        self.submit_child(study, &mut child)?;
                    }
                    running.insert(key, child);
                }
            }
            if running.is_empty() {
                return Ok(());
            }
            if last_queue.is_none_or(|t| t.elapsed() >= self.polling.queue) {
                last_queue = Some(Instant::now());
                let jobs: BTreeSet<String> =
                    running.values().filter_map(|r| r.slurm.clone()).collect();
                if !jobs.is_empty() {
                    match self.scheduler.query(&jobs).map_err(fail)? {
                        Some(states) => {
                            unreachable_since = None;
                            let mut again = Vec::new();
                            for (key, r) in running.iter_mut() {
                                let Some(id) = r.slurm.clone() else { continue };
                                let dir = self.generation_dir(r.job.generation);
                                if results_file(&dir, r.job.index as u32).exists() {
                                    continue;
                                }
                                let name = job_name(study, r.job.generation);
                                let state = states
                                    .get(&(id.clone(), Some(r.job.index as u32)))
                                    .or_else(|| {
                                        states
                                            .get(&(id.clone(), None))
                                            .filter(|t| t.state.is_terminal())
                                    })
                                    .filter(|t| t.name == name)
                                    .map(|t| t.state.clone());
                                let ended = match state {
                                    None => true,
                                    Some(JobState::Completed) => {
                                        let since = *r
                                            .completed_without_file
                                            .get_or_insert_with(Instant::now);
                                        since.elapsed() >= self.polling.file_grace
                                    }
                                    Some(s) => s.is_terminal(),
                                };
                                if ended {
                                    again.push(*key);
                                }
                            }
                            for key in again {
                                let r = running.get_mut(&key).ok_or_else(|| {
                                    fail(format!("steady-state child {key} vanished"))
                                })?;
                                if r.submissions > self.settings.retries {
                                    return Err(fail(format!(
                                        "steady-state child {key} (generation {}, index {}) failed {} times; see {}",
                                        r.job.generation,
                                        r.job.index,
                                        r.submissions,
                                        self.generation_dir(r.job.generation).display()
                                    )));
                                }
                                (self.log)(&format!(
                                    "steady-state: child {key} ended without results; submitting it again"
                                ));
                                self.submit_child(study, r)?;
                            }
                        }
                        None => {
                            let since = *unreachable_since.get_or_insert_with(Instant::now);
                            if since.elapsed() > self.polling.patience {
                                return Err(fail(format!(
                                    "squeue has failed for {} s (is slurmctld reachable?)",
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

    /// Writes the child's batch file (and its folder's task script) and submits it as task
    /// `index` of a one-task array.
    fn submit_child(&mut self, study: i64, child: &mut InFlight) -> Result<(), StudyError> {
        let fail = |message: String| StudyError::Slurm { study, message };
        let job = &child.job;
        let dir = self.generation_dir(job.generation);
        std::fs::create_dir_all(&dir)
            .map_err(|e| fail(format!("cannot create {}: {e}", dir.display())))?;
        let requests: Vec<_> = self
            .child_scenarios()
            .into_iter()
            .map(|scenario| {
                self.batch.flight_request(
                    flight_label(study, job.generation, job.index, scenario),
                    &job.candidate,
                    scenario,
                )
            })
            .collect();
        let text = self.batch.batch_text(&requests)?;
        let dir_text = dir.display().to_string();
        let path = PathBuf::from(batch_path(&dir_text, job.index));
        write_file(&path, &text).map_err(fail)?;
        let script = self
            .write_task_script(&dir, "One steady-state child of a jetcodesign study")
            .map_err(fail)?;
        let name = job_name(study, job.generation);
        let tasks = [job.index as u32];
        let id = self
            .scheduler
            .submit(&ArrayJob {
                name: &name,
                dir: &dir,
                script: &script,
                tasks: &tasks,
                cpus_per_task: self.settings.cpus_per_task,
                partition: self.settings.partition.as_deref(),
                extra_args: &self.settings.extra_args,
            })
            .map_err(fail)?;
        (self.log)(&format!(
            "steady-state: child {} (generation {}, index {}) is Slurm job {id}",
            job.key, job.generation, job.index
        ));
        child.slurm = Some(id);
        child.submissions += 1;
        child.completed_without_file = None;
        Ok(())
    }

    /// The flights of one child: its scenarios in order, or the one nominal flight (`None`).
    fn child_scenarios(&self) -> Vec<Option<usize>> {
        match self.batch.robust() {
            Some(r) => (0..r.scenario_count).map(Some).collect(),
            None => vec![None],
        }
    }

    /// Delivers every in-flight child whose results file is there.
    fn ingest_children(
        &mut self,
        study: i64,
        sink: &mut dyn StreamSink,
        running: &mut BTreeMap<u64, InFlight>,
    ) -> Result<(), StudyError> {
        let keys: Vec<u64> = running.keys().copied().collect();
        for key in keys {
            let r = &running[&key];
            let path = results_file(&self.generation_dir(r.job.generation), r.job.index as u32);
            let text = match std::fs::read_to_string(&path) {
                Ok(t) => t,
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => continue,
                Err(e) => {
                    return Err(StudyError::Slurm {
                        study,
                        message: format!("cannot read {}: {e}", path.display()),
                    });
                }
            };
            let hash = self.batch.robust().map(|r| r.set_sha256.as_str());
            let expected: Vec<ExpectedFlight<'_>> = self
                .child_scenarios()
                .into_iter()
                .map(|scenario| ExpectedFlight {
                    evaluation: Expected {
                        index: r.job.index,
                        label: flight_label(study, r.job.generation, r.job.index, scenario),
                        candidate: &r.job.candidate,
                    },
                    scenario: scenario.zip(hash),
                })
                .collect();
            match read_flights(&text, &expected) {
                Ok(flights) => {
                    // Taken: the file is set aside so that it is never read for another child.
                    let _ = std::fs::rename(&path, path.with_extension("ingested.json"));
                    running.remove(&key);
                    // The child's one evaluation: its flight, or its scenarios reduced (the
                    // first flight when its design or draw failed, as every flight then says).
                    let mut reduction = Reduction::new(self.batch.robust());
                    let done = flights.into_iter().find_map(|f| reduction.take(f));
                    if let Some((_, outcome, wall_s)) = done {
                        sink.deliver(key, outcome, wall_s)?;
                    }
                }
                Err(reason) => {
                    let aside = path.with_extension("rejected.json");
                    let _ = std::fs::rename(&path, &aside);
                    (self.log)(&format!(
                        "steady-state: ignoring {} ({reason}); moved to {}",
                        path.display(),
                        aside.display()
                    ));
                    let mut child = running.remove(&key).ok_or_else(|| StudyError::Slurm {
                        study,
                        message: format!("steady-state child {key} vanished"),
                    })?;
                    self.submit_child(study, &mut child)?;
                    running.insert(key, child);
                }
            }
        }
        Ok(())
    }
}
