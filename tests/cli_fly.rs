//! Integration tests of `jetcodesign fly` (the real binary): bad input is refused with a message
//! naming the fault, and a short hover prints the objectives and diagnostics as JSON.

use jc_testkit::{Cli, TrackFile};
use serde_json::Value;

const BIN: &str = env!("CARGO_BIN_EXE_jetcodesign");

#[test]
fn bad_weights_are_named() {
    let err = Cli::new(BIN).fails(&["fly", "--track", "short", "--weights", "w_q=1"]);
    assert!(err.contains("unknown weight 'w_q'"), "{err}");
    assert!(
        err.contains("w_x, w_l, w_phi"),
        "lists the valid names: {err}"
    );
    let err = Cli::new(BIN).fails(&["fly", "--track", "short", "--weights=w_l=2,w_x=-1"]);
    assert!(
        err.contains("w_x = -1") && err.contains("finite positive"),
        "{err}"
    );
    for bad in ["inf", "NaN"] {
        let err =
            Cli::new(BIN).fails(&["fly", "--track", "short", &format!("--weights=w_ds={bad}")]);
        assert!(
            err.contains("w_ds = ") && err.contains("finite positive"),
            "{err}"
        );
    }
    let err = Cli::new(BIN).fails(&["fly", "--track", "short", "--weights", "w_x=abc"]);
    assert!(
        err.contains("w_x") && err.contains("'abc' is not a number"),
        "{err}"
    );
    // The same checks apply to a weights file, whose name is reported.
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("weights.toml");
    std::fs::write(&file, "w_phi = 2.0\nw_omega = -3.0\n").unwrap();
    let err = Cli::new(BIN).fails(&[
        "fly",
        "--track",
        "short",
        "--weights-file",
        file.to_str().unwrap(),
    ]);
    assert!(
        err.contains("weights.toml") && err.contains("w_omega = -3"),
        "{err}"
    );
}

#[test]
fn malformed_track_is_named() {
    let tmp = tempfile::tempdir().unwrap();
    let bad = TrackFile::hover("hover", 1.0, 1.0).write(tmp.path().join("backwards.toml"));
    let err = Cli::new(BIN).fails(&["fly", "--track", bad.to_str().unwrap()]);
    assert!(
        err.contains("backwards.toml") && err.contains("waypoints[1].time_s"),
        "{err}"
    );
    let err = Cli::new(BIN).fails(&["fly", "--track", "nowhere.toml"]);
    assert!(
        err.contains("'nowhere.toml'") && err.contains("gates"),
        "{err}"
    );
}

#[test]
fn mpc_period_must_divide_100_ms() {
    let tmp = tempfile::tempdir().unwrap();
    let track = TrackFile::hover("hover", 0.0, 1.0).write(tmp.path().join("hover.toml"));
    for period in ["7", "0", "-5", "200"] {
        let err = Cli::new(BIN).fails(&[
            "fly",
            "--track",
            track.to_str().unwrap(),
            &format!("--mpc-period-ms={period}"),
        ]);
        assert!(
            err.contains("MPC period") && err.contains("100 ms"),
            "{period}: {err}"
        );
    }
}

#[test]
fn short_hover_prints_objectives_and_diagnostics() {
    let tmp = tempfile::tempdir().unwrap();
    let track = TrackFile::hover("hover", 0.0, 1.0).write(tmp.path().join("hover.toml"));
    let log = tmp.path().join("log.json");
    let out = Cli::new(BIN).ok(&[
        "fly",
        "--json",
        "--track",
        track.to_str().unwrap(),
        "--log",
        log.to_str().unwrap(),
    ]);
    let v: Value = serde_json::from_str(&out).expect("fly --json prints JSON");
    let num = |k: &str| {
        v[k].as_f64()
            .unwrap_or_else(|| panic!("{k} is not a number: {v}"))
    };
    eprintln!("{v:#}");
    assert_eq!(v["feasible"], true);
    assert_eq!(v["failure_reason"], Value::Null);
    assert_eq!(v["qp_failures"], 0);
    assert_eq!(v["design"], "nominal");
    assert_eq!(v["weights"]["w_x"], 1.0);
    // One second of hover from trim: the servo sag moves the CoM by millimetres (1 s hover in
    // the library: < 1 cm), so the MSE is below 1e-4 m² and the robot does almost no work.
    let mse = [num("mse_x_m2"), num("mse_y_m2"), num("mse_z_m2")];
    let total = num("mse_total_m2");
    assert!(
        (total - (mse[0].powi(2) + mse[1].powi(2) + mse[2].powi(2)).sqrt()).abs() < 1e-15,
        "MSE_total is the 2-norm of the per-axis MSEs"
    );
    assert!(total < 1e-4, "MSE_total {total}");
    let max_err = num("max_com_error_m");
    assert!(max_err > 0.0 && max_err < 0.02, "max CoM error {max_err}");
    let energy = num("energy_j");
    assert!((0.0..10.0).contains(&energy), "energy {energy} J");
    let (wall, rtf) = (num("wall_s"), num("realtime_factor"));
    assert!(wall > 0.0);
    assert!(
        (rtf * wall - 1.0).abs() < 0.01,
        "1 s flown: realtime factor {rtf} × wall {wall} s"
    );
    assert_eq!(v["diagnostics"]["qp_solves"], 200, "1 s at 5 ms");
    // The replay log: 50 Hz over 1 s with 26 joints per sample.
    let log: Value = serde_json::from_str(&std::fs::read_to_string(&log).unwrap()).unwrap();
    let samples = log["samples"].as_array().unwrap();
    assert_eq!(samples.len(), 50);
    assert_eq!(
        samples[0]["joint_positions_rad"].as_array().unwrap().len(),
        26
    );
}
