//! Integration tests of robust studies (`study run --robust …`, the real binary, real flights on
//! a short track): every evaluation stores its N scenarios, its objectives are the statistic of
//! them (bit for bit: summed or compared in scenario order), a killed and resumed robust study
//! equals an uninterrupted one, and bad robust input is refused naming the field.

use std::path::Path;
use std::process::Stdio;
use std::time::{Duration, Instant};

use jc_testkit::{Cli, TrackFile};
use rusqlite::{Connection, OpenFlags};
use serde_json::Value;

const BIN: &str = env!("CARGO_BIN_EXE_jetcodesign");

/// Hover 1.3 s, then rise 5 cm in 0.7 s.
fn track(dir: &Path) -> String {
    let path = dir.join("tiny.toml");
    TrackFile::step("tiny", 1.3, 2.0, [0.0, 0.0, 0.05])
        .description("hover, 5 cm step")
        .write(&path);
    path.display().to_string()
}

/// A robust study of 200 designs, K 10, population 4, 1 generation = 8 evaluations, each on
/// 3 scenarios of `lab`.
fn args(track: &str, db: &str, robust: &str) -> Vec<String> {
    [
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
        "1",
        "--track",
        track,
        "--mpc-period-ms",
        "10",
        "--seed",
        "3",
        "--scenarios",
        "lab",
        "--scenario-count",
        "3",
        "--scenario-seed",
        "7",
        "--robust",
        robust,
        "--db",
        db,
    ]
    .map(String::from)
    .to_vec()
}

fn export(db: &str) -> Vec<Value> {
    let json: Value = serde_json::from_str(
        &Cli::new(BIN)
            .threads(2)
            .ok(&["study", "export", "1", "--format", "json", "--db", db]),
    )
    .unwrap();
    json.as_array().unwrap().clone()
}

/// Evaluations flown in full (not pruned) whose scenarios are not all 3 stored.
const UNPRUNED_WITHOUT_3_SCENARIOS: &str = "SELECT count(*) FROM evaluations e
     WHERE e.pruned_flown_s IS NULL
       AND (SELECT count(*) FROM evaluation_scenarios s WHERE s.evaluation_id = e.id) != 3";

fn count(db: &Path, sql: &str) -> i64 {
    Connection::open_with_flags(db, OpenFlags::SQLITE_OPEN_READ_ONLY)
        .and_then(|c| c.query_row(sql, [], |r| r.get(0)))
        .unwrap_or(0)
}

/// Checks every evaluation of `rows`: 3 scenarios, objectives = `statistic` of those that flew
/// (all must fly, max_failure 0), else violation = failed/3 + Σ violation/3. Returns how many
/// were feasible.
fn check_statistic(rows: &[Value], statistic: fn(&[f64]) -> f64) -> usize {
    let mut feasible = 0;
    for e in rows {
        let sc = e["scenarios"].as_array().expect("scenarios");
        if !e["pruned"].is_null() {
            // Stopped by exact pruning: the scenarios it flew, no objectives, violation > 0.
            assert!((1..=3).contains(&sc.len()), "{e}");
            assert_eq!(e["feasible"], false);
            assert!(e["violation"].as_f64().unwrap() > 0.0, "{e}");
            continue;
        }
        assert_eq!(sc.len(), 3, "{e}");
        for (i, s) in sc.iter().enumerate() {
            assert_eq!(s["scenario"], i);
        }
        let flown: Vec<[f64; 2]> = sc
            .iter()
            .filter(|s| s["feasible"] == true)
            .map(|s| {
                let o = &s["objectives"];
                [o[0].as_f64().unwrap(), o[1].as_f64().unwrap()]
            })
            .collect();
        if flown.len() == 3 {
            feasible += 1;
            let col = |k: usize| flown.iter().map(|o| o[k]).collect::<Vec<_>>();
            assert_eq!(e["mse_total_m2"].as_f64(), Some(statistic(&col(0))), "{e}");
            assert_eq!(e["energy_j"].as_f64(), Some(statistic(&col(1))), "{e}");
            assert_eq!(e["violation"], 0.0);
        } else {
            let graded: f64 = sc
                .iter()
                .filter(|s| s["feasible"] == false)
                .map(|s| s["violation"].as_f64().unwrap())
                .sum();
            let want = (3 - flown.len()) as f64 / 3.0 + graded / 3.0;
            let v = e["violation"].as_f64().unwrap();
            assert!((v - want).abs() < 1e-12, "{v} vs {want}: {e}");
            assert_eq!(e["feasible"], false);
        }
    }
    feasible
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

fn worst(v: &[f64]) -> f64 {
    v.iter().copied().fold(f64::NEG_INFINITY, f64::max)
}

#[test]
fn a_robust_study_stores_its_scenarios_and_their_mean() {
    let dir = tempfile::tempdir().unwrap();
    let track = track(dir.path());
    let db = dir.path().join("robust.db").display().to_string();
    let a = args(&track, &db, "mean");
    let a: Vec<&str> = a.iter().map(String::as_str).collect();
    let out = Cli::new(BIN).threads(2).ok(&a);
    assert!(out.contains("study 1 finished: 8 evaluations"), "{out}");
    assert!(
        out.contains("robust study: mean over 3 scenarios of 'lab'"),
        "{out}"
    );
    // No network given: the scenarios fly the polynomial jet, and the run says so.
    assert!(out.contains("no network was given"), "{out}");
    let show = Cli::new(BIN)
        .threads(2)
        .ok(&["study", "show", "1", "--db", &db]);
    assert!(
        show.contains("robust       mean of each objective over 3 scenarios of 'lab'"),
        "{show}"
    );
    assert!(show.contains("scenario seed 7, max failure 0"), "{show}");
    let db_path = Path::new(&db);
    // Every evaluation flown in full stores its 3 scenarios (one pruned, those it flew).
    assert_eq!(count(db_path, UNPRUNED_WITHOUT_3_SCENARIOS), 0);
    let rows = export(&db);
    let stored: usize = rows
        .iter()
        .map(|e| e["scenarios"].as_array().unwrap().len())
        .sum();
    assert_eq!(
        count(db_path, "SELECT count(*) FROM evaluation_scenarios"),
        stored as i64
    );
    assert_eq!(rows.len(), 8);
    let feasible = check_statistic(&rows, mean);
    assert!(feasible >= 1, "no evaluation flew all its scenarios");
    // The scenarios are different plants: their MSE_total differ within an evaluation.
    let differs = rows.iter().any(|e| {
        let sc = e["scenarios"].as_array().unwrap();
        sc[0]["objectives"][0] != sc[1]["objectives"][0]
    });
    assert!(differs, "every scenario flew the same flight");
    // The CSV carries the scenarios' columns.
    let csv = Cli::new(BIN)
        .threads(2)
        .ok(&["study", "export", "1", "--format", "csv", "--db", &db]);
    let header = csv.lines().next().unwrap();
    assert!(
        header.ends_with(",scenario_2_violation,scenario_2_failure_reason"),
        "{header}"
    );
    assert_eq!(
        csv.lines().nth(1).unwrap().split(',').count(),
        header.split(',').count()
    );
    // A robust evaluation bundles, with the stored outcome of each of its scenarios
    // (tests/it/cli_study_bundle.rs re-flies them).
    let tar = dir.path().join("robust.tar");
    let tar_arg = tar.display().to_string();
    Cli::new(BIN).threads(2).ok(&[
        "study",
        "bundle",
        "1",
        "--evaluation",
        "1",
        "--out",
        &tar_arg,
        "--db",
        &db,
    ]);
    let bytes = std::fs::read(&tar).unwrap();
    let mut archive = tar::Archive::new(bytes.as_slice());
    let robust: Value = archive
        .entries()
        .unwrap()
        .map(Result::unwrap)
        .find(|e| e.path().unwrap().ends_with("robust.json"))
        .map(|e| serde_json::from_reader(e).unwrap())
        .expect("robust.json in the bundle");
    let first = rows.iter().find(|e| e["evaluation_id"] == 1).unwrap();
    assert_eq!(robust["outcomes"], first["scenarios"]);
    assert_eq!(robust["statistic"], "mean");
    assert_eq!(robust["scenario_count"], 3);
}

#[test]
fn a_killed_robust_study_resumes_to_the_uninterrupted_results() {
    let dir = tempfile::tempdir().unwrap();
    let track = track(dir.path());
    let full = dir.path().join("full.db").display().to_string();
    let a = args(&track, &full, "worst");
    let a: Vec<&str> = a.iter().map(String::as_str).collect();
    Cli::new(BIN).threads(2).ok(&a);

    let cut = dir.path().join("cut.db");
    let cut_s = cut.display().to_string();
    let b = args(&track, &cut_s, "worst");
    let b: Vec<&str> = b.iter().map(String::as_str).collect();
    let mut child = Cli::new(BIN)
        .threads(1)
        .command(&b)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let started = Instant::now();
    while count(&cut, "SELECT count(*) FROM evaluations") < 2 {
        assert!(
            child.try_wait().unwrap().is_none(),
            "the study exited early"
        );
        assert!(started.elapsed() < Duration::from_secs(120), "timed out");
        std::thread::sleep(Duration::from_millis(10));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let stored = count(&cut, "SELECT count(*) FROM evaluations");
    assert!((2..8).contains(&stored), "killed with {stored} of 8 stored");
    // Every stored evaluation has all its scenarios (they land in one transaction).
    assert_eq!(count(&cut, UNPRUNED_WITHOUT_3_SCENARIOS), 0);
    assert!(count(&cut, "SELECT count(*) FROM evaluation_scenarios") >= stored);
    Cli::new(BIN)
        .threads(2)
        .ok(&["study", "stop", "1", "--db", &cut_s]);
    let out = Cli::new(BIN)
        .threads(2)
        .ok(&["study", "resume", "1", "--db", &cut_s]);
    assert!(out.contains("study 1 finished: 8 evaluations"), "{out}");

    let comparable = |db: &str| -> Vec<Value> {
        let mut rows: Vec<Value> = export(db)
            .iter()
            .map(|e| {
                serde_json::json!([
                    e["generation"],
                    e["index"],
                    e["design_id"],
                    e["weights"],
                    e["mse_total_m2"],
                    e["energy_j"],
                    e["violation"],
                    e["failure_reason"],
                    e["on_front"],
                    e["scenarios"]
                ])
            })
            .collect();
        rows.sort_by_key(|r| (r[0].as_u64().unwrap(), r[1].as_u64().unwrap()));
        rows
    };
    let whole = comparable(&full);
    assert_eq!(comparable(&cut_s), whole);
    check_statistic(&export(&full), worst);
}

#[test]
fn bad_robust_input_is_refused_naming_the_field() {
    let dir = tempfile::tempdir().unwrap();
    let track = track(dir.path());
    let db = dir.path().join("bad.db").display().to_string();
    let base = args(&track, &db, "mean");
    let set = |flag: &str, value: &str| -> Vec<String> {
        let mut a = base.clone();
        let i = a.iter().position(|x| x == flag).unwrap();
        a[i + 1] = value.to_string();
        a
    };
    let mut cases: Vec<(Vec<String>, &str)> = vec![
        (set("--robust", "median"), "robust"),
        (set("--robust", "cvar:0"), "(0, 1]"),
        (set("--robust", "cvar:1.5"), "(0, 1]"),
        (set("--scenario-count", "0"), "scenario_count"),
        (set("--scenario-count", "1025"), "1 to 1024"),
        (
            set("--scenarios", "/nonexistent/set.toml"),
            "/nonexistent/set.toml",
        ),
    ];
    let mut extra = base.clone();
    extra.extend(["--max-failure".to_string(), "1.5".to_string()]);
    cases.push((extra, "max_failure"));
    let no_robust: Vec<String> = {
        let i = base.iter().position(|x| x == "--robust").unwrap();
        let mut a = base.clone();
        a.drain(i..i + 2);
        a
    };
    cases.push((no_robust, "give robust"));
    for (a, says) in cases {
        let a: Vec<&str> = a.iter().map(String::as_str).collect();
        let err = Cli::new(BIN).threads(2).fails(&a);
        assert!(err.contains(says), "{a:?}: {err}");
        assert!(!Path::new(&db).exists(), "{a:?} created the database");
    }
}
