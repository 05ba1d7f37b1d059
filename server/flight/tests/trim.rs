//! The trim of the public iRonCub-Mk3 at the home posture matches the Pinocchio-checked values of flight.md.

use std::path::PathBuf;

use jc_flight::trim::solve_trim;
use jc_model::urdf::load_urdf;

fn reference_robot() -> jc_model::Robot {
    let root =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/reference/ironcub-models");
    load_urdf(
        &root.join("iRonCub-Mk3/iRonCub/robots/iRonCub-Mk3/model_stl.urdf"),
        Some(&root),
    )
    .unwrap()
}

fn home() -> jc_model::kinematics::Posture {
    let d = std::f64::consts::PI / 180.0;
    let mut p = jc_model::kinematics::Posture::new();
    p.insert("torso_roll".into(), -1.02 * d);
    for s in ["l", "r"] {
        for (n, v) in [
            ("shoulder_pitch", -19.0),
            ("shoulder_roll", 18.68),
            ("shoulder_yaw", 31.0),
            ("elbow", 15.0),
            ("hip_pitch", 19.6),
            ("hip_roll", 8.43),
            ("hip_yaw", 4.64),
            ("ankle_pitch", 1.71),
            ("ankle_roll", -8.33),
        ] {
            p.insert(format!("{s}_{n}"), v * d);
        }
    }
    p
}

#[test]
fn nominal_trim_matches_reference_values() {
    let trim = solve_trim(&reference_robot(), &home(), 9.81).unwrap();
    // flight.md: roll −0.93°, pitch +17.76° (2-decimal rounding → 0.006°), thrusts to 0.01 N.
    assert!(
        (trim.root_roll_rad.to_degrees() + 0.93).abs() < 0.006,
        "roll {}",
        trim.root_roll_rad.to_degrees()
    );
    assert!(
        (trim.root_pitch_rad.to_degrees() - 17.76).abs() < 0.006,
        "pitch {}",
        trim.root_pitch_rad.to_degrees()
    );
    for (t, e) in trim.thrusts_n.iter().zip([160.75, 163.22, 184.84, 187.91]) {
        assert!((t - e).abs() < 0.006, "thrusts {:?}", trim.thrusts_n);
    }
    assert!(trim.residual < 1e-9, "residual {}", trim.residual);
}
