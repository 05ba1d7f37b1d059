//! The Slurm executor against a real (one-node) Slurm cluster, and its batch files without one.
//!
//! - The batch worker (`jetcodesign evaluate --batch`) gives bit-identical outcomes to the
//!   in-process evaluator for the requests the executor writes (no Slurm needed).
//! - A study run with `--executor slurm` stores exactly the evaluations of the same study run
//!   locally, also when one array task is cancelled mid-generation (it is submitted again).
//! - Stopped (its tasks are cancelled), interrupted (its tasks are left running) and killed
//!   (SIGKILL) mid-generation, it resumes by re-attaching to its job or submitting what is
//!   missing, with no evaluation lost or run twice.
//! - A design survey on Slurm flies every design to the local survey's objectives.
//! - A robust study on Slurm (every (evaluation, scenario) flight an array task), interrupted
//!   and resumed, stores the rows of the same study run locally, scenario rows included; a
//!   worker whose set hashes otherwise than the study's fails the study naming the hash.
//!
//! The Slurm tests need `sbatch` and a controller that answers `scontrol ping`
//! (`scripts/slurm.sh start`, which `scripts/test.sh` does as root). Without them they print
//! "skipped: Slurm not available" and return — except with CI=true, where they fail.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::{Mutex, OnceLock};
use std::time::{Duration, Instant};

use jc_flight::{Timings, WeightMultipliers};
use jc_study::designs::prepare;
use jc_study::executor::batch::{BatchSpec, Expected, label, read_results};
use jc_study::protocol::{WorkerFiles, worker_args};
use jc_study::{Candidate, Evaluator, FlightEvaluator, Overrides, Preset, StudyConfig};
use jc_testkit::{Cli, TrackFile};
use rusqlite::{Connection, OpenFlags};
use serde_json::Value;

const BIN: &str = env!("CARGO_BIN_EXE_jetcodesign");

fn without_timings(mut diagnostics: Value) -> Value {
    if let Some(flight) = diagnostics.get_mut("flight").and_then(Value::as_object_mut) {
        for t in Timings::FIELDS {
            flight.remove(t);
        }
    }
    diagnostics
}

// ---- the batch worker, without Slurm -------------------------------------------------------

/// Writes the executor's batch for `candidates`, runs the real worker on it, and checks each
/// outcome against the in-process evaluator's, bit for bit (timings aside).
fn worker_matches_in_process(dir: &Path, config: &StudyConfig, candidates: &[Candidate]) -> usize {
    let cli = Cli::new(BIN).threads(2);
    let spec = BatchSpec::new(config, 1).unwrap();
    let requests: Vec<_> = candidates
        .iter()
        .enumerate()
        .map(|(i, c)| spec.request(label(1, 0, i), c))
        .collect();
    let batch = dir.join(format!("{}.json", config.track.name()));
    let out = dir.join(format!("{}.out.json", config.track.name()));
    std::fs::write(&batch, spec.batch_text(&requests).unwrap()).unwrap();
    // The worker's command line exactly as the Slurm executor's task script spells it.
    let files = WorkerFiles {
        batch: batch.to_str().unwrap(),
        out: out.to_str().unwrap(),
        robot_record: None,
    };
    let args = worker_args(&files, 2);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    cli.ok(&args);
    let expected: Vec<Expected<'_>> = candidates
        .iter()
        .enumerate()
        .map(|(index, candidate)| Expected {
            index,
            label: label(1, 0, index),
            candidate,
        })
        .collect();
    let text = std::fs::read_to_string(&out).unwrap();
    let outcomes = read_results(&text, &expected).unwrap();
    let evaluator = FlightEvaluator::new(config, &jc_design::Workbench::builtin()).unwrap();
    let mut feasible = 0;
    for ((index, worker, wall_s), candidate) in outcomes.into_iter().zip(candidates) {
        let local = evaluator.evaluate(candidate);
        // Values, not JSON: everything but the timings is equal.
        assert_eq!(worker.outcome, local.outcome, "candidate {index}");
        let bits = |o: Option<[f64; 2]>| o.map(|o| o.map(f64::to_bits));
        assert_eq!(
            bits(worker.outcome.objectives),
            bits(local.outcome.objectives),
            "candidate {index}"
        );
        assert!(worker.outcome.flight.is_some(), "candidate {index} flew");
        assert!(wall_s > 0.0, "the worker's flight time is recorded");
        feasible += usize::from(local.outcome.objectives.is_some());
    }
    feasible
}

#[test]
fn batch_worker_outcomes_are_bit_identical_to_the_in_process_evaluator() {
    let dir = tempfile::tempdir().unwrap();
    let config = |track: String| {
        StudyConfig::from_preset(
            Preset::Paper50,
            &Overrides {
                track: Some(track),
                mpc_period_s: Some(0.01),
                k: Some(4),
                design_count: Some(50),
                ..Overrides::default()
            },
        )
        .unwrap()
    };
    // Representatives of a real clustering, with weights across the search range.
    let step = config(
        TrackFile::step("step", 0.3, 1.5, [0.02, 0.0, 0.05])
            .description("test")
            .write_in(dir.path(), "step.toml"),
    );
    let reps = prepare(&step, &jc_design::Workbench::builtin())
        .unwrap()
        .representatives;
    let weights = [
        [1.0; 8],
        [0.1, 10.0, 0.5, 2.0, 1.0, 0.3, 7.0, 1.5],
        [
            10f64.powf(0.37),
            10f64.powf(-0.81),
            1.0,
            1.0,
            10f64.powf(0.999),
            1.0,
            0.2,
            3.0,
        ],
        [0.1; 8],
    ];
    let candidates: Vec<Candidate> = reps
        .iter()
        .zip(weights)
        .map(|(r, w)| Candidate {
            cluster: r.cluster,
            design_id: r.design_id,
            params: r.params,
            weights: WeightMultipliers(w),
        })
        .collect();
    let feasible = worker_matches_in_process(dir.path(), &step, &candidates);
    assert!(feasible >= 1, "at least one successful flight is compared");

    // A 20 m jump no jet can follow: failed flights (diverging values, written as null).
    let jump = config(
        TrackFile::step("jump", 0.3, 1.5, [0.02, 0.0, 20.0])
            .description("test")
            .write_in(dir.path(), "jump.toml"),
    );
    let feasible = worker_matches_in_process(dir.path(), &jump, &candidates[..2]);
    assert_eq!(feasible, 0, "the jump fails");
}

// ---- against Slurm -------------------------------------------------------------------------

/// Whether a Slurm controller answers; panics under CI=true when it does not.
fn slurm_available() -> bool {
    let answers = |tool: &str, args: &[&str]| {
        Command::new(tool)
            .args(args)
            .output()
            .is_ok_and(|o| o.status.success() && String::from_utf8_lossy(&o.stdout).contains("UP"))
    };
    let sbatch = Command::new("sbatch")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success());
    if sbatch && answers("scontrol", &["ping"]) {
        return true;
    }
    let why = if sbatch {
        "`scontrol ping` does not report a controller UP"
    } else {
        "sbatch is not on the PATH"
    };
    if std::env::var("CI").is_ok_and(|v| v == "true" || v == "1") {
        panic!(
            "Slurm is not available ({why}) but CI is set: scripts/test.sh installs Slurm (as root) and starts it with scripts/slurm.sh start"
        );
    }
    eprintln!("skipped: Slurm not available ({why}); start one with scripts/slurm.sh start");
    false
}

/// One Slurm test at a time: each wants the one-node cluster to itself.
fn cluster() -> std::sync::MutexGuard<'static, ()> {
    static CLUSTER: Mutex<()> = Mutex::new(());
    CLUSTER.lock().unwrap_or_else(|e| e.into_inner())
}

/// The study of these tests: population 6, one generation of offspring = 12 flights on `short`.
fn run_args<'a>(db: &'a str, extra: &[&'a str]) -> Vec<&'a str> {
    let mut args = vec![
        "study",
        "run",
        "--preset",
        "paper-50",
        "--design-count",
        "50",
        "--k",
        "3",
        "--population",
        "6",
        "--generations",
        "1",
        "--track",
        "short",
        "--seed",
        "5",
        "--db",
        db,
    ];
    args.extend_from_slice(extra);
    args
}

const TOTAL: i64 = 12;

/// Every evaluation by (generation, index), without what differs between runs (row ids,
/// wall times, timestamps, timing diagnostics).
fn comparable(db: &str) -> Value {
    let cli = Cli::new(BIN).threads(2);
    let export: Value =
        serde_json::from_str(&cli.ok(&["study", "export", "1", "--format", "json", "--db", db]))
            .unwrap();
    let mut rows: Vec<Value> = export
        .as_array()
        .unwrap()
        .iter()
        .cloned()
        .map(|mut e| {
            let o = e.as_object_mut().unwrap();
            o.remove("evaluation_id");
            o.remove("wall_s");
            o.remove("finished_at");
            let d = o.remove("diagnostics").unwrap();
            o.insert("diagnostics".into(), without_timings(d));
            e
        })
        .collect();
    rows.sort_by_key(|r| (r["generation"].as_u64(), r["index"].as_u64()));
    let show: Value =
        serde_json::from_str(&cli.ok(&["study", "show", "1", "--json", "--db", db])).unwrap();
    let generations: Vec<Value> = show["generations"]
        .as_array()
        .unwrap()
        .iter()
        .map(|g| serde_json::json!([g["generation"], g["hypervolume"], g["front_size"]]))
        .collect();
    serde_json::json!({
        "evaluations": rows,
        "generations": generations,
        "reference": show["reference_point"],
        "state": show["state"],
        "config": show["config"],
    })
}

/// The local run of the test study, computed once.
fn local_reference() -> &'static Value {
    let cli = Cli::new(BIN).threads(2);
    static REFERENCE: OnceLock<Value> = OnceLock::new();
    REFERENCE.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let db = dir.path().join("local.db").display().to_string();
        let started = Instant::now();
        // Slurm studies fly every evaluation in full: compare with the same locally.
        cli.ok(&run_args(&db, &["--no-pruning"]));
        eprintln!("local reference: {:.1} s", started.elapsed().as_secs_f64());
        let reference = comparable(&db);
        assert_eq!(
            reference["evaluations"].as_array().unwrap().len(),
            TOTAL as usize
        );
        reference
    })
}

fn query<T: rusqlite::types::FromSql>(db: &Path, sql: &str) -> Option<T> {
    let conn = Connection::open_with_flags(db, OpenFlags::SQLITE_OPEN_READ_ONLY).ok()?;
    conn.query_row(sql, [], |r| r.get(0)).ok()
}

fn stored(db: &Path) -> i64 {
    query(db, "SELECT count(*) FROM evaluations").unwrap_or(0)
}

/// Polls until `ready()` gives something; panics if `child` exits first or after 90 s.
fn wait_for<T>(child: &mut Child, what: &str, mut ready: impl FnMut() -> Option<T>) -> T {
    let started = Instant::now();
    loop {
        if let Some(v) = ready() {
            return v;
        }
        if let Some(status) = child.try_wait().unwrap() {
            panic!("the study process exited ({status}) before {what}");
        }
        assert!(
            started.elapsed() < Duration::from_secs(90),
            "timed out waiting for {what}"
        );
        std::thread::sleep(Duration::from_millis(30));
    }
}

/// Slurm's state of array task `job_task` (`12_3`); empty when Slurm does not know it.
/// Tasks cancelled while still pending are only in the array's own record (index `N/A`).
fn task_state(job_task: &str) -> String {
    let (job, task) = job_task.split_once('_').unwrap();
    let out = Command::new("squeue")
        .args(["-h", "-r", "-t", "all", "-o", "%K %T", "-j", job])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    let state_of = |index: &str| {
        text.lines().find_map(|l| {
            let (k, state) = l.trim().split_once(' ')?;
            (k == index).then(|| state.to_string())
        })
    };
    state_of(task)
        .or_else(|| state_of("N/A"))
        .unwrap_or_default()
}

/// (chunk, job id) of the Slurm tasks of generation `g` in a given state.
fn tasks_in(db: &Path, g: u64, state: &str) -> Vec<(u32, String)> {
    let Ok(conn) = Connection::open_with_flags(db, OpenFlags::SQLITE_OPEN_READ_ONLY) else {
        return Vec::new();
    };
    let Ok(mut stmt) = conn.prepare(
        "SELECT chunk, job_id FROM slurm_tasks WHERE generation = ?1 AND state = ?2 AND job_id IS NOT NULL ORDER BY chunk",
    ) else {
        return Vec::new();
    };
    stmt.query_map(rusqlite::params![g as i64, state], |r| {
        Ok((r.get(0)?, r.get(1)?))
    })
    .map(|rows| rows.filter_map(Result::ok).collect())
    .unwrap_or_default()
}

fn slurm_run<'a>(db: &'a str, workdir: &'a str) -> Vec<&'a str> {
    run_args(
        db,
        &[
            "--executor",
            "slurm",
            "--slurm-chunk",
            "1",
            "--slurm-cpus-per-task",
            "1",
            "--workdir",
            workdir,
        ],
    )
}

#[test]
fn slurm_study_stores_the_local_evaluations_even_when_a_task_is_cancelled() {
    let cli = Cli::new(BIN).threads(2);
    if !slurm_available() {
        return;
    }
    let _cluster = cluster();
    let reference = local_reference();
    let dir = tempfile::tempdir().unwrap();
    let db_path = dir.path().join("slurm.db");
    let db = db_path.display().to_string();
    let workdir = dir.path().join("work").display().to_string();
    // A worker that waits 4 s before flying: a `short` flight takes well under a second, so
    // without the wait a task may write its results before the cancel reaches it (then the
    // runner rightly ingests them and nothing is re-submitted). 2 s was seen too short once on a
    // loaded machine (the check-then-cancel took long enough for the task to finish). The flights are the same binary's.
    let worker = dir.path().join("slow-worker.sh");
    std::fs::write(
        &worker,
        format!(
            "#!/bin/sh\nsleep 4\nexec '{}' \"$@\"\n",
            env!("CARGO_BIN_EXE_jetcodesign")
        ),
    )
    .unwrap();
    std::fs::set_permissions(&worker, std::os::unix::fs::PermissionsExt::from_mode(0o755)).unwrap();
    let worker = worker.display().to_string();
    let mut args = slurm_run(&db, &workdir);
    args.extend(["--slurm-worker", &worker]);
    let started = Instant::now();
    let mut child = cli
        .command(&args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Cancel one array task of generation 0 that is running and has not written its results.
    let (chunk, job) = wait_for(&mut child, "a running task to cancel", || {
        tasks_in(&db_path, 0, "running")
            .into_iter()
            .chain(tasks_in(&db_path, 0, "pending"))
            .find(|(chunk, job)| {
                let gen_dir = std::fs::read_dir(dir.path().join("work"))
                    .ok()
                    .and_then(|mut d| d.next())
                    .and_then(Result::ok)
                    .map(|e| e.path().join("generation-0000"));
                let done =
                    gen_dir.is_some_and(|d| d.join(format!("chunk-{chunk}.out.json")).exists());
                if done || task_state(&format!("{job}_{chunk}")) != "RUNNING" {
                    return false;
                }
                let status = Command::new("scancel")
                    .arg(format!("{job}_{chunk}"))
                    .status()
                    .unwrap();
                assert!(status.success());
                // It counts only if the task was really cancelled, not finished meanwhile.
                let deadline = Instant::now() + Duration::from_secs(10);
                loop {
                    let s = task_state(&format!("{job}_{chunk}"));
                    if s == "CANCELLED" {
                        return true;
                    }
                    if s == "COMPLETED" || Instant::now() > deadline {
                        return false;
                    }
                    std::thread::sleep(Duration::from_millis(50));
                }
            })
    });
    let out = child.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    eprintln!(
        "slurm run with a cancelled task: {:.1} s",
        started.elapsed().as_secs_f64()
    );
    assert!(
        stdout.contains(&format!("study 1 finished: {TOTAL} evaluations")),
        "{stdout}"
    );
    assert!(
        stdout.contains(&format!(
            "array task {job}_{chunk} ended CANCELLED without results; submitting it again"
        )),
        "{stdout}"
    );
    // The cancelled chunk ran again in a new job, and was ingested once.
    let (submissions, failures, state, last_job): (i64, i64, String, String) = {
        let conn = Connection::open_with_flags(&db_path, OpenFlags::SQLITE_OPEN_READ_ONLY).unwrap();
        conn.query_row(
            "SELECT submissions, failures, state, job_id FROM slurm_tasks WHERE generation = 0 AND chunk = ?1",
            [chunk],
            |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?, r.get(3)?)),
        )
        .unwrap()
    };
    assert_eq!((submissions, failures, state.as_str()), (2, 1, "ingested"));
    assert_ne!(last_job, job);
    // One job array per generation plus the re-submission; every task ingested.
    assert_eq!(
        query::<i64>(&db_path, "SELECT count(*) FROM slurm_tasks"),
        Some(TOTAL)
    );
    assert_eq!(
        query::<i64>(
            &db_path,
            "SELECT count(*) FROM slurm_tasks WHERE state = 'ingested'"
        ),
        Some(TOTAL)
    );
    assert_eq!(
        query::<i64>(
            &db_path,
            "SELECT count(DISTINCT generation * 100 + idx) FROM evaluations"
        ),
        Some(TOTAL)
    );
    assert_eq!(&comparable(&db), reference);
    let show = cli.ok(&["study", "show", "1", "--db", &db]);
    assert!(
        show.contains("executor     slurm (partition default, 1 evaluations per task"),
        "{show}"
    );
    assert!(show.contains("slurm        generation 1: job"), "{show}");
}

#[test]
fn stopped_interrupted_and_killed_slurm_study_resumes_without_loss_or_repeat() {
    let cli = Cli::new(BIN).threads(2);
    if !slurm_available() {
        return;
    }
    let _cluster = cluster();
    let reference = local_reference();
    let dir = tempfile::tempdir().unwrap();
    let db_path = dir.path().join("slurm.db");
    let db = db_path.display().to_string();
    let workdir = dir.path().join("work").display().to_string();

    // 1. Stopped from another terminal after the first stored evaluation: its tasks are cancelled.
    let mut child = cli
        .command(&slurm_run(&db, &workdir))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    wait_for(&mut child, "a first evaluation", || {
        (stored(&db_path) >= 1).then_some(())
    });
    let stop = cli.ok(&["study", "stop", "1", "--db", &db]);
    assert!(stop.contains("stop requested"), "{stop}");
    let out = child.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.contains("generation 0: cancelled Slurm task"),
        "{stdout}"
    );
    assert!(stdout.contains("study 1 stopped after"), "{stdout}");
    let after_stop = stored(&db_path);
    assert!(
        (1..6).contains(&after_stop),
        "{after_stop} evaluations after the stop"
    );
    let cancelled = tasks_in(&db_path, 0, "cancelled");
    assert!(!cancelled.is_empty(), "{stdout}");
    for (chunk, job) in &cancelled {
        let s = task_state(&format!("{job}_{chunk}"));
        assert!(
            ["CANCELLED", "COMPLETING", "COMPLETED"].contains(&s.as_str()),
            "task {job}_{chunk} is {s} after the stop"
        );
    }

    // 2. Resumed (the cancelled tasks are submitted again) and interrupted by Ctrl-C in
    //    generation 0: the runner leaves its tasks running for the next resume.
    let mut child = cli
        .command(&["study", "resume", "1", "--db", &db])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    wait_for(&mut child, "an evaluation after the resume", || {
        let n = stored(&db_path);
        (n > after_stop && n < 5).then_some(())
    });
    let sigint = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(sigint.success());
    let out = child.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.contains("generation 0: leaving Slurm job"),
        "{stdout}"
    );
    let after_interrupt = stored(&db_path);
    assert!(
        after_interrupt < 6,
        "{after_interrupt} evaluations after Ctrl-C"
    );
    let left = [
        tasks_in(&db_path, 0, "pending"),
        tasks_in(&db_path, 0, "running"),
    ]
    .concat();
    assert!(!left.is_empty(), "tasks left in flight");
    for (chunk, job) in &left {
        let s = task_state(&format!("{job}_{chunk}"));
        assert!(
            ["PENDING", "RUNNING", "COMPLETING", "COMPLETED"].contains(&s.as_str()),
            "task {job}_{chunk} is {s} after Ctrl-C: it should have been left running"
        );
    }

    // 3. Resumed: it re-attaches to the job the interrupted runner left; killed (SIGKILL)
    //    in the middle of generation 1.
    let mut child = cli
        .command(&["study", "resume", "1", "--db", &db])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    wait_for(&mut child, "an evaluation of generation 1", || {
        let n = stored(&db_path);
        (n > 6 && n < TOTAL).then_some(())
    });
    child.kill().unwrap();
    let out = child.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("generation 0: re-attaching to Slurm job"),
        "{stdout}"
    );
    let after_kill = stored(&db_path);
    assert!(
        after_kill < TOTAL,
        "killed after the last generation closed"
    );
    let in_flight = tasks_in(&db_path, 1, "pending").len() + tasks_in(&db_path, 1, "running").len();
    assert!(
        in_flight >= 1,
        "the killed runner left tasks queued or running"
    );
    let stop = cli.ok(&["study", "stop", "1", "--db", &db]);
    assert!(stop.contains("not being run by any process"), "{stop}");

    // 4. Resumed to the end, re-attaching again.
    let out = cli.run(&["study", "resume", "1", "--db", &db]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.contains("generation 1: re-attaching to Slurm job"),
        "{stdout}"
    );
    assert!(
        stdout.contains(&format!("study 1 finished: {TOTAL} evaluations")),
        "{stdout}"
    );
    assert_eq!(stored(&db_path), TOTAL);
    assert_eq!(
        query::<i64>(
            &db_path,
            "SELECT count(DISTINCT generation * 100 + idx) FROM evaluations"
        ),
        Some(TOTAL)
    );
    assert_eq!(&comparable(&db), reference);
}

/// The CLI refuses Slurm options without `--executor slurm`, before writing anything.
#[test]
fn slurm_options_need_the_slurm_executor() {
    let cli = Cli::new(BIN).threads(2);
    let dir = tempfile::tempdir().unwrap();
    let db: PathBuf = dir.path().join("x.db");
    let out = cli.run(&run_args(db.to_str().unwrap(), &["--slurm-chunk", "2"]));
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("--slurm-chunk needs --executor slurm"),
        "{stderr}"
    );
    assert!(!db.exists(), "nothing written");
    let out = cli.run(&run_args(
        db.to_str().unwrap(),
        &["--executor", "slurm", "--slurm-chunk", "0"],
    ));
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("--slurm-chunk: must be at least 1"),
        "{stderr}"
    );
    assert!(!db.exists(), "nothing written");
}

/// A design survey on the Slurm executor flies every design to the same objectives as the local
/// pool (a survey is a study with one generation: the same executor path).
#[test]
fn a_survey_on_slurm_equals_the_local_survey() {
    let cli = Cli::new(BIN).threads(2);
    if !slurm_available() {
        return;
    }
    let _cluster = cluster();
    let dir = tempfile::tempdir().unwrap();
    let survey = [
        "survey",
        "run",
        "--design-count",
        "12",
        "--k",
        "3",
        "--track",
        "short",
    ];
    let flights = |db: &Path, extra: &[&str]| -> Vec<(u64, Value)> {
        let db = db.display().to_string();
        let mut args: Vec<&str> = survey.to_vec();
        args.extend(["--db", &db]);
        args.extend(extra);
        let out = cli.ok(&args);
        assert!(out.contains("survey 1 finished: 12 flights"), "{out}");
        let report: Value =
            serde_json::from_str(&cli.ok(["survey", "show", "1", "--json", "--db", &db])).unwrap();
        let mut flights: Vec<(u64, Value)> = report["flights"]
            .as_array()
            .unwrap()
            .iter()
            .map(|f| (f["design_id"].as_u64().unwrap(), f["objectives"].clone()))
            .collect();
        flights.sort_by_key(|(id, _)| *id);
        flights
    };
    let local = flights(&dir.path().join("local.db"), &[]);
    let workdir = dir.path().join("work").display().to_string();
    let slurm = flights(
        &dir.path().join("slurm.db"),
        &["--executor", "slurm", "--workdir", &workdir],
    );
    assert_eq!(local.len(), 12);
    assert!(local.iter().any(|(_, o)| o.is_array()), "some design flies");
    assert_eq!(
        slurm, local,
        "the same objectives, bit for bit, design by design"
    );
}

// ---- robust studies: every (evaluation, scenario) flight an array task --------------------

/// The robust study of these tests: population 4, one generation of offspring = 8
/// evaluations on `short`, each the mean of 2 scenarios of `lab` (seed 7).
fn robust_args<'a>(db: &'a str, extra: &[&'a str]) -> Vec<&'a str> {
    let mut args = vec![
        "study",
        "run",
        "--preset",
        "paper-50",
        "--design-count",
        "50",
        "--k",
        "3",
        "--population",
        "4",
        "--generations",
        "1",
        "--track",
        "short",
        "--seed",
        "5",
        "--scenarios",
        "lab",
        "--scenario-count",
        "2",
        "--scenario-seed",
        "7",
        "--robust",
        "mean",
        "--db",
        db,
    ];
    args.extend_from_slice(extra);
    args
}

const ROBUST_TOTAL: i64 = 8;

/// The robust study on Slurm, one scenario flight per task.
fn robust_slurm_run<'a>(db: &'a str, workdir: &'a str, extra: &[&'a str]) -> Vec<&'a str> {
    let mut slurm = vec![
        "--executor",
        "slurm",
        "--slurm-chunk",
        "1",
        "--slurm-cpus-per-task",
        "1",
        "--workdir",
        workdir,
    ];
    slurm.extend_from_slice(extra);
    robust_args(db, &slurm)
}

#[test]
fn a_robust_study_on_slurm_interrupted_and_resumed_equals_the_local_one() {
    let cli = Cli::new(BIN).threads(2);
    if !slurm_available() {
        return;
    }
    let _cluster = cluster();
    let dir = tempfile::tempdir().unwrap();
    let local_db = dir.path().join("local.db").display().to_string();
    let started = Instant::now();
    // Slurm studies fly every evaluation in full: compare with the same locally.
    cli.ok(robust_args(&local_db, &["--no-pruning"]));
    eprintln!(
        "local robust study: {:.1} s",
        started.elapsed().as_secs_f64()
    );
    let reference = comparable(&local_db);
    let rows = reference["evaluations"].as_array().unwrap();
    assert_eq!(rows.len(), ROBUST_TOTAL as usize);
    assert!(
        rows.iter()
            .flat_map(|e| e["scenarios"].as_array().unwrap())
            .any(|s| s["feasible"] == true),
        "some scenario flies, so objectives are compared"
    );

    let db_path = dir.path().join("slurm.db");
    let db = db_path.display().to_string();
    let workdir = dir.path().join("work").display().to_string();
    // Interrupted (Ctrl-C) in generation 0, once an evaluation (both its scenarios) is in.
    let started = Instant::now();
    let mut child = cli
        .command(robust_slurm_run(&db, &workdir, &[]))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    wait_for(&mut child, "a first robust evaluation", || {
        (stored(&db_path) >= 1).then_some(())
    });
    let sigint = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(sigint.success());
    let out = child.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.contains("array tasks of up to 1 scenario flight"),
        "{stdout}"
    );
    let after_interrupt = stored(&db_path);
    assert!(
        after_interrupt < ROBUST_TOTAL,
        "{after_interrupt} evaluations after Ctrl-C"
    );

    // Resumed to the end: it takes what the tasks left meanwhile and flies the rest.
    let out = cli.run(["study", "resume", "1", "--db", &db]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.contains(&format!("study 1 finished: {ROBUST_TOTAL} evaluations")),
        "{stdout}"
    );
    eprintln!(
        "robust study on slurm, interrupted and resumed: {:.1} s",
        started.elapsed().as_secs_f64()
    );
    // One task per (evaluation, scenario), each ingested; every scenario stored once.
    let flights = 2 * ROBUST_TOTAL;
    assert_eq!(
        query::<i64>(&db_path, "SELECT count(*) FROM slurm_tasks"),
        Some(flights)
    );
    assert_eq!(
        query::<i64>(
            &db_path,
            "SELECT count(*) FROM slurm_tasks WHERE state = 'ingested'"
        ),
        Some(flights)
    );
    assert_eq!(
        query::<i64>(&db_path, "SELECT count(*) FROM evaluation_scenarios"),
        Some(flights)
    );
    // Objectives, violations, reasons and every scenario row, bit for bit (JSON numbers in
    // their shortest round-trip form).
    assert_eq!(comparable(&db), reference);
}

#[test]
fn a_robust_slurm_worker_given_another_set_hash_fails_the_study_naming_it() {
    let cli = Cli::new(BIN).threads(2);
    if !slurm_available() {
        return;
    }
    let _cluster = cluster();
    let dir = tempfile::tempdir().unwrap();
    // A worker that changes the set's hash in its batch file before flying it.
    let worker = dir.path().join("tampering-worker.sh");
    std::fs::write(
        &worker,
        format!(
            "#!/bin/sh\nsed -i 's/\"set_sha256\":\"/\"set_sha256\":\"0/' \"$3\"\nexec '{BIN}' \"$@\"\n"
        ),
    )
    .unwrap();
    std::fs::set_permissions(&worker, std::os::unix::fs::PermissionsExt::from_mode(0o755)).unwrap();
    let worker = worker.display().to_string();
    let db = dir.path().join("bad.db").display().to_string();
    let workdir = dir.path().join("work").display().to_string();
    let args = robust_slurm_run(
        &db,
        &workdir,
        &["--slurm-retries", "0", "--slurm-worker", &worker],
    );
    let err = cli.fails(&args);
    assert!(
        err.contains("scenario.set_sha256: the scenario set 'lab' hashes to")
            && err.contains("the worker would fly other scenarios than the study"),
        "{err}"
    );
    assert!(err.contains("(evaluation, scenario) flights"), "{err}");
}
