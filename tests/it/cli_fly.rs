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

/// The lab's checkpoint in the public reference data.
fn lab_checkpoint() -> String {
    jc_testkit::reference_file("lab-jet-nn/model_7.pth")
        .display()
        .to_string()
}

#[test]
fn bad_fly_options_are_named() {
    let tmp = tempfile::tempdir().unwrap();
    let track = TrackFile::hover("hover", 0.0, 1.0).write_in(tmp.path(), "hover.toml");
    let fly = |extra: &[&str]| {
        let mut args = vec!["fly", "--track", track.as_str()];
        args.extend_from_slice(extra);
        Cli::new(BIN).fails(&args)
    };
    let err = fly(&["--jet-plant", "lab-nn"]);
    assert!(
        err.contains("jet plant lab-nn needs the network checkpoint") && err.contains("--jet-nn"),
        "{err}"
    );
    let err = fly(&["--mpc-model", "mujoco"]);
    assert!(
        err.contains("--mpc-model")
            && err.contains("unknown MPC model 'mujoco'")
            && err.contains("attitude, lab"),
        "{err}"
    );
    let err = fly(&["--jet-plant", "nn"]);
    assert!(
        err.contains("unknown jet plant 'nn'") && err.contains("polynomial, lab-nn"),
        "{err}"
    );
    let checkpoint = lab_checkpoint();
    let err = fly(&["--jet-nn", &checkpoint]);
    assert!(
        err.contains("model_7.pth") && err.contains("only used with jet plant lab-nn"),
        "{err}"
    );
    let missing = tmp.path().join("no-such.pth").display().to_string();
    let err = fly(&["--jet-plant", "lab-nn", "--jet-nn", &missing]);
    assert!(err.contains("no-such.pth"), "names the file: {err}");
}

#[test]
fn lab_nn_plant_flies_the_opening_of_short() {
    let tmp = tempfile::tempdir().unwrap();
    // The opening of `short` in small: a hover, then the start of a climb (short: 1 m in 3 s
    // after 2 s of hover; here 0.1 m in 1 s after 1 s).
    let track = TrackFile::step("short-opening", 1.0, 2.0, [0.0, 0.0, 0.1])
        .write_in(tmp.path(), "opening.toml");
    let checkpoint = lab_checkpoint();
    let fly = |plant: &[&str]| -> Value {
        let mut args = vec!["fly", "--json", "--track", track.as_str()];
        args.extend_from_slice(plant);
        serde_json::from_str(&Cli::new(BIN).ok(&args)).expect("fly --json prints JSON")
    };
    let nn = fly(&["--jet-plant", "lab-nn", "--jet-nn", &checkpoint]);
    let poly = fly(&[]);
    eprintln!("lab-nn: {nn:#}\npolynomial: {poly:#}");
    assert_eq!(
        nn["options"],
        serde_json::json!({"jet_plant": "lab-nn", "jet_nn": checkpoint, "mpc_model": "attitude"})
    );
    for v in [&nn, &poly] {
        assert_eq!(v["feasible"], true, "{v}");
        assert_eq!(v["qp_failures"], 0);
        assert_eq!(v["diagnostics"]["qp_solves"], 400, "2 s at 5 ms");
    }
    let num = |v: &Value, k: &str| v[k].as_f64().unwrap();
    let (max_nn, max_poly) = (num(&nn, "max_com_error_m"), num(&poly, "max_com_error_m"));
    assert!(
        max_nn > 0.0 && max_nn < MAX_OPENING_COM_ERROR_M,
        "lab-nn max CoM error {max_nn} m"
    );
    assert!(
        max_poly < MAX_OPENING_COM_ERROR_M,
        "polynomial max CoM error {max_poly} m"
    );
    // The network plant is another jet, and costs less thrust power here as on all of `short`
    // (docs/flight.md, "Flight fidelity": median E 703 J vs 1409 J); measured 34.8 J vs 43.5 J.
    let (e_nn, e_poly) = (num(&nn, "energy_j"), num(&poly, "energy_j"));
    assert!(
        e_nn > 0.0 && e_nn < 0.9 * e_poly,
        "E lab-nn {e_nn} J vs polynomial {e_poly} J"
    );
}

/// Bound on the worst CoM error of the 0.1 m climb in 1 s (m): measured 0.0477 with lab-nn,
/// 0.0413 with the polynomial plant (release build; the test build flies the same numbers).
const MAX_OPENING_COM_ERROR_M: f64 = 0.06;
