//! Building the dynamics model from a description: body merging, frames, configuration helpers,
//! error handling, and an analytic single-body case.

use crate::common;

use std::collections::BTreeMap;

use common::*;
use jc_dynamics::{
    Data, DynamicsError, Model, ReferenceFrame, aba, base_pose, center_of_mass,
    centroidal_momentum_matrix, crba, forward_kinematics, frame_jacobian, frame_placement,
};
use jc_model::kinematics::{link_poses, whole_body};
use jc_model::{Inertial, JointKind, JointSpec, Link, Robot};
use nalgebra::{DMatrix, DVector, Isometry3, Matrix3, Vector3};

#[test]
fn reference_model_has_one_body_per_revolute_joint_and_every_link_as_a_frame() {
    let robot = reference_urdf_robot();
    let model = Model::from_robot(&robot).unwrap();
    assert_eq!(model.n_joints, 26);
    assert_eq!(model.n_bodies(), 27);
    assert_eq!((model.nq, model.nv), (33, 32));
    assert_eq!(model.joint_names, robot.revolute_joint_names());
    assert_eq!(model.frames.len(), robot.links.len());
    for (k, link) in robot.links.iter().enumerate() {
        assert_eq!(model.frame_index(&link.name).unwrap(), k);
    }
    // Merging must conserve mass exactly (up to summation rounding).
    assert!((model.total_mass_kg - robot.total_mass_kg()).abs() < 1e-12);
    for (k, j) in robot.revolute_joints().enumerate() {
        assert_eq!(model.joint_limits[k], j.limits);
        assert_eq!(model.joint_damping[k], j.damping);
    }
    assert!(model.parent.iter().enumerate().skip(1).all(|(i, &p)| p < i));
}

#[test]
fn frames_and_mass_properties_match_the_description_kinematics() {
    // jc_model::kinematics is an independent, link-by-link implementation (no merging): every
    // frame pose and the whole-body mass properties must agree to rounding (1e-12).
    let robot = reference_urdf_robot();
    let model = Model::from_robot(&robot).unwrap();
    let mut data = Data::new(&model);
    let mut rng = rng(11);
    for _ in 0..5 {
        let q = random_q(&model, &mut rng, 3.0);
        let root = base_pose(q.as_slice()).unwrap();
        let posture: BTreeMap<String, f64> = model
            .joint_names
            .iter()
            .enumerate()
            .map(|(k, n)| (n.clone(), q[7 + k]))
            .collect();
        let poses = link_poses(&robot, &root, &posture);
        forward_kinematics(&model, &mut data, q.as_slice(), None).unwrap();
        for (l, pose) in poses.iter().enumerate() {
            let f = frame_placement(&model, &data, l).unwrap();
            let expected = jc_dynamics::Se3::from_isometry(pose);
            assert!(
                (f.translation - expected.translation).norm() < 1e-12,
                "frame {}",
                robot.links[l].name
            );
            assert!(
                (f.rotation - expected.rotation).norm() < 1e-12,
                "frame {}",
                robot.links[l].name
            );
        }
        let wb = whole_body(&robot, &root, &posture);
        center_of_mass(&model, &mut data, q.as_slice()).unwrap();
        assert!((data.com - wb.com_m).norm() < 1e-12);
        centroidal_momentum_matrix(&model, &mut data, q.as_slice()).unwrap();
        assert!((data.com - wb.com_m).norm() < 1e-12);
        assert!((data.centroidal_inertia - wb.centroidal_inertia_kgm2).norm() < 1e-11);
        // The locked inertia is also the rotational block of A_G for a pure base rotation.
        let ag_rot = data.centroidal_matrix.fixed_view::<3, 3>(3, 3).into_owned();
        let r0 = data.body_placements[0].rotation;
        assert!((ag_rot - wb.centroidal_inertia_kgm2 * r0).norm() < 1e-11);
    }
}

#[test]
fn integrate_moves_joints_linearly_and_the_base_along_a_constant_twist() {
    let model = reference_model();
    let mut rng = rng(5);
    let q = random_q(&model, &mut rng, 1.0);
    let v = random_vec(model.nv, &mut rng, 1.0);
    // Two half steps equal one step: the exponential of a constant twist is a one-parameter group.
    let full = integrate(&model, &q, &v, 0.2);
    let half = integrate(&model, &integrate(&model, &q, &v, 0.1), &v, 0.1);
    assert!((full.clone() - half).norm() < 1e-14 * 10.0);
    for k in 0..model.n_joints {
        assert!((full[7 + k] - (q[7 + k] + 0.2 * v[6 + k])).abs() < 1e-15);
    }
    let quat_norm = full.rows(3, 4).norm();
    assert!((quat_norm - 1.0).abs() < 1e-15);
    // Pure linear base velocity: the base moves along R v.
    let mut vl = DVector::zeros(model.nv);
    vl[0] = 1.0;
    vl[2] = -2.0;
    let moved = integrate(&model, &q, &vl, 0.5);
    let r = base_pose(q.as_slice()).unwrap().rotation;
    let expected = Vector3::new(q[0], q[1], q[2]) + r * Vector3::new(0.5, 0.0, -1.0);
    assert!((Vector3::new(moved[0], moved[1], moved[2]) - expected).norm() < 1e-15 * 10.0);
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let model = reference_model();
    let mut data = Data::new(&model);
    let q = model.neutral_configuration();
    let short = vec![0.0; model.nq - 1];
    assert!(matches!(
        forward_kinematics(&model, &mut data, &short, None),
        Err(DynamicsError::Length { what: "q", .. })
    ));
    let mut zero_quat = q.clone();
    zero_quat[6] = 0.0;
    assert!(matches!(
        crba(&model, &mut data, zero_quat.as_slice()),
        Err(DynamicsError::Quaternion { .. })
    ));
    let mut nan_quat = q.clone();
    nan_quat[3] = f64::NAN;
    assert!(matches!(
        crba(&model, &mut data, nan_quat.as_slice()),
        Err(DynamicsError::Quaternion { .. })
    ));
    let v = vec![0.0; model.nv];
    assert!(matches!(
        aba(&model, &mut data, q.as_slice(), &v, &v[1..], None),
        Err(DynamicsError::Length { what: "tau", .. })
    ));
    assert!(matches!(
        model.frame_index("no_such_link"),
        Err(DynamicsError::UnknownName { .. })
    ));
    let mut wrong = DMatrix::zeros(6, model.nv - 1);
    assert!(matches!(
        frame_jacobian(&model, &data, 0, ReferenceFrame::Local, &mut wrong),
        Err(DynamicsError::Shape { .. })
    ));
    let mut j = DMatrix::zeros(6, model.nv);
    assert!(matches!(
        frame_jacobian(&model, &data, 999, ReferenceFrame::Local, &mut j),
        Err(DynamicsError::Index { .. })
    ));
    let msg = model.frame_index("no_such_link").unwrap_err().to_string();
    assert!(msg.contains("no_such_link"), "{msg}");
}

fn link(name: &str, inertial: Inertial) -> Link {
    Link {
        name: name.into(),
        inertial,
        visuals: Vec::new(),
    }
}

#[test]
fn massless_moving_body_is_rejected_with_its_name() {
    let links = vec![
        link("base", Inertial::solid_box(1.0, Vector3::repeat(0.1))),
        link("ghost", Inertial::zero()),
    ];
    let joints = vec![JointSpec {
        name: "j".into(),
        kind: JointKind::Revolute,
        parent: "base".into(),
        child: "ghost".into(),
        origin: Isometry3::identity(),
        axis: Vector3::z(),
        limits: None,
        damping: 0.0,
    }];
    let robot = Robot::from_parts("two", links, joints).unwrap();
    let err = Model::from_robot(&robot).unwrap_err().to_string();
    assert!(err.contains("ghost") && err.contains("mass"), "{err}");
}

#[test]
fn free_rigid_body_follows_newton_euler() {
    // One body with its CoM at the frame origin, no joints: in body axes
    // v̇ = Rᵀg − ω × v and I ω̇ = −ω × I ω (Euler's equations), exactly.
    let inertial = Inertial {
        mass_kg: 3.0,
        com_m: Vector3::zeros(),
        inertia_kgm2: Matrix3::new(0.3, 0.01, -0.02, 0.01, 0.2, 0.03, -0.02, 0.03, 0.1),
    };
    let robot = Robot::from_parts("body", vec![link("body", inertial)], Vec::new()).unwrap();
    let model = Model::from_robot(&robot).unwrap();
    let mut data = Data::new(&model);
    let mut rng = rng(3);
    let q = random_q(&model, &mut rng, 5.0);
    let v = random_vec(6, &mut rng, 2.0);
    aba(
        &model,
        &mut data,
        q.as_slice(),
        v.as_slice(),
        &[0.0; 6],
        None,
    )
    .unwrap();
    let r = base_pose(q.as_slice()).unwrap().rotation;
    let (lin, w) = (
        Vector3::new(v[0], v[1], v[2]),
        Vector3::new(v[3], v[4], v[5]),
    );
    let expected_lin = r.inverse() * model.gravity - w.cross(&lin);
    let ii = inertial.inertia_kgm2;
    let expected_ang = ii.try_inverse().unwrap() * (-w.cross(&(ii * w)));
    // Rounding only: 1e-13 on accelerations of order 10 m/s².
    assert!((data.ddq.fixed_rows::<3>(0) - expected_lin).norm() < 1e-13);
    assert!((data.ddq.fixed_rows::<3>(3) - expected_ang).norm() < 1e-13);
}
