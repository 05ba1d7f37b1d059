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

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use jc_store::{SlurmTaskRow, SlurmTaskState, StudyRow};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use super::batch::{BatchSpec, Expected, label, read_results};
use super::{Executor, Sink, Work};
use crate::config::StudyConfig;
use crate::error::StudyError;

/// How often results files are looked for.
const FILE_POLL: Duration = Duration::from_millis(200);
/// How often Slurm is asked about the tasks.
const QUEUE_POLL: Duration = Duration::from_secs(1);
/// How long a task Slurm reports COMPLETED may take to show its results file (shared
/// filesystems cache directory listings).
const FILE_GRACE: Duration = Duration::from_secs(10);
/// How long the controller may stay unreachable before the run fails.
const CONTROLLER_PATIENCE: Duration = Duration::from_secs(120);

/// Options of the Slurm executor, stored with the study.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SlurmSettings {
    /// `--partition`; the cluster's default partition when `None`.
    #[serde(default)]
    pub partition: Option<String>,
    /// Evaluations per array task.
    pub chunk: usize,
    /// `--cpus-per-task`, also the worker's thread count.
    pub cpus_per_task: usize,
    /// More `sbatch` arguments, one per element (e.g. `--time=1:00:00`).
    #[serde(default)]
    pub extra_args: Vec<String>,
    /// Shared folder for batch and results files; `None`: `<database>.slurm` next to it.
    #[serde(default)]
    pub workdir: Option<PathBuf>,
    /// The `jetcodesign` binary the tasks run, as the nodes see it; `None`: the running binary.
    #[serde(default)]
    pub worker: Option<PathBuf>,
    /// How many times a failed or vanished task is submitted again before the run fails.
    pub retries: u32,
}

impl Default for SlurmSettings {
    fn default() -> Self {
        Self {
            partition: None,
            chunk: 4,
            cpus_per_task: 1,
            extra_args: Vec::new(),
            workdir: None,
            worker: None,
            retries: 3,
        }
    }
}

/// sbatch options the executor sets itself.
const OWN_OPTIONS: [&str; 8] = [
    "--array",
    "-a",
    "--parsable",
    "--wrap",
    "--output",
    "-o",
    "--chdir",
    "-D",
];

impl SlurmSettings {
    /// Checks the options; `field` names the offending one.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        if self.chunk == 0 {
            return Err(("slurm_chunk", "must be at least 1".into()));
        }
        if self.cpus_per_task == 0 {
            return Err(("slurm_cpus_per_task", "must be at least 1".into()));
        }
        if let Some(p) = &self.partition
            && (p.is_empty() || p.chars().any(|c| c.is_whitespace() || c == ','))
        {
            return Err(("slurm_partition", format!("'{p}' is not a partition name")));
        }
        for a in &self.extra_args {
            let name = a.split('=').next().unwrap_or(a);
            if OWN_OPTIONS.contains(&name) {
                return Err((
                    "slurm_extra",
                    format!("{name} is set by jetcodesign itself and cannot be given"),
                ));
            }
        }
        Ok(())
    }

    /// Splits `--slurm-extra "ARGS"` into arguments at white space (no shell quoting).
    pub fn split_extra(args: &str) -> Vec<String> {
        args.split_whitespace().map(String::from).collect()
    }
}

/// Whether `sbatch` is on the PATH (what the dashboard offers the Slurm executor on).
pub fn sbatch_available() -> bool {
    which("sbatch").is_some()
}

fn which(tool: &str) -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|d| d.join(tool))
        .find(|p| p.is_file())
}

/// A chunk as followed by the runner.
struct Chunk {
    row: SlurmTaskRow,
    /// When Slurm first said COMPLETED while no results file was there.
    completed_without_file: Option<Instant>,
}

/// Runs evaluations as Slurm job arrays.
pub struct SlurmExecutor {
    settings: SlurmSettings,
    batch: BatchSpec,
    worker: PathBuf,
    /// This study's folder in the work directory.
    dir: PathBuf,
    log: Box<dyn FnMut(&str) + Send>,
}

impl SlurmExecutor {
    /// The executor of `study` (configuration `config`) in database `db`.
    pub fn new(
        study: &StudyRow,
        config: &StudyConfig,
        settings: SlurmSettings,
        db: &Path,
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
        Ok(Self {
            settings,
            batch,
            worker,
            dir,
            log: Box::new(|_| {}),
        })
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

fn batch_path(dir: &Path, chunk: u32) -> PathBuf {
    dir.join(format!("chunk-{chunk}.json"))
}

fn results_path(dir: &Path, chunk: u32) -> PathBuf {
    dir.join(format!("chunk-{chunk}.out.json"))
}

/// `'…'` for sh.
fn sh_quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', r"'\''"))
}

/// `0-3,5,7-9`.
fn array_list(chunks: &[u32]) -> String {
    let mut parts = Vec::new();
    let mut i = 0;
    while i < chunks.len() {
        let mut j = i;
        while j + 1 < chunks.len() && chunks[j + 1] == chunks[j] + 1 {
            j += 1;
        }
        parts.push(if i == j {
            chunks[i].to_string()
        } else {
            format!("{}-{}", chunks[i], chunks[j])
        });
        i = j + 1;
    }
    parts.join(",")
}

/// Runs a Slurm command; its stdout, or its stderr as the error.
fn run(program: &str, args: &[String]) -> Result<String, String> {
    let out = Command::new(program).args(args).output().map_err(|e| {
        if e.kind() == std::io::ErrorKind::NotFound {
            format!("{program} not found on the PATH (the Slurm executor needs the Slurm client commands)")
        } else {
            format!("cannot run {program}: {e}")
        }
    })?;
    if out.status.success() {
        Ok(String::from_utf8_lossy(&out.stdout).into_owned())
    } else {
        Err(format!(
            "{program} {} failed ({}): {}",
            args.join(" "),
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        ))
    }
}

/// What Slurm says about array tasks, by (job id, array index): (state, job name). Index
/// `None` is an array's own record, which alone stands for tasks cancelled while pending.
type QueueStates = BTreeMap<(String, Option<u32>), (String, String)>;

/// The name of the job arrays of a generation; checked when following a job, since a
/// controller started afresh numbers its jobs from 1 again.
fn job_name(study: i64, generation: u64) -> String {
    format!("jc-study{study}-gen{generation}")
}

/// States of the array tasks of `jobs`. `Ok(None)`: the controller could not be asked.
fn queue_states(jobs: &BTreeSet<String>) -> Result<Option<QueueStates>, String> {
    let list = jobs.iter().cloned().collect::<Vec<_>>().join(",");
    let args: Vec<String> = ["-h", "-r", "-t", "all", "-o", "%F %K %T %j", "-j", &list]
        .iter()
        .map(|s| s.to_string())
        .collect();
    let out = Command::new("squeue")
        .args(&args)
        .output()
        .map_err(|e| format!("cannot run squeue: {e}"))?;
    let stderr = String::from_utf8_lossy(&out.stderr);
    if !out.status.success() {
        // Jobs the controller forgot (all of those asked about) are not an error: they vanished.
        if stderr.contains("Invalid job id") {
            return Ok(Some(BTreeMap::new()));
        }
        return Ok(None);
    }
    let mut states = BTreeMap::new();
    for line in String::from_utf8_lossy(&out.stdout).lines() {
        let mut fields = line.split_whitespace();
        if let (Some(job), Some(task), Some(state), Some(name)) =
            (fields.next(), fields.next(), fields.next(), fields.next())
        {
            let task = match task.parse::<u32>() {
                Ok(t) => Some(t),
                Err(_) if task == "N/A" => None,
                Err(_) => continue,
            };
            states.insert(
                (job.to_string(), task),
                (state.to_string(), name.to_string()),
            );
        }
    }
    Ok(Some(states))
}

/// Whether a Slurm job state is final.
fn terminal(state: &str) -> bool {
    matches!(
        state,
        "COMPLETED"
            | "FAILED"
            | "CANCELLED"
            | "TIMEOUT"
            | "NODE_FAIL"
            | "OUT_OF_MEMORY"
            | "PREEMPTED"
            | "BOOT_FAIL"
            | "DEADLINE"
            | "REVOKED"
            | "SPECIAL_EXIT"
    )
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
            if last_queue.is_none_or(|t| t.elapsed() >= QUEUE_POLL) {
                last_queue = Some(Instant::now());
                let jobs: BTreeSet<String> = chunks
                    .iter()
                    .filter(|c| c.row.state.in_flight())
                    .filter_map(|c| c.row.job_id.clone())
                    .collect();
                if !jobs.is_empty() {
                    match queue_states(&jobs).map_err(fail)? {
                        Some(states) => {
                            unreachable_since = None;
                            self.follow(work, sink, &mut chunks, &dir, &states)?;
                        }
                        None => {
                            let since = *unreachable_since.get_or_insert_with(Instant::now);
                            if since.elapsed() > CONTROLLER_PATIENCE {
                                return Err(fail(format!(
                                    "squeue has failed for {} s (is slurmctld reachable?); the tasks may still run: resume the study to re-attach",
                                    CONTROLLER_PATIENCE.as_secs()
                                )));
                            }
                        }
                    }
                }
            }
            std::thread::sleep(FILE_POLL);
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
            let path = results_path(dir, c.row.chunk);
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
            let path = batch_path(dir, c.chunk);
            jc_design::io::write_atomic(&path, text.as_bytes())
                .map_err(|e| fail(format!("cannot write {}: {e}", path.display())))?;
        }
        let script = dir.join("task.sh");
        let text = format!(
            "#!/bin/sh\n# One array task of a jetcodesign study: evaluates chunk $SLURM_ARRAY_TASK_ID of this folder.\nexec {} evaluate --batch {}/chunk-\"$SLURM_ARRAY_TASK_ID\".json --out {}/chunk-\"$SLURM_ARRAY_TASK_ID\".out.json --threads {}\n",
            sh_quote(&self.worker.display().to_string()),
            sh_quote(&dir.display().to_string()),
            sh_quote(&dir.display().to_string()),
            self.settings.cpus_per_task
        );
        jc_design::io::write_atomic(&script, text.as_bytes())
            .map_err(|e| fail(format!("cannot write {}: {e}", script.display())))?;
        let ids: Vec<u32> = due.iter().map(|&k| chunks[k].row.chunk).collect();
        let mut args = vec![
            "--parsable".to_string(),
            format!("--array={}", array_list(&ids)),
            format!("--job-name={}", job_name(work.study, work.generation)),
            format!("--chdir={}", dir.display()),
            format!("--output={}/chunk-%a.job-%A.log", dir.display()),
            "--ntasks=1".to_string(),
            format!("--cpus-per-task={}", self.settings.cpus_per_task),
        ];
        if let Some(p) = &self.settings.partition {
            args.push(format!("--partition={p}"));
        }
        args.extend(self.settings.extra_args.iter().cloned());
        args.push(script.display().to_string());
        let out = run("sbatch", &args).map_err(fail)?;
        let job = out
            .trim()
            .split(';')
            .next()
            .filter(|j| !j.is_empty() && j.chars().all(|c| c.is_ascii_digit()))
            .ok_or_else(|| {
                fail(format!(
                    "sbatch printed '{}' instead of a job id",
                    out.trim()
                ))
            })?
            .to_string();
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
            let slurm = states
                .get(&(job.clone(), Some(c.row.chunk)))
                .or_else(|| {
                    states
                        .get(&(job.clone(), None))
                        .filter(|(s, _)| terminal(s))
                })
                .filter(|(_, n)| *n == name)
                .map(|(s, _)| s.clone());
            // Looked at after asking Slurm: a task writes its file before it ends.
            let has_file = results_path(dir, c.row.chunk).exists();
            let (state, failed) = match slurm.as_deref() {
                _ if has_file => continue, // ingested on the next pass
                None => (SlurmTaskState::Lost, true),
                Some("COMPLETED") => {
                    let since = *c.completed_without_file.get_or_insert_with(Instant::now);
                    if since.elapsed() < FILE_GRACE {
                        (SlurmTaskState::Running, false)
                    } else {
                        (SlurmTaskState::Failed, true)
                    }
                }
                Some(s) if terminal(s) => (SlurmTaskState::Failed, true),
                Some("RUNNING" | "COMPLETING") => (SlurmTaskState::Running, false),
                Some(_) => (SlurmTaskState::Pending, false),
            };
            if state != c.row.state || slurm != c.row.slurm_state || failed {
                sink.store().update_slurm_task(
                    work.study,
                    work.generation,
                    c.row.chunk,
                    state,
                    slurm.as_deref(),
                    failed,
                )?;
                if failed {
                    c.row.failures += 1;
                    (self.log)(&format!(
                        "generation {}: array task {job}_{} ended {} without results; submitting it again",
                        work.generation,
                        c.row.chunk,
                        slurm.as_deref().unwrap_or("(forgotten by Slurm)")
                    ));
                }
                c.row.state = state;
                if slurm.is_some() {
                    c.row.slurm_state = slurm;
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
        let mut tasks: Vec<String> = Vec::new();
        for c in chunks.iter_mut() {
            if !c.row.state.in_flight() {
                continue;
            }
            if let Some(job) = &c.row.job_id {
                tasks.push(format!("{job}_{}", c.row.chunk));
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
            run("scancel", &tasks).map_err(|message| StudyError::Slurm {
                study: work.study,
                message,
            })?;
            (self.log)(&format!(
                "generation {}: cancelled Slurm task{} {}",
                work.generation,
                if tasks.len() == 1 { "" } else { "s" },
                tasks.join(" ")
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn array_lists_are_compressed_ranges() {
        assert_eq!(array_list(&[0, 1, 2, 3]), "0-3");
        assert_eq!(array_list(&[0, 2, 3, 4, 7, 9, 10]), "0,2-4,7,9-10");
        assert_eq!(array_list(&[5]), "5");
    }

    #[test]
    fn options_set_by_the_executor_are_refused() {
        let mut s = SlurmSettings {
            extra_args: SlurmSettings::split_extra("--time=10 --array=0-3"),
            ..SlurmSettings::default()
        };
        assert_eq!(s.validate().unwrap_err().0, "slurm_extra");
        s.extra_args = SlurmSettings::split_extra("  --time=10   --qos=short ");
        assert_eq!(s.extra_args, ["--time=10", "--qos=short"]);
        assert!(s.validate().is_ok());
        s.chunk = 0;
        assert_eq!(s.validate().unwrap_err().0, "slurm_chunk");
        s.chunk = 2;
        s.partition = Some("a b".into());
        assert_eq!(s.validate().unwrap_err().0, "slurm_partition");
    }

    #[test]
    fn shell_quoting_survives_quotes() {
        assert_eq!(sh_quote("/a b/it's"), r"'/a b/it'\''s'");
    }
}
