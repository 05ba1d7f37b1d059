//! Integration tests of `jetcodesign stress` and `fly --scenario` (the real binary): the
//! statistics of a short stress are consistent with its scenarios, repeat bit for bit across
//! runs and thread counts, a zero set flies the nominal flight exactly, one scenario flown by
//! `fly` equals the stress's, the stress of a stored evaluation is stored in its study's
//! database (and one of a design on the command line nowhere), and bad input is refused
//! naming the field.

use jc_testkit::{Cli, TrackFile};
use serde_json::Value;

const BIN: &str = env!("CARGO_BIN_EXE_jetcodesign");

const STRESS: &[&str] = &[
    "stress",
    "--design",
    "nominal",
    "--track",
    "short",
    "--scenarios",
    "lab",
    "--scenario-count",
    "8",
    "--json",
];

fn json(out: &str) -> Value {
    serde_json::from_str(out).unwrap_or_else(|e| panic!("not JSON ({e}): {out}"))
}

/// The report without its measured timing (which differs on every run).
fn deterministic(mut v: Value) -> Value {
    v.as_object_mut().unwrap().remove("timing");
    v
}

fn nominal_fly() -> Value {
    json(&Cli::new(BIN).ok(&["fly", "--design", "nominal", "--track", "short", "--json"]))
}

#[test]
fn stress_statistics_repeat_across_runs_and_threads_and_fly_reproduces_a_scenario() {
    let tmp = tempfile::tempdir().unwrap();
    let worst_log = tmp.path().join("worst.json");
    let mut args = STRESS.to_vec();
    args.extend(["--threads", "2", "--log-worst", worst_log.to_str().unwrap()]);
    let a = json(&Cli::new(BIN).ok(&args));
    eprintln!("{a:#}");
    let s = &a["statistics"];
    assert_eq!(a["set"]["name"], "lab");
    assert_eq!(a["set"]["sha256"].as_str().unwrap().len(), 64);
    // No network given: the lab set's lab-nn jet falls back to the polynomial, and says so.
    assert_eq!(a["jet"]["asked"], "lab-nn");
    assert_eq!(a["jet"]["flown"], "polynomial");
    assert!(a["jet"]["note"].as_str().unwrap().contains("no network"));
    // The nominal value is the nominal flight's, bit for bit.
    let fly = nominal_fly();
    assert_eq!(a["nominal"]["mse_total_m2"], fly["mse_total_m2"]);
    assert_eq!(a["nominal"]["energy_j"], fly["energy_j"]);
    let scenarios = a["scenarios"].as_array().unwrap();
    assert_eq!(scenarios.len(), 8);
    let failures = s["failures"].as_array().unwrap();
    assert_eq!(s["scenarios"], 8);
    assert_eq!(s["flown"].as_u64().unwrap() as usize + failures.len(), 8);
    assert_eq!(
        s["failure_probability"].as_f64().unwrap(),
        failures.len() as f64 / 8.0
    );
    // Each objective's statistics from the scenarios that flew, recomputed here.
    for (k, key) in ["mse_total_m2", "energy_j"].iter().enumerate() {
        let values: Vec<f64> = scenarios
            .iter()
            .filter(|o| o["feasible"] == true)
            .map(|o| o[key].as_f64().unwrap())
            .collect();
        let sum = &s["objectives"][k]["summary"];
        if values.is_empty() {
            assert_eq!(*sum, Value::Null);
            continue;
        }
        let n = values.len() as f64;
        let mean = values.iter().sum::<f64>() / n;
        let num = |f: &str| sum[f].as_f64().unwrap();
        assert!(
            (num("mean") - mean).abs() <= 1e-12 * mean.abs(),
            "{key} mean"
        );
        let mut sorted = values.clone();
        sorted.sort_by(|x, y| y.total_cmp(x));
        let tail = (0.2 * n).ceil() as usize;
        let cvar = sorted[..tail].iter().sum::<f64>() / tail as f64;
        assert_eq!(sum["cvar_count"].as_u64().unwrap() as usize, tail);
        assert!(
            (num("cvar") - cvar).abs() <= 1e-12 * cvar.abs(),
            "{key} CVaR"
        );
        assert_eq!(num("max"), sorted[0]);
        assert_eq!(num("min"), *sorted.last().unwrap());
        assert!(
            num("min") <= num("mean") && num("mean") <= num("cvar") && num("cvar") <= num("max")
        );
        assert!(num("std") >= 0.0);
    }
    // The scenarios differ from the nominal flight and from each other.
    let mses: Vec<&Value> = scenarios.iter().map(|o| &o["mse_total_m2"]).collect();
    assert!(mses.iter().all(|m| **m != fly["mse_total_m2"]));
    assert!(mses.windows(2).any(|w| w[0] != w[1]));
    // Timing is measured and printed: 9 flights (nominal + 8) on 2 threads.
    assert_eq!(a["timing"]["threads"], 2);
    assert_eq!(a["timing"]["flights"], 9);
    assert!(a["timing"]["speedup"].as_f64().unwrap() > 0.0);
    // The worst scenario's replay log, as `fly --log` writes it (50 Hz over 15 s, or less
    // when it failed).
    let log: Value = serde_json::from_str(&std::fs::read_to_string(&worst_log).unwrap()).unwrap();
    let samples = log["samples"].as_array().unwrap().len();
    assert!((1..=751).contains(&samples), "{samples} samples");

    // Again, and on one thread: the same numbers.
    let b = json(&Cli::new(BIN).ok(&args));
    let mut one = STRESS.to_vec();
    one.extend(["--threads", "1"]);
    let c = json(&Cli::new(BIN).ok(&one));
    assert_eq!(c["timing"]["threads"], 1);
    let a = deterministic(a);
    assert_eq!(a, deterministic(b), "the same command twice");
    assert_eq!(a, deterministic(c), "1 and 2 threads");

    // `fly --scenario K` flies scenario K to the same objectives, with a log.
    let k = a["statistics"]["worst"]["scenario"].as_u64().unwrap() as usize;
    let log = tmp.path().join("k.json");
    let one = json(&Cli::new(BIN).ok(&[
        "fly",
        "--design",
        "nominal",
        "--track",
        "short",
        "--scenarios",
        "lab",
        "--scenario-count",
        "8",
        "--scenario",
        &k.to_string(),
        "--json",
        "--log",
        log.to_str().unwrap(),
    ]));
    let sk = &a["scenarios"][k];
    assert_eq!(one["scenario"]["index"], k);
    assert_eq!(one["scenario"]["set_hash"], a["set"]["sha256"]);
    assert_eq!(one["scenario"]["perturbation"], sk["perturbation"]);
    assert_eq!(one["scenario"]["jet"], a["jet"]);
    assert_eq!(one["feasible"], sk["feasible"]);
    if sk["feasible"] == true {
        assert_eq!(one["mse_total_m2"], sk["mse_total_m2"]);
        assert_eq!(one["energy_j"], sk["energy_j"]);
    } else {
        assert_eq!(one["failure_reason"], sk["failure_reason"]);
    }
    let flown: Value = serde_json::from_str(&std::fs::read_to_string(&log).unwrap()).unwrap();
    let worst: Value = serde_json::from_str(&std::fs::read_to_string(&worst_log).unwrap()).unwrap();
    assert_eq!(
        flown, worst,
        "fly --log of the worst scenario is stress's --log-worst"
    );
}

/// A set naming every uncertainty of `lab` with a zero range (`lab.toml`'s keys).
fn zero_set() -> String {
    let lab = include_str!("../../models/scenarios/lab.toml");
    let mut out = String::from(
        "name = \"zero\"\n[jet_plant]\nkind = \"polynomial\"\nsource = \"test\"\n\
         [gust]\ntime_scale_s = 1.0\nsource = \"test\"\n",
    );
    for line in lab.lines().filter(|l| l.starts_with("[uncertainty.")) {
        out.push_str(&format!(
            "{line}\ndistribution = \"uniform\"\nmin = 0.0\nmax = 0.0\nsource = \"test\"\n"
        ));
    }
    out
}

#[test]
fn a_zero_set_flies_the_nominal_flight_exactly() {
    let tmp = tempfile::tempdir().unwrap();
    let set = tmp.path().join("zero.toml");
    std::fs::write(&set, zero_set()).unwrap();
    assert!(zero_set().matches("[uncertainty.").count() >= 18);
    let v = json(&Cli::new(BIN).ok(&[
        "stress",
        "--design",
        "nominal",
        "--track",
        "short",
        "--scenarios",
        set.to_str().unwrap(),
        "--scenario-count",
        "2",
        "--json",
    ]));
    let fly = nominal_fly();
    assert_eq!(v["jet"]["note"], Value::Null);
    for o in v["scenarios"].as_array().unwrap() {
        assert_eq!(o["mse_total_m2"], fly["mse_total_m2"], "{o}");
        assert_eq!(o["energy_j"], fly["energy_j"], "{o}");
    }
    let s = &v["statistics"]["objectives"][0]["summary"];
    assert_eq!(s["std"], 0.0);
    assert_eq!(s["cvar"], fly["mse_total_m2"]);
}

#[test]
fn bad_scenario_input_is_named() {
    let tmp = tempfile::tempdir().unwrap();
    let write = |name: &str, text: String| {
        let p = tmp.path().join(name);
        std::fs::write(&p, text).unwrap();
        p.to_str().unwrap().to_string()
    };
    let base = zero_set();
    let unknown = write(
        "unknown.toml",
        base.replace("[uncertainty.wind_n]", "[uncertainty.wind_speed]"),
    );
    let negative = write(
        "negative.toml",
        base.replacen("min = 0.0\nmax = 0.0", "min = 0.1\nmax = -0.1", 1),
    );
    let stress = |set: &str, count: &str| {
        Cli::new(BIN).fails(&[
            "stress",
            "--track",
            "short",
            "--scenarios",
            set,
            "--scenario-count",
            count,
        ])
    };
    let e = stress(&unknown, "4");
    assert!(
        e.contains("unknown.toml: uncertainty.wind_speed: unknown uncertainty 'wind_speed'"),
        "{e}"
    );
    let e = stress(&negative, "4");
    assert!(
        e.contains(
            "negative.toml: uncertainty.thrust_gain: negative range: min 0.1 is above max -0.1"
        ),
        "{e}"
    );
    for n in ["0", "1025"] {
        let e = stress("lab", n);
        assert!(
            e.contains(&format!("scenario count {n} must be 1 to 1024")),
            "{e}"
        );
    }
    let e = stress("nowhere.toml", "4");
    assert!(e.contains("'nowhere.toml'") && e.contains("lab"), "{e}");
    let e = Cli::new(BIN).fails(&[
        "fly",
        "--track",
        "short",
        "--scenarios",
        "lab",
        "--scenario-count",
        "8",
        "--scenario",
        "8",
    ]);
    assert!(e.contains("scenario 8 is not in a draw of 8"), "{e}");
    let e = Cli::new(BIN).fails(&["fly", "--track", "short", "--scenarios", "lab"]);
    assert!(e.contains("--scenario K"), "{e}");
    let e = Cli::new(BIN).fails(&["stress", "--track", "short", "--alpha", "0"]);
    assert!(e.contains("CVaR alpha 0 must be in (0, 1]"), "{e}");
}

#[test]
fn a_stored_evaluation_is_stressed_with_its_own_design_weights_and_track() {
    let tmp = tempfile::tempdir().unwrap();
    let track = TrackFile::hover("hover", 0.0, 2.0).write(tmp.path().join("hover.toml"));
    let db = tmp.path().join("s.db");
    let (track, db) = (track.to_str().unwrap(), db.to_str().unwrap());
    // 4 + 4 two-second flights.
    Cli::new(BIN).ok(&[
        "study",
        "run",
        "--preset",
        "paper-50",
        "--design-count",
        "40",
        "--k",
        "2",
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
        "--db",
        db,
    ]);
    let rows = json(&Cli::new(BIN).ok(&["study", "export", "1", "--format", "json", "--db", db]));
    let row = rows
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["feasible"] == true)
        .expect("a feasible evaluation");
    let e = row["evaluation_id"].as_i64().unwrap().to_string();
    let tmp_set = tmp.path().join("zero.toml");
    std::fs::write(&tmp_set, zero_set()).unwrap();
    let stress_args = [
        "stress",
        "--study",
        "1",
        "--evaluation",
        &e,
        "--db",
        db,
        "--scenarios",
        tmp_set.to_str().unwrap(),
        "--scenario-count",
        "1",
        "--json",
    ];
    let v = json(&Cli::new(BIN).ok(stress_args));
    assert!(
        v["design"]
            .as_str()
            .unwrap()
            .contains(&format!("design {}", row["design_id"])),
        "{v}"
    );
    assert_eq!(v["track"], track);
    assert_eq!(v["weights"], row["weights"]);
    assert_eq!(v["nominal"]["mse_total_m2"], row["mse_total_m2"]);
    assert_eq!(v["nominal"]["energy_j"], row["energy_j"]);
    assert_eq!(v["scenarios"][0]["mse_total_m2"], row["mse_total_m2"]);

    // Stored in the study's database: the set's text, the draw, α, the jet flown, and the
    // result with the printed statistics and outcomes, bit for bit (the same shortest
    // round-trip texts).
    let store = jc_store::Store::open_read_only(db).unwrap();
    let eid: i64 = e.parse().unwrap();
    let rows = store.stress_results(1, eid).unwrap();
    assert_eq!(rows.len(), 1, "{rows:?}");
    let r = &rows[0].stored;
    assert_eq!(r.set_toml, zero_set());
    assert_eq!(r.key.set_sha256, v["set"]["sha256"].as_str().unwrap());
    assert_eq!(r.set_name, v["set"]["name"].as_str().unwrap());
    assert_eq!((r.key.scenario_count, r.key.scenario_seed), (1, 1));
    assert_eq!(r.key.alpha, 0.2);
    assert_eq!(
        (
            r.jet_asked.as_str(),
            r.key.jet_flown.as_str(),
            &r.key.jet_network_sha256
        ),
        ("polynomial", "polynomial", &None)
    );
    let kept = json(&r.result_json);
    for key in ["nominal", "statistics", "jet", "alpha"] {
        assert_eq!(kept[key].to_string(), v[key].to_string(), "{key}");
    }
    assert_eq!(
        (kept["study_id"].as_i64(), kept["evaluation_id"].as_i64()),
        (Some(1), Some(eid))
    );
    assert_eq!(kept["design_id"], row["design_id"]);
    let outcome = |s: &Value| {
        let mut s = s.clone();
        s.as_object_mut().unwrap().remove("perturbation");
        s.to_string()
    };
    assert_eq!(outcome(&kept["scenarios"][0]), outcome(&v["scenarios"][0]));
    drop(store);
    // The same stress again keeps the stored one; a design named on the command line (no
    // study) stores nothing, even beside a database.
    let again = Cli::new(BIN).run(stress_args);
    let told = String::from_utf8_lossy(&again.stderr);
    assert!(again.status.success(), "{told}");
    assert!(told.contains("already stored: stress result"), "{told}");
    Cli::new(BIN).ok([
        "stress",
        "--design",
        "nominal",
        "--track",
        track,
        "--db",
        db,
        "--scenarios",
        tmp_set.to_str().unwrap(),
        "--scenario-count",
        "2",
        "--json",
    ]);
    let store = jc_store::Store::open_read_only(db).unwrap();
    assert_eq!(rows_of(&store), 1, "only the study's stress is stored");

    // The stored evaluation brings its own design and track: the flags are refused.
    let err = Cli::new(BIN).fails(&[
        "stress",
        "--study",
        "1",
        "--evaluation",
        &e,
        "--db",
        db,
        "--track",
        "short",
    ]);
    assert!(err.contains("--study") && err.contains("--track"), "{err}");
}

/// Stored stress results of every evaluation of study 1.
fn rows_of(store: &jc_store::Store) -> usize {
    store
        .evaluations(1)
        .unwrap()
        .iter()
        .map(|e| store.stress_results(1, e.id).unwrap().len())
        .sum()
}

#[test]
fn with_the_network_the_lab_set_flies_the_lab_jet() {
    let checkpoint = jc_testkit::reference_file("lab-jet-nn/model_7.pth");
    let v = json(&Cli::new(BIN).ok(&[
        "stress",
        "--design",
        "nominal",
        "--track",
        "short",
        "--scenarios",
        "lab",
        "--scenario-count",
        "1",
        "--jet-nn",
        checkpoint.to_str().unwrap(),
        "--json",
    ]));
    assert_eq!(v["jet"]["asked"], "lab-nn");
    assert_eq!(v["jet"]["flown"], "lab-nn");
    assert_eq!(v["jet"]["note"], Value::Null);
    assert_eq!(v["scenario_options"]["jet_plant"], "lab-nn");
    // The nominal flight keeps the options as given: the polynomial plant, as `fly`.
    assert_eq!(v["nominal_options"]["jet_plant"], "polynomial");
    assert_eq!(v["nominal"]["mse_total_m2"], nominal_fly()["mse_total_m2"]);
}
