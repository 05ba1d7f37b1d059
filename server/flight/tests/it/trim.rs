//! The trim of the public iRonCub-Mk3 at the home posture matches the Pinocchio-checked values of docs/flight.md.

use crate::common;

use jc_flight::trim::solve_trim;

#[test]
fn nominal_trim_matches_reference_values() {
    // The public URDF at the lab's home posture (docs/flight.md's values were computed with Pinocchio on it).
    let robot = common::reference_robot_with_builtin_pose_and_servos();
    let trim = solve_trim(&robot, &robot.home_posture, 9.81).unwrap();
    // docs/flight.md: roll −0.93°, pitch +17.76° (2-decimal rounding → 0.006°), thrusts to 0.01 N.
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
