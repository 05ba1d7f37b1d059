//! Physical invariants of the algorithms on the public iRonCub-Mk3 model at random states:
//! ABA inverts RNEA, CRBA is the symmetric positive-definite M that RNEA implies, and the
//! centroidal momentum changes exactly by the external wrenches plus gravity.

use crate::common;

use common::*;
use jc_dynamics::{
    Data, ExternalForces, ReferenceFrame, aba, centroidal_momentum, centroidal_momentum_matrix,
    com_jacobian, crba, forward_kinematics, frame_jacobian, frame_placement, frame_velocity, rnea,
};
use nalgebra::{DMatrix, DVector, Vector3, Vector6};

/// Thrusts on the four jets plus a push on the head: a generic external load.
fn jets_and_push(model: &jc_dynamics::Model, thrusts: [f64; 4]) -> ExternalForces {
    let mut fext = ExternalForces::new(model);
    let jets = [
        "l_arm_jet_turbine",
        "r_arm_jet_turbine",
        "chest_l_jet_turbine",
        "chest_r_jet_turbine",
    ];
    for (name, t) in jets.iter().zip(thrusts) {
        fext.add_thrust(model, model.frame_index(name).unwrap(), t)
            .unwrap();
    }
    let head = model.frame_index("head").unwrap();
    fext.add_frame_wrench(model, head, &Vector6::new(3.0, -20.0, 5.0, 0.5, 0.2, -0.3))
        .unwrap();
    fext
}

#[test]
fn aba_inverts_rnea_with_and_without_external_forces() {
    let model = reference_model();
    let mut data = Data::new(&model);
    let mut rng = rng(1);
    let fext = jets_and_push(&model, [160.0, 163.0, 185.0, 188.0]);
    let mut worst: f64 = 0.0;
    for case in 0..8 {
        let q = random_q(&model, &mut rng, 12.0);
        let v = random_vec(model.nv, &mut rng, 2.0);
        let a = random_vec(model.nv, &mut rng, 10.0);
        let f = if case % 2 == 0 { None } else { Some(&fext) };
        rnea(
            &model,
            &mut data,
            q.as_slice(),
            v.as_slice(),
            a.as_slice(),
            f,
        )
        .unwrap();
        let tau = data.tau.clone();
        aba(
            &model,
            &mut data,
            q.as_slice(),
            v.as_slice(),
            tau.as_slice(),
            f,
        )
        .unwrap();
        let err = (&data.ddq - &a).amax();
        worst = worst.max(err);
        // 1e-9 absolute on accelerations of order 10: M's condition number (~1e6 for the light
        // wrist/ankle links) times rounding leaves ~1e-10.
        assert!(err < 1e-9, "case {case}: |ABA(RNEA(a)) − a| = {err:e}");
    }
    eprintln!("worst |ABA(RNEA(a)) − a| = {worst:e}");
}

#[test]
fn crba_is_symmetric_positive_definite_and_matches_rnea_columns() {
    let model = reference_model();
    let mut data = Data::new(&model);
    let mut rng = rng(2);
    let zero = DVector::zeros(model.nv);
    let mut worst: f64 = 0.0;
    for _ in 0..4 {
        let q = random_q(&model, &mut rng, 12.0);
        crba(&model, &mut data, q.as_slice()).unwrap();
        let m = data.mass_matrix.clone();
        assert_eq!(
            (&m - m.transpose()).amax(),
            0.0,
            "CRBA writes both triangles from one value"
        );
        let eig = m.clone().symmetric_eigenvalues();
        assert!(
            eig.min() > 0.0,
            "M is positive definite (smallest eigenvalue {})",
            eig.min()
        );
        rnea(
            &model,
            &mut data,
            q.as_slice(),
            zero.as_slice(),
            zero.as_slice(),
            None,
        )
        .unwrap();
        let gravity = data.tau.clone();
        for i in 0..model.nv {
            let mut e = DVector::zeros(model.nv);
            e[i] = 1.0;
            rnea(
                &model,
                &mut data,
                q.as_slice(),
                zero.as_slice(),
                e.as_slice(),
                None,
            )
            .unwrap();
            let col = &data.tau - &gravity;
            let err = (col - m.column(i)).amax();
            worst = worst.max(err);
            // M entries reach ~500 kg·m (base block, 12 m away); 1e-10 is rounding.
            assert!(err < 1e-10, "column {i}: {err:e}");
        }
        // ½ vᵀ M v equals the kinetic energy summed body by body from frame velocities.
        let v = random_vec(model.nv, &mut rng, 1.0);
        let t_matrix = 0.5 * v.dot(&(&m * &v));
        let t_bodies = kinetic_energy(&model, &mut data, &q, &v);
        assert!(
            (t_matrix - t_bodies).abs() < 1e-10 * t_bodies.max(1.0),
            "{t_matrix} vs {t_bodies}"
        );
    }
    eprintln!("worst |M e_i − (RNEA(q,0,e_i) − RNEA(q,0,0))| = {worst:e}");
}

/// ½ Σ_b (m |v_c|² + ω·I_c ω) from frame velocities at each body's CoM (an independent route).
fn kinetic_energy(
    model: &jc_dynamics::Model,
    data: &mut Data,
    q: &DVector<f64>,
    v: &DVector<f64>,
) -> f64 {
    forward_kinematics(model, data, q.as_slice(), Some(v.as_slice())).unwrap();
    let mut t = 0.0;
    for b in 0..model.n_bodies() {
        // The frame named after the body is the body frame itself.
        let f = model.frame_index(&model.body_names[b]).unwrap();
        assert_eq!(model.frames[f].body, b);
        let vel = frame_velocity(model, data, f, ReferenceFrame::Local).unwrap();
        let inertial = &model.body_inertia[b];
        let w = Vector3::new(vel[3], vel[4], vel[5]);
        let vc = Vector3::new(vel[0], vel[1], vel[2]) + w.cross(&inertial.com_m);
        t += 0.5 * (inertial.mass_kg * vc.norm_squared() + w.dot(&(inertial.inertia_kgm2 * w)));
    }
    t
}

#[test]
fn centroidal_momentum_is_a_g_times_v_and_frame_velocity_is_j_times_v() {
    let model = reference_model();
    let mut data = Data::new(&model);
    let mut rng = rng(3);
    let mut jac = DMatrix::zeros(6, model.nv);
    for _ in 0..3 {
        let q = random_q(&model, &mut rng, 12.0);
        let v = random_vec(model.nv, &mut rng, 2.0);
        centroidal_momentum_matrix(&model, &mut data, q.as_slice()).unwrap();
        let h_matrix = &data.centroidal_matrix * &v;
        centroidal_momentum(&model, &mut data, q.as_slice(), v.as_slice()).unwrap();
        assert!((h_matrix - data.centroidal_momentum).amax() < 1e-11);
        // The linear momentum is m ċ.
        com_jacobian(&model, &mut data, q.as_slice()).unwrap();
        let p = (&data.com_jacobian * &v) * model.total_mass_kg;
        assert!((p - data.centroidal_momentum.fixed_rows::<3>(0)).amax() < 1e-11);
        forward_kinematics(&model, &mut data, q.as_slice(), Some(v.as_slice())).unwrap();
        for f in 0..model.frames.len() {
            for reference in [ReferenceFrame::Local, ReferenceFrame::LocalWorldAligned] {
                frame_jacobian(&model, &data, f, reference, &mut jac).unwrap();
                let direct = frame_velocity(&model, &data, f, reference).unwrap();
                assert!(
                    (&jac * &v - direct).amax() < 1e-12,
                    "frame {}",
                    model.frames[f].name
                );
            }
        }
    }
}

/// dh_G/dt by finite differences along q(t) = q ⊕ (v t + ½ a t²), v(t) = v + a t, where
/// a = ABA(q, v, τ, f_ext): it must equal the external wrenches plus gravity about the CoM.
fn momentum_rate_fd(
    model: &jc_dynamics::Model,
    data: &mut Data,
    q: &DVector<f64>,
    v: &DVector<f64>,
    a: &DVector<f64>,
) -> Vector6<f64> {
    let h = 1e-4;
    let mut at = |t: f64| {
        let xi = v * t + a * (0.5 * t * t);
        let qt = integrate(model, q, &xi, 1.0);
        let vt = v + a * t;
        centroidal_momentum(model, data, qt.as_slice(), vt.as_slice()).unwrap();
        data.centroidal_momentum
    };
    // Richardson extrapolation of two central differences: O(h⁴) truncation, because light
    // wrist and ankle links reach accelerations of 10³ rad/s² under random torques.
    let d1 = (at(h) - at(-h)) / (2.0 * h);
    let d2 = (at(0.5 * h) - at(-0.5 * h)) / h;
    (d2 * 4.0 - d1) / 3.0
}

#[test]
fn momentum_rate_equals_gravity_plus_external_wrenches() {
    let model = reference_model();
    let mut data = Data::new(&model);
    let mut rng = rng(4);
    let m = model.total_mass_kg;
    let mut worst: f64 = 0.0;
    for case in 0..4 {
        let q = random_q(&model, &mut rng, 10.0);
        let v = random_vec(model.nv, &mut rng, 1.0);
        // Internal joint torques (any) change no momentum; the base wrench stays zero.
        let mut tau = random_vec(model.nv, &mut rng, 5.0);
        tau.rows_mut(0, 6).fill(0.0);
        let thrusts = [100.0 + 10.0 * case as f64, 150.0, 170.0, 90.0];
        let fext = jets_and_push(&model, thrusts);
        for with_forces in [false, true] {
            let f = if with_forces { Some(&fext) } else { None };
            aba(
                &model,
                &mut data,
                q.as_slice(),
                v.as_slice(),
                tau.as_slice(),
                f,
            )
            .unwrap();
            let a = data.ddq.clone();
            let rate = momentum_rate_fd(&model, &mut data, &q, &v, &a);
            // Expected: m g (free fall) plus Σ f and Σ (p − c) × f + τ about the CoM, world axes.
            centroidal_momentum(&model, &mut data, q.as_slice(), v.as_slice()).unwrap();
            let c = data.com;
            let mut expected = Vector6::new(0.0, 0.0, m * model.gravity.z, 0.0, 0.0, 0.0);
            if with_forces {
                forward_kinematics(&model, &mut data, q.as_slice(), None).unwrap();
                for (b, w) in fext.wrenches().iter().enumerate() {
                    let pose = frame_placement(
                        &model,
                        &data,
                        model.frame_index(&model.body_names[b]).unwrap(),
                    )
                    .unwrap();
                    let f = pose.rotation * Vector3::new(w[0], w[1], w[2]);
                    let n = pose.rotation * Vector3::new(w[3], w[4], w[5])
                        + (pose.translation - c).cross(&f);
                    expected += Vector6::new(f.x, f.y, f.z, n.x, n.y, n.z);
                }
            }
            let err = (rate - expected).amax();
            worst = worst.max(err);
            // Extrapolated differences with h = 1e-4: truncation ~h⁴·|a|⁴ and rounding
            // ~|h_G|·1e-16/h ~ 1e-10; 1e-6 N (or N·m) against loads of ~700 N.
            assert!(
                err < 1e-6,
                "case {case} forces {with_forces}: dh/dt {rate:?} vs {expected:?} (err {err:e})"
            );
        }
    }
    eprintln!("worst |dh_G/dt (finite differences) − (m g + Σ wrenches)| = {worst:e}");
}

#[test]
fn jet_thrust_acts_along_the_frame_minus_z_at_its_origin() {
    // A thrust on one jet must equal the same force given in world axes at the jet origin.
    let model = reference_model();
    let mut data = Data::new(&model);
    let mut rng = rng(6);
    let q = random_q(&model, &mut rng, 2.0);
    let v = random_vec(model.nv, &mut rng, 1.0);
    let tau = DVector::zeros(model.nv);
    let jet = model.frame_index("l_arm_jet_turbine").unwrap();
    forward_kinematics(&model, &mut data, q.as_slice(), None).unwrap();
    let pose = frame_placement(&model, &data, jet).unwrap();
    let mut by_thrust = ExternalForces::new(&model);
    by_thrust.add_thrust(&model, jet, 120.0).unwrap();
    let mut by_world = ExternalForces::new(&model);
    by_world
        .add_world_force_at_frame(
            &model,
            &data,
            jet,
            &(pose.rotation * Vector3::new(0.0, 0.0, -120.0)),
        )
        .unwrap();
    aba(
        &model,
        &mut data,
        q.as_slice(),
        v.as_slice(),
        tau.as_slice(),
        Some(&by_thrust),
    )
    .unwrap();
    let a1 = data.ddq.clone();
    aba(
        &model,
        &mut data,
        q.as_slice(),
        v.as_slice(),
        tau.as_slice(),
        Some(&by_world),
    )
    .unwrap();
    assert!((a1 - &data.ddq).amax() < 1e-10);
    // And its generalised force is Jᵀ f with the LWA Jacobian of the jet frame.
    let zero = DVector::zeros(model.nv);
    rnea(
        &model,
        &mut data,
        q.as_slice(),
        zero.as_slice(),
        zero.as_slice(),
        None,
    )
    .unwrap();
    let without = data.tau.clone();
    rnea(
        &model,
        &mut data,
        q.as_slice(),
        zero.as_slice(),
        zero.as_slice(),
        Some(&by_thrust),
    )
    .unwrap();
    let mut jac = DMatrix::zeros(6, model.nv);
    frame_jacobian(
        &model,
        &data,
        jet,
        ReferenceFrame::LocalWorldAligned,
        &mut jac,
    )
    .unwrap();
    let f = pose.rotation * Vector3::new(0.0, 0.0, -120.0);
    let jt_f = jac.rows(0, 3).transpose() * f;
    assert!((without - &data.tau - jt_f).amax() < 1e-10);
}
