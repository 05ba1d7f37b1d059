//! The MPC's linearisation against finite differences of the nonlinear model.

use crate::common;

use jc_dynamics::JOINT_Q_OFFSET;
use jc_flight::mpc::operating_point::NominalModel;
use jc_flight::plant::{Plant, trimmed_plant};
use nalgebra::SMatrix;

/// The body-frame thrust wrench A_B(s) T for the plant's current joints.
fn thrust_wrench(model: &mut NominalModel, plant: &Plant, t: &[f64; 4]) -> nalgebra::Vector6<f64> {
    let op = model.operating_point(&plant.measurement(), t).unwrap().op;
    op.thrust_map * nalgebra::Vector4::from_column_slice(t)
}

#[test]
fn joint_map_matches_finite_differences_of_the_thrust_map() {
    let robot = common::reference_robot_with_builtin_pose_and_servos();
    let (mut plant, trim) = trimmed_plant(&robot).unwrap();
    let mut model = NominalModel::new(&robot, &plant.measurement()).unwrap();
    let op = model
        .operating_point(&plant.measurement(), &trim)
        .unwrap()
        .op;
    let arms = *plant.arm_joint_indices();
    let mut fd = SMatrix::<f64, 6, 8>::zeros();
    let h = 1e-6;
    for (c, &k) in arms.iter().enumerate() {
        let q0 = plant.q[JOINT_Q_OFFSET + k];
        // The map is evaluated at the commanded arm angles.
        let t0 = plant.joint_targets[k];
        plant.joint_targets[k] = t0 + h;
        let wp = thrust_wrench(&mut model, &plant, &trim);
        plant.joint_targets[k] = t0 - h;
        let wm = thrust_wrench(&mut model, &plant, &trim);
        plant.joint_targets[k] = t0;
        let _ = q0;
        fd.set_column(c, &((wp - wm) / (2.0 * h)));
    }
    let err = (op.joint_map - fd).abs().max();
    eprintln!("analytic {:.4}\nfd {:.4}", op.joint_map, fd);
    // Central differences at h = 1e-6 are accurate to ~1e-7 relative here.
    assert!(err < 1e-5 * fd.abs().max(), "max error {err}");
}
