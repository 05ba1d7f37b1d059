//! The Slurm executor's state machine against a fake scheduler (no cluster): every chunk is
//! ingested once; failed and vanished tasks are submitted again, up to the retries; a stop
//! cancels the running tasks and a resume submits them again; an interrupted run leaves them
//! running and the next run re-attaches to them without submitting anything.
//!
//! The fake plays each submitted array task by a script per chunk (complete, fail, vanish,
//! hang) and "runs" a completing task by writing the results file a worker would write, with
//! synthetic objectives (MSE = w_x, E = 100 w_uth) from the batch file the executor wrote —
//! or, for the robust studies, by running the real batch worker's code on it (real flights of
//! `short`), whose evaluations must equal the in-process evaluator's bit for bit.

use std::collections::{BTreeMap, BTreeSet, VecDeque};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use jc_flight::{Diagnostics, Objectives, TimedDiagnostics, Timings, WeightMultipliers};
use jc_store::Store;
use jc_study::executor::batch::BatchSpec;
use jc_study::executor::slurm::scheduler::{
    ArrayJob, JobState, QueueStates, Scheduler, TaskId, TaskStatus,
};
use jc_study::executor::slurm::{Polling, SlurmExecutor, SlurmSettings};
use jc_study::executor::{Executor, Sink, Work};
use jc_study::persist::StudyStore;
use jc_study::protocol::{
    BatchFile, DesignSpec, EvaluationOutput, EvaluationResult, evaluate_batch, parse_batch,
};
use jc_study::records::SlurmTaskState;
use jc_study::robust::{RobustSettings, Statistic};
use jc_study::runner::representatives;
use jc_study::scenarios::ScenarioSet;
use jc_study::{Candidate, Evaluated, Overrides, Preset, StudyConfig, StudyError, create_study};

/// What a fake array task does once it has run.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Act {
    /// Writes its results file, then says COMPLETED.
    Complete,
    /// Says FAILED, no file.
    Fail,
    /// Disappears from the queue, no file.
    Vanish,
    /// Stays RUNNING until cancelled or released.
    Hang,
}

#[derive(Debug)]
struct FakeTask {
    task: u32,
    state: JobState,
    act: Act,
}

#[derive(Debug, Default)]
struct ClusterState {
    next_job: u32,
    jobs: BTreeMap<String, (String, PathBuf, Vec<FakeTask>)>,
    /// Per chunk, what its next submissions do (then `Complete`).
    scripts: BTreeMap<u32, VecDeque<Act>>,
    /// Hanging tasks complete from now on.
    release: bool,
    /// (job id, array indices) of every submission, in order.
    submissions: Vec<(String, Vec<u32>)>,
    cancelled: Vec<String>,
    queries: usize,
    /// What `cpus` answers (the steady-state slots).
    cpus: Option<usize>,
    /// Most tasks pending or running at once.
    max_active: usize,
    /// Tasks run the real worker instead of writing synthetic results.
    real_worker: bool,
}

/// The fake cluster; clones share it, so the test keeps a handle while the executor owns one.
#[derive(Debug, Clone, Default)]
struct FakeCluster(Arc<Mutex<ClusterState>>);

impl FakeCluster {
    fn script(&self, chunk: u32, acts: &[Act]) {
        self.0
            .lock()
            .unwrap()
            .scripts
            .insert(chunk, acts.iter().copied().collect());
    }
    fn submissions(&self) -> Vec<(String, Vec<u32>)> {
        self.0.lock().unwrap().submissions.clone()
    }
}

/// The results file a worker would write for `dir/chunk-N.json`.
fn run_chunk(dir: &Path, chunk: u32) {
    let text = std::fs::read_to_string(dir.join(format!("chunk-{chunk}.json"))).unwrap();
    let batch: BatchFile = serde_json::from_str(&text).unwrap();
    let results = batch
        .requests
        .into_iter()
        .enumerate()
        .map(|(index, r)| {
            let DesignSpec::Identified(design) = r.design else {
                panic!("the executor names its designs")
            };
            let (mse, energy) = (r.weights["w_x"], 100.0 * r.weights["w_uth"]);
            EvaluationResult {
                index,
                label: r.label,
                design_id: design.id,
                params: design.params,
                weights: r.weights,
                track: "inline track".into(),
                settings: r.settings,
                objectives: Some(Objectives {
                    mse_m2: [mse, 0.0, 0.0],
                    mse_total_m2: mse,
                    energy_j: energy,
                    samples: 10,
                }),
                diagnostics: Some(TimedDiagnostics {
                    diagnostics: Diagnostics {
                        feasible: true,
                        flown_s: 1.0,
                        qp_solves: 100,
                        ..Diagnostics::default()
                    },
                    timings: Timings {
                        wall_s: 0.25,
                        ..Timings::default()
                    },
                }),
                error: None,
                scenario: None,
            }
        })
        .collect();
    let out = serde_json::to_string(&EvaluationOutput { results }).unwrap();
    std::fs::write(dir.join(format!("chunk-{chunk}.out.json")), out).unwrap();
}

/// The results file the real worker writes for `dir/chunk-N.json` (`jetcodesign evaluate`'s
/// code on the built-in robot, one thread).
fn run_chunk_with_worker(dir: &Path, chunk: u32) {
    let path = dir.join(format!("chunk-{chunk}.json"));
    let text = std::fs::read_to_string(&path).unwrap();
    let requests = parse_batch(&text, &path.display().to_string(), dir).unwrap();
    let bench = jc_design::Workbench::builtin();
    let results = evaluate_batch(bench.base(), bench.spec(), &requests, Some(1)).unwrap();
    let out = serde_json::to_string(&EvaluationOutput { results }).unwrap();
    std::fs::write(dir.join(format!("chunk-{chunk}.out.json")), out).unwrap();
}

impl Scheduler for FakeCluster {
    fn submit(&mut self, job: &ArrayJob<'_>) -> Result<String, String> {
        let mut c = self.0.lock().unwrap();
        c.next_job += 1;
        let id = c.next_job.to_string();
        let tasks = job
            .tasks
            .iter()
            .map(|&task| FakeTask {
                task,
                state: JobState::Pending,
                act: c
                    .scripts
                    .get_mut(&task)
                    .and_then(VecDeque::pop_front)
                    .unwrap_or(Act::Complete),
            })
            .collect();
        let active = c
            .jobs
            .values()
            .flat_map(|(_, _, ts)| ts.iter())
            .filter(|t| matches!(t.state, JobState::Pending | JobState::Running))
            .count()
            + job.tasks.len();
        c.max_active = c.max_active.max(active);
        c.jobs.insert(
            id.clone(),
            (job.name.to_string(), job.dir.to_path_buf(), tasks),
        );
        c.submissions.push((id.clone(), job.tasks.to_vec()));
        Ok(id)
    }

    /// Each query moves every task on by one step: pending → running → its act.
    fn query(&mut self, jobs: &BTreeSet<String>) -> Result<Option<QueueStates>, String> {
        let mut c = self.0.lock().unwrap();
        c.queries += 1;
        let release = c.release;
        let real_worker = c.real_worker;
        let mut out = QueueStates::new();
        for (id, (name, dir, tasks)) in c.jobs.iter_mut() {
            tasks.retain_mut(|t| {
                match (&t.state, t.act) {
                    (JobState::Pending, _) => t.state = JobState::Running,
                    (JobState::Running, Act::Hang) if !release => {}
                    (JobState::Running, Act::Complete | Act::Hang) => {
                        if real_worker {
                            run_chunk_with_worker(dir, t.task);
                        } else {
                            run_chunk(dir, t.task);
                        }
                        t.state = JobState::Completed;
                    }
                    (JobState::Running, Act::Fail) => t.state = JobState::Failed,
                    (JobState::Running, Act::Vanish) => return false,
                    _ => {}
                }
                true
            });
            if jobs.contains(id) {
                for t in tasks.iter() {
                    out.insert(
                        (id.clone(), Some(t.task)),
                        TaskStatus {
                            state: t.state.clone(),
                            name: name.clone(),
                        },
                    );
                }
            }
        }
        Ok(Some(out))
    }

    fn cpus(&mut self, _partition: Option<&str>) -> Option<usize> {
        self.0.lock().unwrap().cpus
    }

    fn cancel(&mut self, tasks: &[TaskId]) -> Result<(), String> {
        let mut c = self.0.lock().unwrap();
        for id in tasks {
            if let Some((_, _, ts)) = c.jobs.get_mut(&id.job) {
                for t in ts.iter_mut().filter(|t| t.task == id.task) {
                    t.state = JobState::Cancelled;
                }
            }
            c.cancelled.push(id.to_string());
        }
        Ok(())
    }
}

/// The runner's side, minus the runner: records what is delivered, stops when told.
struct FakeSink {
    store: Store,
    missing: BTreeSet<usize>,
    delivered: Vec<(usize, Evaluated)>,
    /// Asks to stop at this call of `stop_requested`.
    stop_at_poll: Option<usize>,
    polls: usize,
    interrupted: bool,
}

impl FakeSink {
    fn new(db: &Path, missing: impl IntoIterator<Item = usize>) -> Self {
        Self {
            store: Store::open(db).unwrap(),
            missing: missing.into_iter().collect(),
            delivered: Vec::new(),
            stop_at_poll: None,
            polls: 0,
            interrupted: false,
        }
    }
    fn indices(&self) -> Vec<usize> {
        let mut v: Vec<usize> = self.delivered.iter().map(|(i, _)| *i).collect();
        v.sort_unstable();
        v
    }
}

impl Sink for FakeSink {
    fn deliver(
        &mut self,
        index: usize,
        outcome: Evaluated,
        _wall_s: f64,
    ) -> Result<(), StudyError> {
        if self.missing.remove(&index) {
            self.delivered.push((index, outcome));
        }
        Ok(())
    }
    fn is_missing(&self, index: usize) -> bool {
        self.missing.contains(&index)
    }
    fn stop_requested(&mut self) -> Result<bool, StudyError> {
        self.polls += 1;
        Ok(self.stop_at_poll.is_some_and(|p| self.polls >= p))
    }
    fn interrupted(&self) -> bool {
        self.interrupted
    }
    fn store(&mut self) -> &mut dyn StudyStore {
        &mut self.store
    }
}

/// A study in a fresh database, with 6 candidates on its representatives (chunks of 2).
struct Setup {
    _dir: tempfile::TempDir,
    /// Flights per array task.
    chunk: usize,
    db: PathBuf,
    work: PathBuf,
    study: i64,
    config: StudyConfig,
    candidates: Vec<Candidate>,
}

fn setup() -> Setup {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("fake.db");
    let config = StudyConfig::from_preset(
        Preset::Paper50,
        &Overrides {
            k: Some(3),
            design_count: Some(50),
            population: Some(6),
            generations: Some(1),
            track: Some("short".into()),
            ..Overrides::default()
        },
    )
    .unwrap();
    let mut store = Store::open(&db).unwrap();
    let study = create_study(&mut store, &config, &jc_design::Workbench::builtin()).unwrap();
    let reps = representatives(&store, &store.study(study).unwrap()).unwrap();
    let candidates = (0..6)
        .map(|i| {
            let r = &reps[i % reps.len()];
            let mut w = [1.0; 8];
            w[0] = 0.5 + 0.25 * i as f64;
            w[7] = 2.0 - 0.125 * i as f64;
            Candidate {
                cluster: r.cluster,
                design_id: r.design_id,
                params: r.params,
                weights: WeightMultipliers(w),
            }
        })
        .collect();
    Setup {
        chunk: 2,
        work: dir.path().join("work"),
        _dir: dir,
        db,
        study,
        config,
        candidates,
    }
}

impl Setup {
    fn executor(&self, cluster: &FakeCluster, retries: u32) -> SlurmExecutor {
        let store = Store::open(&self.db).unwrap();
        let settings = SlurmSettings {
            chunk: self.chunk,
            retries,
            workdir: Some(self.work.clone()),
            worker: Some(PathBuf::from("/bin/sh")),
            ..SlurmSettings::default()
        };
        let mut ex = SlurmExecutor::with_scheduler(
            &store.study(self.study).unwrap(),
            &self.config,
            settings,
            &self.db,
            Box::new(cluster.clone()),
        )
        .unwrap();
        ex.set_polling(Polling {
            file: Duration::from_millis(1),
            queue: Duration::ZERO,
            file_grace: Duration::ZERO,
            patience: Duration::from_secs(5),
        });
        ex
    }

    fn run(
        &self,
        ex: &mut SlurmExecutor,
        sink: &mut FakeSink,
        missing: &[usize],
    ) -> Result<(), StudyError> {
        ex.evaluate(
            &Work {
                study: self.study,
                generation: 0,
                missing,
                candidates: &self.candidates,
                prune: None,
            },
            sink,
        )
    }

    /// (chunk, state, submissions, failures) of every stored chunk.
    fn chunks(&self) -> Vec<(u32, SlurmTaskState, u32, u32)> {
        Store::open(&self.db)
            .unwrap()
            .slurm_tasks(self.study, Some(0))
            .unwrap()
            .into_iter()
            .map(|r| (r.chunk, r.state, r.submissions, r.failures))
            .collect()
    }

    /// A run stopped at its 6th poll while chunks 1 and 2 hang (chunk 0 is in by then: poll 1
    /// submits, polls 2–3 see the tasks run), by the stop flag or, `interrupted`, by Ctrl-C.
    fn stopped_mid_generation(&self, interrupted: bool) -> FakeCluster {
        let cluster = FakeCluster::default();
        for chunk in 1..3 {
            cluster.script(chunk, &[Act::Hang]);
        }
        let mut ex = self.executor(&cluster, 3);
        let mut sink = FakeSink::new(&self.db, ALL);
        sink.stop_at_poll = Some(6);
        sink.interrupted = interrupted;
        self.run(&mut ex, &mut sink, &ALL).unwrap();
        assert_eq!(sink.indices(), [0, 1]);
        self.check_outcomes(&sink);
        cluster
    }

    /// The next run (a new executor, as after a restart) on the indices still missing.
    fn resume_the_rest(&self, cluster: &FakeCluster) {
        let mut ex = self.executor(cluster, 3);
        let mut sink = FakeSink::new(&self.db, [2, 3, 4, 5]);
        self.run(&mut ex, &mut sink, &[2, 3, 4, 5]).unwrap();
        assert_eq!(sink.indices(), [2, 3, 4, 5]);
        self.check_outcomes(&sink);
    }

    /// Each delivered outcome is the synthetic one of its candidate, exactly.
    fn check_outcomes(&self, sink: &FakeSink) {
        for (index, e) in &sink.delivered {
            let w = self.candidates[*index].weights.0;
            assert_eq!(
                e.outcome.objectives,
                Some([w[0], 100.0 * w[7]]),
                "index {index}"
            );
            assert_eq!(e.outcome.violation, 0.0);
            assert_eq!(e.timings.unwrap().wall_s, 0.25);
        }
    }
}

const ALL: [usize; 6] = [0, 1, 2, 3, 4, 5];

#[test]
fn failed_and_vanished_tasks_are_submitted_again_and_everything_is_ingested_once() {
    let s = setup();
    let cluster = FakeCluster::default();
    cluster.script(1, &[Act::Fail]);
    cluster.script(2, &[Act::Vanish]);
    let mut ex = s.executor(&cluster, 3);
    let mut sink = FakeSink::new(&s.db, ALL);
    s.run(&mut ex, &mut sink, &ALL).unwrap();
    // One array of the 3 chunks, then one array of the failed and the vanished chunk.
    assert_eq!(
        cluster.submissions(),
        [
            ("1".to_string(), vec![0, 1, 2]),
            ("2".to_string(), vec![1, 2])
        ]
    );
    assert_eq!(sink.indices(), ALL);
    assert_eq!(sink.delivered.len(), 6, "nothing delivered twice");
    s.check_outcomes(&sink);
    assert_eq!(
        s.chunks(),
        [
            (0, SlurmTaskState::Ingested, 1, 0),
            (1, SlurmTaskState::Ingested, 2, 1),
            (2, SlurmTaskState::Ingested, 2, 1),
        ]
    );
    // The task script runs the worker's command line on this chunk's files.
    let script = std::fs::read_to_string(ex.dir().join("generation-0000/task.sh")).unwrap();
    assert!(
        script.contains(r#"'evaluate' '--batch'"#) && script.contains(r#"'--threads' '1'"#),
        "{script}"
    );
}

#[test]
fn a_task_failing_beyond_its_retries_fails_the_run_after_ingesting_the_others() {
    let s = setup();
    let cluster = FakeCluster::default();
    cluster.script(0, &[Act::Fail, Act::Fail, Act::Fail]);
    let mut ex = s.executor(&cluster, 1);
    let mut sink = FakeSink::new(&s.db, ALL);
    let err = s.run(&mut ex, &mut sink, &ALL).unwrap_err().to_string();
    assert!(
        err.contains("array task 0 of generation 0 (evaluations [0, 1]) failed 2 times")
            && err.contains("last Slurm state FAILED"),
        "{err}"
    );
    // Submitted once and retried once (retries = 1), the others ingested.
    assert_eq!(
        cluster.submissions(),
        [("1".to_string(), vec![0, 1, 2]), ("2".to_string(), vec![0])]
    );
    assert_eq!(sink.indices(), [2, 3, 4, 5]);
    s.check_outcomes(&sink);
    assert_eq!(s.chunks()[0], (0, SlurmTaskState::Failed, 2, 2));
}

#[test]
fn a_stop_cancels_the_running_tasks_and_a_resume_submits_them_again() {
    let s = setup();
    let cluster = s.stopped_mid_generation(false);
    assert_eq!(cluster.0.lock().unwrap().cancelled, ["1_1", "1_2"]);
    assert_eq!(
        s.chunks(),
        [
            (0, SlurmTaskState::Ingested, 1, 0),
            (1, SlurmTaskState::Cancelled, 1, 0),
            (2, SlurmTaskState::Cancelled, 1, 0),
        ]
    );
    // Resumed: only the cancelled chunks run again, as one new array.
    s.resume_the_rest(&cluster);
    assert_eq!(
        cluster.submissions(),
        [
            ("1".to_string(), vec![0, 1, 2]),
            ("2".to_string(), vec![1, 2])
        ]
    );
    assert_eq!(s.chunks()[1], (1, SlurmTaskState::Ingested, 2, 0));
}

#[test]
fn an_interrupted_run_leaves_its_tasks_running_and_the_next_run_re_attaches() {
    let s = setup();
    let cluster = s.stopped_mid_generation(true);
    assert!(
        cluster.0.lock().unwrap().cancelled.is_empty(),
        "nothing cancelled"
    );
    let states: Vec<SlurmTaskState> = s.chunks().iter().map(|c| c.1).collect();
    assert_eq!(
        states,
        [
            SlurmTaskState::Ingested,
            SlurmTaskState::Running,
            SlurmTaskState::Running
        ]
    );
    // The tasks finish while no runner watches; the next run ingests them, submitting nothing.
    cluster.0.lock().unwrap().release = true;
    s.resume_the_rest(&cluster);
    assert_eq!(
        cluster.submissions().len(),
        1,
        "re-attached, not resubmitted"
    );
    assert_eq!(
        s.chunks(),
        [
            (0, SlurmTaskState::Ingested, 1, 0),
            (1, SlurmTaskState::Ingested, 1, 0),
            (2, SlurmTaskState::Ingested, 1, 0),
        ]
    );
}

#[test]
fn a_steady_state_study_keeps_its_slots_busy_and_submits_a_failed_child_again() {
    use jc_store::RunnerLock;
    use jc_study::StudyMode;
    use jc_study::runner::{RunOutcome, run_study_with};
    use std::sync::atomic::AtomicBool;

    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("steady.db");
    let (mu, generations) = (6usize, 2usize);
    let config = StudyConfig::from_preset(
        Preset::Paper50,
        &Overrides {
            k: Some(3),
            design_count: Some(50),
            population: Some(mu),
            generations: Some(generations),
            track: Some("short".into()),
            mode: Some(StudyMode::SteadyState),
            ..Overrides::default()
        },
    )
    .unwrap();
    let mut store = Store::open(&db).unwrap();
    let study = create_study(&mut store, &config, &jc_design::Workbench::builtin()).unwrap();
    let cluster = FakeCluster::default();
    cluster.0.lock().unwrap().cpus = Some(3);
    // Generation 0 runs as chunks 0-2 (chunk 2); array index 5 is only ever a child's: its
    // first submission fails.
    cluster.script(5, &[Act::Fail]);
    let settings = SlurmSettings {
        chunk: 2,
        retries: 2,
        workdir: Some(dir.path().join("work")),
        worker: Some(PathBuf::from("/bin/sh")),
        ..SlurmSettings::default()
    };
    let mut ex = SlurmExecutor::with_scheduler(
        &store.study(study).unwrap(),
        &config,
        settings,
        &db,
        Box::new(cluster.clone()),
    )
    .unwrap();
    ex.set_polling(Polling {
        file: Duration::from_millis(1),
        queue: Duration::ZERO,
        file_grace: Duration::ZERO,
        patience: Duration::from_secs(5),
    });
    assert_eq!(ex.slots(), 3);
    let lock = RunnerLock::acquire(&db).unwrap();
    let interrupt = AtomicBool::new(false);
    let outcome =
        run_study_with(&mut store, &lock, study, &mut ex, &interrupt, &mut |_| {}).unwrap();
    assert_eq!(outcome, RunOutcome::Finished);
    let rows = store.evaluations(study).unwrap();
    assert_eq!(rows.len(), mu * (generations + 1));
    let mut slots: Vec<(u64, usize)> = rows.iter().map(|r| (r.generation, r.index)).collect();
    slots.sort();
    let expected: Vec<(u64, usize)> = (0..mu * (generations + 1))
        .map(|b| ((b / mu) as u64, b % mu))
        .collect();
    assert_eq!(slots, expected);
    assert!(rows.iter().all(|r| r.feasible));
    assert_eq!(store.generations(study).unwrap().len(), generations + 1);
    let c = cluster.0.lock().unwrap();
    // Generation 0: one array of 3 tasks; then one single-task array per child, plus the
    // failed child's second submission.
    assert_eq!(c.submissions[0].1, vec![0, 1, 2]);
    let children = &c.submissions[1..];
    assert_eq!(children.len(), mu * generations + 1);
    assert!(children.iter().all(|(_, tasks)| tasks.len() == 1));
    assert_eq!(
        children.iter().filter(|(_, t)| t[0] == 5).count(),
        generations + 1
    );
    // Three children in flight at once, never more.
    assert_eq!(c.max_active, 3);
}

// ---- robust studies: every (evaluation, scenario) flight an array task ----------------------

/// A robust study (2 scenarios of `lab`, seed 7, mean) with 2 candidates, one flight per task:
/// flight f is scenario f mod 2 of evaluation f div 2.
fn setup_robust() -> Setup {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("robust.db");
    let set = ScenarioSet::builtin("lab").unwrap().unwrap();
    let robust = RobustSettings::new("lab", set, 2, 7, Statistic::Mean, None).unwrap();
    let config = StudyConfig::from_preset(
        Preset::Paper50,
        &Overrides {
            k: Some(3),
            design_count: Some(50),
            population: Some(4),
            generations: Some(1),
            track: Some("short".into()),
            robust: Some(robust),
            // Slurm studies fly every evaluation in full (ExecutorSettings::pruning).
            pruning: Some(false),
            ..Overrides::default()
        },
    )
    .unwrap();
    let mut store = Store::open(&db).unwrap();
    let study = create_study(&mut store, &config, &jc_design::Workbench::builtin()).unwrap();
    let reps = representatives(&store, &store.study(study).unwrap()).unwrap();
    let candidates = (0..2)
        .map(|i| {
            let r = &reps[i % reps.len()];
            let mut w = [1.0; 8];
            w[7] = 1.0 + 0.5 * i as f64;
            Candidate {
                cluster: r.cluster,
                design_id: r.design_id,
                params: r.params,
                weights: WeightMultipliers(w),
            }
        })
        .collect();
    Setup {
        chunk: 1,
        work: dir.path().join("work"),
        _dir: dir,
        db,
        study,
        config,
        candidates,
    }
}

/// The in-process evaluator's outcomes of the robust candidates (the same in every test).
fn robust_local(s: &Setup) -> &'static [Evaluated] {
    static LOCAL: std::sync::OnceLock<Vec<Evaluated>> = std::sync::OnceLock::new();
    LOCAL.get_or_init(|| {
        let evaluator =
            jc_study::FlightEvaluator::new(&s.config, &jc_design::Workbench::builtin()).unwrap();
        let local: Vec<Evaluated> = s
            .candidates
            .iter()
            .map(|c| jc_study::Evaluator::evaluate(&evaluator, c))
            .collect();
        assert!(
            local
                .iter()
                .flat_map(|e| &e.outcome.scenarios)
                .any(|sc| sc.feasible),
            "some scenario flies, so objectives are compared"
        );
        local
    })
}

/// Each delivered outcome is the local one, bit for bit: objectives, violation, reason and
/// every scenario's record.
fn check_robust(s: &Setup, sink: &FakeSink) {
    let local = robust_local(s);
    let bits = |o: Option<[f64; 2]>| o.map(|o| o.map(f64::to_bits));
    for (index, e) in &sink.delivered {
        let want = &local[*index].outcome;
        assert_eq!(&e.outcome, want, "index {index}");
        assert_eq!(bits(e.outcome.objectives), bits(want.objectives));
        assert_eq!(e.outcome.violation.to_bits(), want.violation.to_bits());
        assert_eq!(e.outcome.scenarios.len(), 2, "index {index}");
        for (got, want) in e.outcome.scenarios.iter().zip(&want.scenarios) {
            assert_eq!(bits(got.objectives), bits(want.objectives));
            assert_eq!(got.violation.to_bits(), want.violation.to_bits());
        }
    }
}

fn robust_cluster() -> FakeCluster {
    let cluster = FakeCluster::default();
    cluster.0.lock().unwrap().real_worker = true;
    cluster
}

/// (scenario index, set hash) of the one request of each flight's batch file.
fn requested_scenarios(ex: &SlurmExecutor, flights: u32) -> Vec<(usize, String)> {
    (0..flights)
        .map(|f| {
            let path = ex.dir().join(format!("generation-0000/chunk-{f}.json"));
            let batch: BatchFile =
                serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
            assert_eq!(batch.requests.len(), 1, "one flight per task");
            let sc = batch.requests[0]
                .scenario
                .clone()
                .expect("a scenario request");
            assert_eq!((sc.count, sc.seed), (2, 7));
            (sc.index, sc.set_sha256)
        })
        .collect()
}

#[test]
fn a_robust_generation_flies_each_scenario_as_an_array_task_and_delivers_the_local_outcomes() {
    let s = setup_robust();
    let cluster = robust_cluster();
    let mut ex = s.executor(&cluster, 1);
    let mut sink = FakeSink::new(&s.db, [0, 1]);
    s.run(&mut ex, &mut sink, &[0, 1]).unwrap();
    // One array: 2 evaluations × 2 scenarios.
    assert_eq!(cluster.submissions(), [("1".to_string(), vec![0, 1, 2, 3])]);
    let hash = s.config.robust.as_ref().unwrap().set_sha256.clone();
    assert_eq!(
        requested_scenarios(&ex, 4),
        [0, 1, 0, 1].map(|i| (i, hash.clone()))
    );
    assert_eq!(sink.indices(), [0, 1]);
    assert_eq!(sink.delivered.len(), 2, "each evaluation delivered once");
    check_robust(&s, &sink);
    assert!(
        s.chunks()
            .iter()
            .all(|c| c.1 == SlurmTaskState::Ingested && c.2 == 1)
    );
}

#[test]
fn a_stopped_robust_generation_resumes_from_the_scenarios_already_flown() {
    let s = setup_robust();
    let cluster = robust_cluster();
    // Scenario 1 of evaluation 1 hangs: evaluation 0 is in when the stop comes at the 6th
    // poll, evaluation 1 has only its scenario 0.
    cluster.script(3, &[Act::Hang]);
    let mut ex = s.executor(&cluster, 1);
    let mut sink = FakeSink::new(&s.db, [0, 1]);
    sink.stop_at_poll = Some(6);
    s.run(&mut ex, &mut sink, &[0, 1]).unwrap();
    assert_eq!(sink.indices(), [0]);
    check_robust(&s, &sink);
    assert_eq!(cluster.0.lock().unwrap().cancelled, ["1_3"]);
    let states: Vec<SlurmTaskState> = s.chunks().iter().map(|c| c.1).collect();
    assert_eq!(
        states,
        [
            SlurmTaskState::Ingested,
            SlurmTaskState::Ingested,
            SlurmTaskState::Ingested,
            SlurmTaskState::Cancelled
        ]
    );
    // Resumed: the flown scenario 0 of evaluation 1 is read again from its results file; only
    // the cancelled scenario flies again.
    let mut ex = s.executor(&cluster, 1);
    let mut sink = FakeSink::new(&s.db, [1]);
    s.run(&mut ex, &mut sink, &[1]).unwrap();
    assert_eq!(sink.indices(), [1]);
    check_robust(&s, &sink);
    assert_eq!(
        cluster.submissions(),
        [
            ("1".to_string(), vec![0, 1, 2, 3]),
            ("2".to_string(), vec![3])
        ]
    );
    assert_eq!(s.chunks()[2], (2, SlurmTaskState::Ingested, 1, 0));
    assert_eq!(s.chunks()[3], (3, SlurmTaskState::Ingested, 2, 0));
}

#[test]
fn an_interrupted_robust_generation_re_attaches_and_completes_its_evaluations() {
    let s = setup_robust();
    let cluster = robust_cluster();
    cluster.script(3, &[Act::Hang]);
    let mut ex = s.executor(&cluster, 1);
    let mut sink = FakeSink::new(&s.db, [0, 1]);
    sink.stop_at_poll = Some(6);
    sink.interrupted = true;
    s.run(&mut ex, &mut sink, &[0, 1]).unwrap();
    assert_eq!(sink.indices(), [0]);
    assert!(cluster.0.lock().unwrap().cancelled.is_empty());
    // The hanging scenario finishes while no runner watches; the next run takes it and the
    // scenario flown before, submitting nothing.
    cluster.0.lock().unwrap().release = true;
    let mut ex = s.executor(&cluster, 1);
    let mut sink = FakeSink::new(&s.db, [1]);
    s.run(&mut ex, &mut sink, &[1]).unwrap();
    assert_eq!(sink.indices(), [1]);
    check_robust(&s, &sink);
    assert_eq!(
        cluster.submissions().len(),
        1,
        "re-attached, not resubmitted"
    );
}

#[test]
fn a_worker_refuses_a_scenario_request_whose_set_hashes_otherwise() {
    let s = setup_robust();
    let spec = BatchSpec::new(&s.config, s.study).unwrap();
    let request = spec.flight_request("r".into(), &s.candidates[0], Some(1));
    let good = spec.batch_text(std::slice::from_ref(&request)).unwrap();
    let prepared = parse_batch(&good, "good.json", Path::new(".")).unwrap();
    assert_eq!(prepared[0].scenario.as_ref().unwrap().index, 1);
    let hash = request.scenario.as_ref().unwrap().set_sha256.clone();
    // Another hash than the set's, and another set under the study's hash.
    let mut wrong_hash = request.clone();
    wrong_hash.scenario.as_mut().unwrap().set_sha256 = "0".repeat(64);
    let mut other_set = request.clone();
    other_set
        .scenario
        .as_mut()
        .unwrap()
        .set
        .uncertainty
        .values_mut()
        .for_each(|r| r.max *= 2.0);
    for (bad, says) in [(wrong_hash, "0".repeat(64)), (other_set, hash)] {
        let text = spec.batch_text(&[bad]).unwrap();
        let e = parse_batch(&text, "bad.json", Path::new("."))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("request 0 ('r'): scenario.set_sha256: the scenario set 'lab' hashes to")
                && e.contains(&format!("not {says}")),
            "{e}"
        );
    }
    // A scenario outside the draw is refused too.
    let mut outside = request;
    outside.scenario.as_mut().unwrap().index = 2;
    let e = parse_batch(
        &spec.batch_text(&[outside]).unwrap(),
        "bad.json",
        Path::new("."),
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("scenario.index: 2 is not a scenario of a draw of 2"),
        "{e}"
    );
}

#[test]
fn a_robust_steady_state_study_flies_each_child_as_one_task_and_stores_the_local_outcomes() {
    use jc_store::RunnerLock;
    use jc_study::StudyMode;
    use jc_study::runner::{RunOutcome, run_study_with};
    use std::sync::atomic::AtomicBool;

    let s = setup_robust();
    // The same robust study, steady-state: generation 0 as one array of scenario flights, then
    // one single-task job per child flying its 2 scenarios.
    let mut config = s.config.clone();
    config.mode = StudyMode::SteadyState;
    let db = s.db.with_file_name("steady.db");
    let mut store = Store::open(&db).unwrap();
    let study = create_study(&mut store, &config, &jc_design::Workbench::builtin()).unwrap();
    let cluster = robust_cluster();
    cluster.0.lock().unwrap().cpus = Some(2);
    let settings = SlurmSettings {
        chunk: 1,
        retries: 0,
        workdir: Some(s.work.clone()),
        worker: Some(PathBuf::from("/bin/sh")),
        ..SlurmSettings::default()
    };
    let mut ex = SlurmExecutor::with_scheduler(
        &store.study(study).unwrap(),
        &config,
        settings,
        &db,
        Box::new(cluster.clone()),
    )
    .unwrap();
    ex.set_polling(Polling {
        file: Duration::from_millis(1),
        queue: Duration::ZERO,
        file_grace: Duration::ZERO,
        patience: Duration::from_secs(5),
    });
    let lock = RunnerLock::acquire(&db).unwrap();
    let interrupt = AtomicBool::new(false);
    let outcome =
        run_study_with(&mut store, &lock, study, &mut ex, &interrupt, &mut |_| {}).unwrap();
    assert_eq!(outcome, RunOutcome::Finished);
    let rows = store.evaluations(study).unwrap();
    assert_eq!(rows.len(), 8);
    {
        let c = cluster.0.lock().unwrap();
        assert_eq!(c.submissions[0].1, (0..8).collect::<Vec<u32>>());
        // Child (1, i) is task i of its job: one task of 2 scenario requests.
        assert_eq!(c.submissions.len(), 1 + 4);
        assert!(c.submissions[1..].iter().all(|(_, t)| t.len() == 1));
    }
    // Every stored row is the in-process evaluator's outcome of its candidate, bit for bit.
    let reps = representatives(&store, &store.study(study).unwrap()).unwrap();
    let evaluator =
        jc_study::FlightEvaluator::new(&config, &jc_design::Workbench::builtin()).unwrap();
    let bits = |o: Option<[f64; 2]>| o.map(|o| o.map(f64::to_bits));
    for row in &rows {
        let rep = reps.iter().find(|r| r.design_id == row.design_id).unwrap();
        let candidate = Candidate {
            cluster: row.cluster,
            design_id: row.design_id,
            params: rep.params,
            weights: WeightMultipliers(row.weights),
        };
        let local = jc_study::Evaluator::evaluate(&evaluator, &candidate).outcome;
        let at = (row.generation, row.index);
        assert_eq!(bits(row.objectives), bits(local.objectives), "{at:?}");
        assert_eq!(row.violation.to_bits(), local.violation.to_bits(), "{at:?}");
        assert_eq!(row.scenarios, local.scenarios, "{at:?}");
        assert_eq!(row.scenarios.len(), 2);
    }
}
