//! Open-loop plant at trim: thrust application, servos and integrator.

use crate::common;

use jc_flight::plant::trimmed_plant;

#[test]
fn trimmed_plant_stays_in_hover_open_loop() {
    let robot = common::reference_robot_with_builtin_pose_and_servos();
    let (mut plant, _) = trimmed_plant(&robot).unwrap();
    let s0 = plant.state().unwrap();
    let q0 = plant.q.clone();
    for _ in 0..500 {
        plant.step().unwrap();
    }
    let s1 = plant.state().unwrap();
    let drift = (s1.com_m - s0.com_m).norm();
    let joint_dev = (7..plant.q.len())
        .map(|k| (plant.q[k] - q0[k]).abs())
        .fold(0.0, f64::max);
    eprintln!(
        "CoM drift {drift:.3e} m, max joint deviation {joint_dev:.3e} rad, v {:.3e}",
        plant.v.norm()
    );
    // The trim residual is 1e-9 N, so the drift comes only from the servos sagging under the
    // internal loads (a few mrad), which tilts the jets slightly: measured 6.8 mm after 0.5 s.
    // A wrong thrust point, sign or servo would give metres; 2 cm bounds the sag effect.
    assert!(drift < 0.02, "CoM drift {drift}");
    assert!(joint_dev < 0.02, "joint deviation {joint_dev}");
}
