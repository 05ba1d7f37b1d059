//! Integration tests of `jetcodesign study …` (the real binary, real flights on a short track):
//! a study interrupted by Ctrl-C, stopped by `study stop`, then killed with SIGKILL in the middle of a generation,
//! resumes to exactly the results of an uninterrupted run; bad input writes nothing.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use jc_testkit::{Cli, TrackFile, assert_no_panic};
use rusqlite::{Connection, OpenFlags};
use serde_json::Value;

const BIN: &str = env!("CARGO_BIN_EXE_jetcodesign");

/// Hover, then rise 5 cm in the last 0.7 s of a track `duration_s` long.
fn tiny_track(duration_s: f64) -> TrackFile {
    TrackFile::step("tiny", duration_s - 0.7, duration_s, [0.0, 0.0, 0.05])
        .description("hover, 5 cm step")
}

/// The test track and its duration: long enough that one flight takes about 0.4 s of wall
/// time (so a study can be caught in the middle of a generation by polling its database),
/// at least 1 s, at most 30 s. The cost per simulated second is measured with `fly` first,
/// so the tests keep their timing whichever QP backend is the default.
fn study_track(dir: &Path) -> (String, f64) {
    let probe = dir.join("probe.toml");
    tiny_track(1.0).write(&probe);
    let started = Instant::now();
    Cli::new(BIN).threads(2).ok(&[
        "fly",
        "--track",
        probe.to_str().unwrap(),
        "--mpc-period-ms",
        "10",
    ]);
    let per_sim_s = started.elapsed().as_secs_f64();
    let duration_s = (0.4 / per_sim_s).clamp(1.0, 30.0).round();
    eprintln!("probe flight: {per_sim_s:.3} s per simulated second; study track {duration_s} s");
    let path = dir.join("tiny.toml");
    tiny_track(duration_s).write(&path);
    (path.display().to_string(), duration_s)
}

/// A small study: 200 designs, K 10, population 4, 2 generations = 12 flights.
fn run_args<'a>(track: &'a str, db: &'a str) -> Vec<&'a str> {
    vec![
        "study",
        "run",
        "--preset",
        "paper-50",
        "--design-count",
        "200",
        "--k",
        "10",
        "--population",
        "4",
        "--generations",
        "2",
        "--track",
        track,
        "--mpc-period-ms",
        "10",
        "--seed",
        "3",
        "--db",
        db,
    ]
}

fn count(db: &Path, sql: &str) -> Option<i64> {
    let conn = Connection::open_with_flags(db, OpenFlags::SQLITE_OPEN_READ_ONLY).ok()?;
    conn.query_row(sql, [], |r| r.get(0)).ok()
}

/// Evaluations stored in all, and in generation 1.
fn stored(db: &Path) -> (i64, i64) {
    (
        count(db, "SELECT count(*) FROM evaluations").unwrap_or(0),
        count(db, "SELECT count(*) FROM evaluations WHERE generation = 1").unwrap_or(0),
    )
}

/// Polls the database until `ready(total, generation 1)` holds; panics if the child exits first.
fn wait_until(db: &Path, child: &mut Child, ready: impl Fn(i64, i64) -> bool) {
    let started = Instant::now();
    loop {
        let (total, gen1) = stored(db);
        if ready(total, gen1) {
            return;
        }
        if let Some(status) = child.try_wait().unwrap() {
            panic!(
                "the study process exited ({status}) at {total} evaluations, {gen1} in generation 1"
            );
        }
        assert!(
            started.elapsed() < Duration::from_secs(120),
            "timed out at {total} evaluations"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

fn state(db: &str) -> String {
    let list: Value = serde_json::from_str(
        &Cli::new(BIN)
            .threads(2)
            .ok(&["study", "list", "--json", "--db", db]),
    )
    .unwrap();
    list[0]["state"].as_str().unwrap().to_string()
}

/// Every evaluation without what legitimately differs between runs (row ids, which follow
/// the order evaluations finished in; wall times; timestamps; timing diagnostics).
fn comparable_export(db: &str) -> Vec<Value> {
    let json: Value = serde_json::from_str(
        &Cli::new(BIN)
            .threads(2)
            .ok(&["study", "export", "1", "--format", "json", "--db", db]),
    )
    .unwrap();
    let mut rows: Vec<Value> = json
        .as_array()
        .unwrap()
        .iter()
        .map(|e| {
            serde_json::json!({
                "slot": [e["generation"], e["index"]],
                "design_id": e["design_id"],
                "cluster": e["cluster"],
                "weights": e["weights"],
                "mse_total_m2": e["mse_total_m2"],
                "energy_j": e["energy_j"],
                "feasible": e["feasible"],
                "violation": e["violation"],
                "failure_reason": e["failure_reason"],
                "on_front": e["on_front"],
                "qp_failures": e["diagnostics"]["flight"]["qp_failures"],
                "max_com_error_m": e["diagnostics"]["flight"]["max_com_error_m"],
            })
        })
        .collect();
    rows.sort_by_key(|r| {
        (
            r["slot"][0].as_u64().unwrap(),
            r["slot"][1].as_u64().unwrap(),
        )
    });
    rows
}

fn comparable_show(db: &str) -> Value {
    let s: Value = serde_json::from_str(
        &Cli::new(BIN)
            .threads(2)
            .ok(&["study", "show", "1", "--json", "--db", db]),
    )
    .unwrap();
    let generations: Vec<Value> = s["generations"]
        .as_array()
        .unwrap()
        .iter()
        .map(|g| serde_json::json!([g["generation"], g["hypervolume"], g["front_size"]]))
        .collect();
    let front: Vec<Value> = s["front"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            serde_json::json!([
                p["generation"],
                p["index"],
                p["mse_total_m2"],
                p["energy_j"]
            ])
        })
        .collect();
    serde_json::json!({
        "config": s["config"],
        "reference": s["reference_point"],
        "state": s["state"],
        "design_set_hash": s["design_set_hash"],
        "clustering_hash": s["clustering_hash"],
        "generations": generations,
        "front": front,
    })
}

#[test]
fn interrupted_stopped_and_killed_study_resumes_to_the_uninterrupted_results() {
    let dir = tempfile::tempdir().unwrap();
    let (track, duration_s) = study_track(dir.path());
    let reference_db = dir.path().join("reference.db").display().to_string();
    let db_path: PathBuf = dir.path().join("interrupted.db");
    let db = db_path.display().to_string();

    // The uninterrupted run, on two threads; stdout is a pipe, so progress comes as plain lines.
    let out = Cli::new(BIN)
        .threads(2)
        .ok(&run_args(&track, &reference_db));
    assert!(out.contains("created study 1"), "{out}");
    assert!(out.contains("generation 1/2 evaluation 5/12"), "{out}");
    assert!(out.contains("ETA") && out.contains("hypervolume"), "{out}");
    assert!(out.contains("generation 2/2 closed: hypervolume"), "{out}");
    assert!(out.contains("study 1 finished: 12 evaluations"), "{out}");
    assert_eq!(state(&reference_db), "finished");

    // 1. Started on one thread and interrupted by Ctrl-C (SIGINT) after its first evaluation.
    let one = Cli::new(BIN).threads(1);
    let mut child = one
        .command(&run_args(&track, &db))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    wait_until(&db_path, &mut child, |total, _| total >= 1);
    let sigint = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(sigint.success());
    let out = child.wait_with_output().unwrap();
    let (stdout, stderr) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    assert!(out.status.success(), "{stderr}");
    assert_no_panic("study run (interrupted)", &stderr);
    assert!(
        stderr.contains("stopping after the running evaluations finish"),
        "{stderr}"
    );
    assert!(stdout.contains("study 1 stopped after"), "{stdout}");
    assert_eq!(state(&db), "stopped");
    let (after_interrupt, _) = stored(&db_path);
    assert!(
        (1..4).contains(&after_interrupt),
        "{after_interrupt} evaluations after Ctrl-C"
    );

    // 2. Resumed, and stopped from "another terminal" after one more evaluation.
    let mut child = one
        .command(&["study", "resume", "1", "--db", &db])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    wait_until(&db_path, &mut child, |total, _| total > after_interrupt);
    let stop = Cli::new(BIN)
        .threads(2)
        .ok(&["study", "stop", "1", "--db", &db]);
    assert!(stop.contains("stop requested"), "{stop}");
    let out = child.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("study 1 stopped after"), "{stdout}");
    assert_eq!(state(&db), "stopped");
    let (after_stop, _) = stored(&db_path);
    assert!(
        after_stop > after_interrupt && after_stop < 12,
        "{after_stop} evaluations after the stop"
    );

    // 3. Resumed on one thread and killed (SIGKILL) as soon as it stored a generation-1 row.
    let mut child = one
        .command(&["study", "resume", "1", "--db", &db])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    wait_until(&db_path, &mut child, |total, gen1| {
        total > after_stop && gen1 >= 1
    });
    child.kill().unwrap();
    child.wait().unwrap();
    let (_, gen1) = stored(&db_path);
    assert!(
        (1..4).contains(&gen1),
        "killed with {gen1} of 4 generation-1 rows: not mid-generation"
    );
    assert_eq!(
        count(&db_path, "SELECT count(*) FROM generations"),
        Some(1),
        "only generation 0 closed"
    );
    // The killed runner could not record anything: the study still reads `running`, and
    // `study stop` recognises that no process holds it any more.
    assert_eq!(state(&db), "running");
    let stop = Cli::new(BIN)
        .threads(2)
        .ok(&["study", "stop", "1", "--db", &db]);
    assert!(stop.contains("not being run by any process"), "{stop}");
    assert_eq!(state(&db), "stopped");

    // 4. Resumed on two threads to the end.
    let out = Cli::new(BIN)
        .threads(2)
        .run(&["study", "resume", "1", "--db", &db]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.contains(&format!("{} of 12 evaluations stored", 4 + gen1)),
        "{stdout}"
    );
    assert!(
        stdout.contains("study 1 finished: 12 evaluations"),
        "{stdout}"
    );

    // No evaluation lost or duplicated: one row per (generation, index) slot.
    assert_eq!(
        count(&db_path, "SELECT count(*) FROM evaluations"),
        Some(12)
    );
    assert_eq!(
        count(
            &db_path,
            "SELECT count(DISTINCT generation * 100 + idx) FROM evaluations"
        ),
        Some(12)
    );
    let reference = comparable_export(&reference_db);
    assert_eq!(reference.len(), 12);
    assert_eq!(comparable_export(&db), reference);
    assert_eq!(comparable_show(&db), comparable_show(&reference_db));

    // The readers: list, show (text) with the front table, export to CSV.
    let list = Cli::new(BIN).threads(2).ok(&["study", "list", "--db", &db]);
    assert!(
        list.contains("finished") && list.contains("12/12") && list.contains("3/3"),
        "{list}"
    );
    let show = Cli::new(BIN)
        .threads(2)
        .ok(&["study", "show", "1", "--db", &db]);
    assert!(show.contains("state        finished"), "{show}");
    assert!(
        show.contains("MSE_total_m2") && show.contains("w_uth") && show.contains("cluster"),
        "{show}"
    );
    let on_front = reference
        .iter()
        .filter(|e| e["on_front"] == Value::Bool(true))
        .count();
    assert!(on_front >= 1);
    assert!(
        show.contains(&format!("front ({on_front} points")),
        "{show}"
    );
    let csv_path = dir.path().join("all.csv");
    Cli::new(BIN).threads(2).ok(&[
        "study",
        "export",
        "1",
        "--format",
        "csv",
        "--out",
        csv_path.to_str().unwrap(),
        "--db",
        &db,
    ]);
    let csv = std::fs::read_to_string(&csv_path).unwrap();
    assert_eq!(csv.lines().count(), 13, "header + 12 evaluations");
    assert!(csv.starts_with("evaluation_id,generation,index,design_id,cluster,w_x,"));
    let again = Cli::new(BIN)
        .threads(2)
        .ok(&["study", "resume", "1", "--db", &db]);
    assert!(again.contains("already finished"), "{again}");

    // A replay log on demand: flown again once, then read back from the database.
    let first = Cli::new(BIN)
        .threads(2)
        .ok(&["study", "export", "1", "--format", "json", "--db", &db]);
    let first: Value = serde_json::from_str(&first).unwrap();
    // A feasible flight flies the whole track, so its log covers it (random weights can fail early).
    let feasible = first
        .as_array()
        .unwrap()
        .iter()
        .find(|e| e["feasible"] == Value::Bool(true))
        .expect("at least one feasible evaluation");
    let eval_id = feasible["evaluation_id"].as_i64().unwrap().to_string();
    let log_path = dir.path().join("log.json");
    let log_file = log_path.to_str().unwrap();
    let args = [
        "study",
        "log",
        "1",
        "--evaluation",
        &eval_id,
        "--out",
        log_file,
        "--db",
        &db,
    ];
    let flown = Cli::new(BIN).threads(2).run(&args);
    assert!(String::from_utf8_lossy(&flown.stderr).contains("flown again and stored"));
    let log_bytes = std::fs::read(&log_path).unwrap();
    let stored = Cli::new(BIN).threads(2).run(&args);
    assert!(!String::from_utf8_lossy(&stored.stderr).contains("flown again"));
    assert_eq!(std::fs::read(&log_path).unwrap(), log_bytes);
    let log: Value = serde_json::from_slice(&log_bytes).unwrap();
    let samples = log["samples"].as_array().unwrap();
    // 50 Hz over the track: samples at 0, 20, …, duration − 20 ms.
    let n = (duration_s * 50.0).round() as usize;
    assert_eq!(samples.len(), n);
    let last_ref_z = samples[n - 1]["com_ref_m"][2].as_f64().unwrap();
    // 20 ms before the end of the 0.7 s minimum-jerk rise the reference is within 1 mm of its 5 cm goal.
    assert!((last_ref_z - 0.05).abs() < 1e-3, "{last_ref_z}");
}

fn bytes(path: &Path) -> Vec<u8> {
    std::fs::read(path).unwrap()
}

#[test]
fn bad_input_is_refused_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let (track, _) = study_track(dir.path());
    let fresh = dir.path().join("fresh.db").display().to_string();
    let with = |extra: &[&str]| -> Vec<String> {
        let mut a: Vec<String> = run_args(&track, &fresh)
            .iter()
            .map(|s| s.to_string())
            .collect();
        for pair in extra.chunks(2) {
            let i = a.iter().position(|x| x == pair[0]).unwrap();
            a[i + 1] = pair[1].to_string();
        }
        a
    };
    let cases: [(&[&str], &str); 8] = [
        (&["--preset", "paper-75"], "unknown preset 'paper-75'"),
        (&["--population", "3"], "population = 3"),
        (&["--population", "5"], "must be even"),
        (&["--k", "201"], "k = 201"),
        (&["--generations", "0"], "generations = 0"),
        (&["--design-count", "0"], "design_count = 0"),
        (
            &["--track", "/nonexistent/track.toml"],
            "/nonexistent/track.toml",
        ),
        (&["--mpc-period-ms", "7"], "mpc_period_ms = 7"),
    ];
    for (extra, message) in cases {
        let args = with(extra);
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let err = Cli::new(BIN).threads(2).fails(&args);
        assert!(err.contains(message), "{extra:?}: {err}");
        assert!(
            !Path::new(&fresh).exists(),
            "{extra:?} created the database"
        );
    }
    let list = Cli::new(BIN)
        .threads(2)
        .ok(&["study", "list", "--db", &fresh]);
    assert!(list.contains("no studies"), "{list}");
    assert!(!Path::new(&fresh).exists(), "list created the database");

    // An empty database: unknown ids are named, and nothing changes.
    let empty = dir.path().join("empty.db");
    drop(jc_store::Store::open(&empty).unwrap());
    let e = empty.display().to_string();
    let before = bytes(&empty);
    for cmd in [
        vec!["study", "show", "5", "--db", &e],
        vec!["study", "resume", "5", "--db", &e],
        vec!["study", "stop", "5", "--db", &e],
        vec!["study", "export", "5", "--format", "csv", "--db", &e],
    ] {
        let err = Cli::new(BIN).threads(2).fails(&cmd);
        assert!(err.contains("no study with id 5"), "{cmd:?}: {err}");
    }
    assert_eq!(bytes(&empty), before);

    // A database from a newer jetcodesign.
    let newer = dir.path().join("newer.db");
    Connection::open(&newer)
        .unwrap()
        .execute_batch(
            "CREATE TABLE schema_version (version INTEGER NOT NULL);
             INSERT INTO schema_version VALUES (42);",
        )
        .unwrap();
    let n = newer.display().to_string();
    let before = bytes(&newer);
    let err = Cli::new(BIN).threads(2).fails(&run_args(&track, &n));
    assert!(
        err.contains("schema version 42") && err.contains("nothing was written"),
        "{err}"
    );
    let err = Cli::new(BIN)
        .threads(2)
        .fails(&["study", "list", "--db", &n]);
    assert!(err.contains("schema version 42"), "{err}");
    assert_eq!(bytes(&newer), before);

    // A read-only database: refused for running, still listable.
    let ro = dir.path().join("ro.db");
    drop(jc_store::Store::open(&ro).unwrap());
    let mut perms = std::fs::metadata(&ro).unwrap().permissions();
    perms.set_readonly(true);
    std::fs::set_permissions(&ro, perms).unwrap();
    let r = ro.display().to_string();
    let before = bytes(&ro);
    let err = Cli::new(BIN).threads(2).fails(&run_args(&track, &r));
    assert!(err.contains("read-only"), "{err}");
    assert!(
        Cli::new(BIN)
            .threads(2)
            .ok(&["study", "list", "--db", &r])
            .contains("no studies in")
    );
    assert_eq!(bytes(&ro), before);

    // Another process runs studies on the database: refused at once.
    let busy = dir.path().join("busy.db");
    drop(jc_store::Store::open(&busy).unwrap());
    let b = busy.display().to_string();
    let lock = jc_store::RunnerLock::acquire(&busy).unwrap();
    let err = Cli::new(BIN).threads(2).fails(&run_args(&track, &b));
    assert!(
        err.contains("in use by another study runner")
            && err.contains(&std::process::id().to_string()),
        "{err}"
    );
    drop(lock);

    // Another connection holds the write lock: refused after the 5 s busy timeout, no study row.
    let holder = Connection::open(&busy).unwrap();
    holder.execute_batch("BEGIN EXCLUSIVE").unwrap();
    let err = Cli::new(BIN).threads(2).fails(&run_args(&track, &b));
    assert!(err.contains("locked by another writer"), "{err}");
    holder.execute_batch("ROLLBACK").unwrap();
    assert_eq!(count(&busy, "SELECT count(*) FROM studies"), Some(0));
    assert_eq!(count(&busy, "SELECT count(*) FROM design_sets"), Some(0));
}
