//! Integration tests of `jetcodesign sim` (the real binary): open-loop runs from trim and their
//! bad input.

use jc_testkit::Cli;
use serde_json::Value;

const BIN: &str = env!("CARGO_BIN_EXE_jetcodesign");

fn sim_json(args: &[&str]) -> Value {
    let mut all = vec!["sim", "--json"];
    all.extend_from_slice(args);
    serde_json::from_str(&Cli::new(BIN).ok(&all)).expect("sim --json prints JSON")
}

#[test]
fn holds_trim_by_default_and_given_controls_otherwise() {
    let v = sim_json(&["--duration", "0.2"]);
    for state in ["initial", "final"] {
        assert_eq!(v[state]["base_position_m"].as_array().unwrap().len(), 3);
        let q = v[state]["base_quat_wxyz"].as_array().unwrap();
        let norm: f64 = q.iter().map(|x| x.as_f64().unwrap().powi(2)).sum();
        assert!((norm - 1.0).abs() < 1e-12);
        assert_eq!(
            v[state]["joint_positions_rad"].as_object().unwrap().len(),
            26
        );
    }
    // The trim thrusts of the nominal design (docs/flight.md: 160.75 / 163.22 / 184.84 / 187.91 N,
    // rounded to 0.01 N there).
    let t: Vec<f64> = v["thrusts_n"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    for (got, want) in t.iter().zip([160.75, 163.22, 184.84, 187.91]) {
        assert!((got - want).abs() < 0.01, "{got} vs {want}");
    }
    // The home posture: l_shoulder_pitch starts at −19°; held for 0.2 s it sags by < 1°.
    let home = (-19.0f64).to_radians();
    let q0 = v["initial"]["joint_positions_rad"]["l_shoulder_pitch"]
        .as_f64()
        .unwrap();
    assert!((q0 - home).abs() < 1e-12);
    let q1 = v["final"]["joint_positions_rad"]["l_shoulder_pitch"]
        .as_f64()
        .unwrap();
    assert!((q1 - home).abs() < 1f64.to_radians(), "{q1}");
    // A new target is tracked (kp 3000: a 0.3 rad step settles within 0.2 s to < 1°), the
    // given thrusts are held and the joint keeps the rest at home.
    let v = sim_json(&[
        "--duration",
        "0.2",
        "--thrusts",
        "170,170,180,180",
        "--joint-targets",
        "l_shoulder_pitch=-0.03",
    ]);
    assert_eq!(
        v["thrusts_n"],
        serde_json::json!([170.0, 170.0, 180.0, 180.0])
    );
    let q1 = v["final"]["joint_positions_rad"]["l_shoulder_pitch"]
        .as_f64()
        .unwrap();
    assert!((q1 + 0.03).abs() < 1f64.to_radians(), "{q1}");
}

#[test]
fn bad_input_is_named() {
    let cases: [(&[&str], &str); 8] = [
        (&["--duration", "0"], "duration 0 s"),
        (&["--duration", "-1"], "duration -1 s"),
        (&["--duration", "inf"], "duration inf s"),
        (
            &["--duration", "1", "--thrusts", "1,2,3"],
            "4 comma-separated",
        ),
        (
            &["--duration", "1", "--thrusts", "1,2,300,4"],
            "jet 2 = 300 N",
        ),
        (
            &["--duration", "1", "--thrusts", "1,NaN,3,4"],
            "jet 1 = NaN N",
        ),
        (
            &["--duration", "1", "--joint-targets", "l_wing=0.1"],
            "unknown joint 'l_wing'",
        ),
        (
            &["--duration", "1", "--joint-targets", "l_elbow=inf"],
            "l_elbow = inf rad",
        ),
    ];
    for (args, message) in cases {
        let mut all = vec!["sim"];
        all.extend_from_slice(args);
        let err = Cli::new(BIN).fails(&all);
        assert!(err.contains(message), "{args:?}: {err}");
    }
}
