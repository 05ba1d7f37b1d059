//! Integration tests of `jetcodesign survey …` (the real binary, real flights on `short`): a tiny
//! survey's statistics against NumPy, a survey interrupted by Ctrl-C resuming (flying only the
//! missing designs) to the uninterrupted results, and bad input refused before anything is written.

use std::collections::BTreeMap;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use jc_testkit::{Cli, Python, assert_no_panic};
use rusqlite::{Connection, OpenFlags};
use serde_json::Value;

const BIN: &str = env!("CARGO_BIN_EXE_jetcodesign");

/// 30 designs (seed 1) in 3 clusters on `short`.
fn survey_args<'a>(db: &'a str, extra: &[&'a str]) -> Vec<&'a str> {
    let mut args = vec![
        "survey",
        "run",
        "--k",
        "3",
        "--track",
        "short",
        "--design-seed",
        "1",
        "--db",
        db,
    ];
    args.extend_from_slice(extra);
    args
}

fn show(db: &str) -> Value {
    serde_json::from_str(
        &Cli::new(BIN)
            .threads(2)
            .ok(&["survey", "show", "1", "--json", "--db", db]),
    )
    .unwrap()
}

fn close(a: f64, b: f64, what: &str) {
    let tol = 1e-9 * a.abs().max(b.abs()).max(1e-300);
    assert!((a - b).abs() <= tol, "{what}: {a} vs NumPy {b}");
}

fn opt_close(a: &Value, b: &Value, what: &str) {
    match (a.as_f64(), b.as_f64()) {
        (Some(x), Some(y)) => close(x, y, what),
        (None, None) => {}
        _ => panic!("{what}: {a} vs NumPy {b}"),
    }
}

/// The flights by design id, without what differs between runs (ids, wall times).
fn flights(report: &Value) -> BTreeMap<u64, Value> {
    report["flights"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| {
            (
                f["design_id"].as_u64().unwrap(),
                serde_json::json!([
                    f["cluster"],
                    f["representative"],
                    f["params"],
                    f["objectives"]
                ]),
            )
        })
        .collect()
}

fn stored(db: &Path) -> i64 {
    Connection::open_with_flags(db, OpenFlags::SQLITE_OPEN_READ_ONLY)
        .and_then(|c| c.query_row("SELECT count(*) FROM evaluations", [], |r| r.get(0)))
        .unwrap_or(0)
}

/// (id, finished_at) of every stored evaluation.
fn rows(db: &Path) -> Vec<(i64, String)> {
    let c = Connection::open_with_flags(db, OpenFlags::SQLITE_OPEN_READ_ONLY).unwrap();
    let mut q = c
        .prepare("SELECT id, finished_at FROM evaluations ORDER BY id")
        .unwrap();
    q.query_map([], |r| Ok((r.get(0)?, r.get(1)?)))
        .unwrap()
        .map(Result::unwrap)
        .collect()
}

fn wait_until(db: &Path, child: &mut Child, at_least: i64) {
    let started = Instant::now();
    loop {
        let n = stored(db);
        if n >= at_least {
            return;
        }
        if let Some(status) = child.try_wait().unwrap() {
            panic!("the survey exited ({status}) at {n} flights");
        }
        assert!(
            started.elapsed() < Duration::from_secs(300),
            "timed out at {n}"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

#[test]
fn survey_statistics_match_numpy_and_an_interrupted_survey_resumes_to_the_same_results() {
    let dir = tempfile::tempdir().unwrap();
    let reference = dir.path().join("reference.db").display().to_string();
    let out = Cli::new(BIN)
        .threads(2)
        .ok(&survey_args(&reference, &["--design-count", "30"]));
    assert!(out.contains("created survey 1"), "{out}");
    assert!(out.contains("30 flights"), "{out}");
    assert!(out.contains("survey 1 finished: 30 flights"), "{out}");
    let report = show(&reference);
    let stats = &report["statistics"];
    assert_eq!(report["state"], "finished");
    assert_eq!(stats["flown"], 30);
    assert_eq!(
        stats["feasible"].as_u64().unwrap() + stats["failed"].as_u64().unwrap(),
        30
    );
    assert!(
        stats["feasible"].as_u64().unwrap() >= 12,
        "too few feasible flights to test the statistics: {stats}"
    );
    assert_eq!(report["weights"], serde_json::to_value([1.0; 8]).unwrap());
    // Every design once, in id order, with the clustering's 3 representatives marked.
    let fl = report["flights"].as_array().unwrap();
    let ids: Vec<u64> = fl
        .iter()
        .map(|f| f["design_id"].as_u64().unwrap())
        .collect();
    let mut sorted = ids.clone();
    sorted.sort();
    sorted.dedup();
    assert_eq!(sorted.len(), 30);
    assert_eq!(fl.iter().filter(|f| f["representative"] == true).count(), 3);
    // The survey searches the same design basis as a study of the same count, seed and K.
    let detail: Value = serde_json::from_str(
        &Cli::new(BIN)
            .threads(2)
            .ok(&["study", "show", "1", "--json", "--db", &reference]),
    )
    .unwrap();
    assert_eq!(detail["preset"], "survey");
    assert_eq!(detail["evaluations_total"], 30);

    // Every statistic against NumPy.
    let numpy = Python::new(
        concat!(env!("CARGO_MANIFEST_DIR"), "/tests/survey_stats.py"),
        "numpy",
    )
    .stdin(report.to_string())
    .json();
    assert_eq!(numpy["feasible"], stats["feasible"]);
    for v in stats["variance"].as_array().unwrap() {
        let name = v["response"].as_str().unwrap();
        let f = v["within_cluster_fraction"].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&f), "{name}: {f}");
        close(f, numpy["variance"][name].as_f64().unwrap(), name);
    }
    for m in stats["main_effects"].as_array().unwrap() {
        let name = m["response"].as_str().unwrap();
        let reference = &numpy["main_effects"][name];
        assert_eq!(m["n"], reference["n"], "{name}");
        close(
            m["r_squared"].as_f64().unwrap(),
            reference["r_squared"].as_f64().unwrap(),
            &format!("{name} R^2"),
        );
        let params = m["parameters"].as_array().unwrap();
        assert_eq!(params.len(), 8);
        for (j, p) in params.iter().enumerate() {
            opt_close(
                &p["src"],
                &reference["src"][j],
                &format!("{name} SRC {}", p["parameter"]),
            );
        }
    }
    let clusters = stats["clusters"].as_array().unwrap();
    assert_eq!(clusters.len(), 3);
    assert_eq!(
        clusters
            .iter()
            .map(|c| c["size"].as_u64().unwrap())
            .sum::<u64>(),
        30
    );
    for (c, reference) in clusters.iter().zip(numpy["clusters"].as_array().unwrap()) {
        assert_eq!(c["feasible"], reference["feasible"]);
        for (o, r) in c["objectives"]
            .as_array()
            .unwrap()
            .iter()
            .zip(reference["objectives"].as_array().unwrap())
        {
            let what = format!("cluster {} {}", c["cluster"], o["response"]);
            opt_close(&o["representative"], &r["representative"], &what);
            let m = &o["members"];
            for key in ["mean", "std", "min", "max"] {
                opt_close(&m[key], &r[key], &format!("{what} {key}"));
            }
            opt_close(
                &o["mean_abs_deviation_from_representative"],
                &r["mad"],
                &format!("{what} mean |d|"),
            );
        }
    }
    let text = Cli::new(BIN)
        .threads(2)
        .ok(&["survey", "show", "1", "--db", &reference]);
    for needle in [
        "within-cluster fraction of the variance",
        "log10_energy_j",
        "SRC",
        "jet_angle_deg",
    ] {
        assert!(text.contains(needle), "{needle}: {text}");
    }

    // The same DoE given as a `designs generate` file, flown on one thread and interrupted by
    // Ctrl-C after a few flights; `study resume` flies only the rest, to the same results.
    let designs = dir.path().join("designs.json").display().to_string();
    Cli::new(BIN).threads(2).ok(&[
        "designs", "generate", "--count", "30", "--seed", "1", "--out", &designs,
    ]);
    let db_path = dir.path().join("interrupted.db");
    let db = db_path.display().to_string();
    let mut child = Cli::new(BIN)
        .threads(1)
        .command(&survey_args(&db, &["--designs", &designs]))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    wait_until(&db_path, &mut child, 3);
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
    assert_no_panic("survey run (interrupted)", &stderr);
    assert!(stdout.contains("study 1 stopped after"), "{stdout}");
    let before = rows(&db_path);
    let n = before.len();
    assert!((3..30).contains(&n), "{n} flights after Ctrl-C");
    let partial = show(&db);
    assert_eq!(partial["state"], "stopped");
    assert_eq!(partial["statistics"]["flown"], n);
    let out = Cli::new(BIN)
        .threads(2)
        .ok(&["study", "resume", "1", "--db", &db]);
    assert!(
        out.contains(&format!("{n} of 30 evaluations stored")),
        "{out}"
    );
    assert!(out.contains("survey 1 finished: 30 flights"), "{out}");
    let after = rows(&db_path);
    assert_eq!(after.len(), 30);
    // The flights stored before the stop were not flown again.
    for row in &before {
        assert!(after.contains(row), "{row:?} was re-flown");
    }
    let resumed = show(&db);
    assert_eq!(flights(&resumed), flights(&report));
    let mut a = resumed["statistics"].clone();
    let mut b = stats.clone();
    a["flight_wall_s"] = Value::Null;
    b["flight_wall_s"] = Value::Null;
    assert_eq!(a, b);
}

#[test]
fn bad_survey_input_is_refused_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let fresh = dir.path().join("fresh.db").display().to_string();
    let designs = dir.path().join("designs.json").display().to_string();
    Cli::new(BIN).threads(2).ok(&[
        "designs", "generate", "--count", "20", "--seed", "2", "--out", &designs,
    ]);
    let cases: [(&[&str], &str); 8] = [
        (
            &["--weights", "1,2"],
            "expected 8 comma-separated multipliers, got 2",
        ),
        (
            &["--weights", "1,1,1,1,1,1,1,1,1"],
            "expected 8 comma-separated multipliers, got 9",
        ),
        (&["--weights", "1,1,1,0,1,1,1,1"], "multiplier 4 is 0"),
        (&["--weights", "1,1,1,1,1,1,1,-2"], "multiplier 8 is -2"),
        (&["--weights", "1,1,1,1,1,inf,1,1"], "multiplier 6 is inf"),
        (
            &["--weights", "1,1,x,1,1,1,1,1"],
            "multiplier 3 `x` is not a number",
        ),
        (&["--design-count", "2"], "k = 3"),
        // A design file that is not the DoE of --design-seed (it was generated with seed 2).
        (
            &["--designs", &designs],
            "not the DoE of 20 designs with seed 1",
        ),
    ];
    for (extra, message) in cases {
        let err = Cli::new(BIN).threads(2).fails(&survey_args(&fresh, extra));
        assert!(err.contains(message), "{extra:?}: {err}");
        if extra[0] == "--weights" {
            assert!(err.contains("weights ="), "{extra:?}: {err}");
        }
        assert!(
            !Path::new(&fresh).exists(),
            "{extra:?} created the database"
        );
    }
    // A co-design study is not a survey.
    let err = Cli::new(BIN)
        .threads(2)
        .fails(&["survey", "show", "1", "--db", &fresh]);
    assert!(!err.contains("panicked"), "{err}");
}
