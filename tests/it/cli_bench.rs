//! Integration test of `jetcodesign bench flight` (the real binary) on the short track: the
//! side-by-side figures of our flight, our physics alone and MuJoCo's bare physics, and bad input.

use std::process::Command;

use jc_testkit::Cli;
use serde_json::Value;

fn cli() -> Cli {
    Cli::new(env!("CARGO_BIN_EXE_jetcodesign"))
}

fn mujoco_installed() -> bool {
    Command::new("python3")
        .args(["-c", "import mujoco"])
        .output()
        .is_ok_and(|o| o.status.success())
}

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * b.abs().max(1e-300)
}

#[test]
fn bench_flight_prints_our_flight_and_physics_beside_mujoco() {
    let out = cli().ok([
        "bench",
        "flight",
        "--track",
        "short",
        "--reps",
        "1",
        "--no-clarabel",
        "--no-batch",
        "--json",
    ]);
    let v: Value = serde_json::from_str(&out).expect("bench flight --json prints JSON");
    let duration = v["track_duration_s"].as_f64().unwrap();
    let flight = &v["fast"][0];
    assert_eq!(flight["feasible"], true, "{flight}");
    let s = &v["side_by_side"];
    let f = |k: &str| s[k].as_f64().unwrap_or_else(|| panic!("{k} missing: {s}"));
    // One 1 ms step per millisecond of the track, on both sides.
    assert_eq!(
        s["steps"].as_u64().unwrap(),
        (duration * 1e3).round() as u64
    );
    assert_eq!(s["reps"], 1);
    assert_eq!(f("flight_median_s"), flight["wall_s"].as_f64().unwrap());
    assert!(f("physics_median_s") > 0.0 && f("physics_cpu_median_s") > 0.0);
    assert!(close(
        f("physics_step_us"),
        f("physics_median_s") / f("steps") * 1e6,
        1e-12
    ));
    // The closed loop does the physics and more, so it takes longer in CPU time.
    assert!(f("flight_cpu_median_s") > f("physics_cpu_median_s"), "{s}");
    check_tick_figures(&v["tick"], duration);

    let required = std::env::var("CI").is_ok_and(|v| v == "true");
    if !mujoco_installed() {
        assert!(
            !required,
            "MuJoCo is required under CI (tests/requirements.txt)"
        );
        assert_eq!(s["mujoco_missing"], "MuJoCo not installed");
        assert!(s["flight_over_mujoco"].is_null());
        eprintln!("skipped MuJoCo's side: MuJoCo not installed");
        return;
    }
    assert!(s["mujoco_missing"].is_null(), "{s}");
    assert!(!s["mujoco_version"].as_str().unwrap().is_empty());
    assert!(f("mujoco_median_s") > 0.0 && f("mujoco_cpu_median_s") > 0.0);
    assert!(close(
        f("mujoco_step_us"),
        f("mujoco_median_s") / f("steps") * 1e6,
        1e-12
    ));
    assert!(close(
        f("flight_over_mujoco"),
        f("flight_median_s") / f("mujoco_median_s"),
        1e-12
    ));
    assert!(close(
        f("flight_over_mujoco_cpu"),
        f("flight_cpu_median_s") / f("mujoco_cpu_median_s"),
        1e-12
    ));
    assert!(close(
        f("physics_step_over_mujoco_cpu"),
        f("physics_cpu_median_s") / f("mujoco_cpu_median_s"),
        1e-12
    ));
    // From the settled trim with the servos holding home, no joint limit becomes active.
    assert_eq!(s["mujoco_constrained_chunks"], 0, "{s}");
}

/// The `tick` key: per class of tick, a histogram of kernel solves that counts every tick.
fn check_tick_figures(tick: &Value, duration_s: f64) {
    let ticks = (duration_s / 0.005).round() as u64;
    let count = |class: &str, key: &str| {
        tick[class][key]
            .as_u64()
            .unwrap_or_else(|| panic!("tick.{class}.{key} missing: {tick}"))
    };
    for class in ["throttle", "other", "all"] {
        let histogram: u64 = tick[class]["solves_per_tick"]
            .as_array()
            .unwrap_or_else(|| panic!("tick.{class}.solves_per_tick missing: {tick}"))
            .iter()
            .map(|v| v.as_u64().unwrap())
            .sum();
        assert_eq!(histogram, count(class, "ticks"), "{class}: {tick}");
        assert!(count(class, "kernel_solves") >= count(class, "ticks"));
        assert!(tick[class]["multiply_adds_per_ns"].as_f64().unwrap() > 0.0);
    }
    assert_eq!(count("all", "ticks"), ticks);
    let share = tick["cpu_share"].as_f64().unwrap();
    assert!(share > 0.0 && share <= 1.05, "CPU share {share}");
    // The throttle inputs are re-decided every 20th tick (0.1 s), from the first.
    assert_eq!(count("throttle", "ticks"), ticks.div_ceil(20));
    assert_eq!(
        count("throttle", "ticks") + count("other", "ticks"),
        count("all", "ticks")
    );
}

#[test]
fn bench_flight_prints_where_the_tick_goes_without_mujoco() {
    let out = cli().ok([
        "bench",
        "flight",
        "--track",
        "short",
        "--reps",
        "1",
        "--no-clarabel",
        "--no-batch",
        "--no-mujoco",
    ]);
    assert!(out.contains("where the MPC tick goes"), "{out}");
    for row in ["throttle", "other", "all"] {
        assert!(
            out.lines().any(|l| l.trim_start().starts_with(row)),
            "no {row} row: {out}"
        );
    }
    assert!(out.contains("multiply-adds"), "{out}");
}

#[test]
fn bench_flight_rejects_zero_repetitions() {
    let err = cli().fails(["bench", "flight", "--reps", "0", "--no-mujoco"]);
    assert!(err.contains("--reps must be at least 1"), "{err}");
}
