//! Agreement with Pinocchio (pip package `pin`) on the public iRonCub-Mk3 URDF at random
//! postures and velocities. The helper `pinocchio_reference.py` maps everything to our
//! configuration order; the test fails with a clear message when Python or Pinocchio is missing.

use crate::common;

use common::*;
use jc_dynamics::{
    Data, ExternalForces, ReferenceFrame, aba, centroidal_momentum, centroidal_momentum_matrix,
    com_jacobian, crba, forward_kinematics, frame_jacobian, frame_placement, rnea,
};
use jc_testkit::Python;
use nalgebra::{DMatrix, DVector, Vector6};
use serde_json::{Value, json};

fn run_pinocchio(request: &Value) -> Value {
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/pinocchio_reference.py");
    Python::new(script, "the pip package 'pin' (Pinocchio)")
        .stdin(request.to_string())
        .json()
}

fn vector(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn matrix(v: &Value) -> DMatrix<f64> {
    let rows: Vec<Vec<f64>> = v.as_array().unwrap().iter().map(vector).collect();
    DMatrix::from_fn(rows.len(), rows[0].len(), |i, j| rows[i][j])
}

/// Records the worst relative difference per quantity and fails beyond the tolerance.
#[derive(Default)]
struct Worst(std::collections::BTreeMap<&'static str, f64>);

impl Worst {
    fn check(&mut self, what: &'static str, case: usize, ours: &[f64], theirs: &[f64], tol: f64) {
        let e = rel_err(ours, theirs);
        let w = self.0.entry(what).or_insert(0.0);
        *w = w.max(e);
        assert!(
            e < tol,
            "case {case}: {what} differs from Pinocchio by {e:e} (relative, tolerance {tol:e})"
        );
    }
}

/// One test state: q, v, a (for RNEA) and τ (for ABA).
type Case = (DVector<f64>, DVector<f64>, DVector<f64>, DVector<f64>);

#[test]
fn agrees_with_pinocchio_on_the_public_ironcub_model() {
    let model = reference_model();
    let mut data = Data::new(&model);
    let frames = [
        "chest",
        "l_arm_jet_turbine",
        "r_arm_jet_turbine",
        "chest_l_jet_turbine",
        "l_sole",
        "head",
    ];
    let frame_ids: Vec<usize> = frames
        .iter()
        .map(|f| model.frame_index(f).unwrap())
        .collect();
    let mut rng = rng(2024);
    let dt = 0.3;
    let cases: Vec<Case> = (0..6)
        .map(|k| {
            // One case near the world origin, the others up to 15 m away (the gates track's extent).
            let range = if k == 0 { 0.0 } else { 15.0 };
            let q = random_q(&model, &mut rng, range);
            let v = random_vec(model.nv, &mut rng, 2.0);
            let a = random_vec(model.nv, &mut rng, 5.0);
            let tau = random_vec(model.nv, &mut rng, 20.0);
            (q, v, a, tau)
        })
        .collect();
    // Jet thrusts and a push on the head, as body-frame wrenches (Pinocchio's fext convention).
    let mut fext = ExternalForces::new(&model);
    for (jet, thrust_n) in [
        "l_arm_jet_turbine",
        "r_arm_jet_turbine",
        "chest_l_jet_turbine",
        "chest_r_jet_turbine",
    ]
    .iter()
    .zip([160.75, 163.22, 184.84, 187.91])
    {
        fext.add_thrust(&model, model.frame_index(jet).unwrap(), thrust_n)
            .unwrap();
    }
    let head = model.frame_index("head").unwrap();
    fext.add_frame_wrench(&model, head, &Vector6::new(5.0, -10.0, 2.0, 0.3, -0.2, 0.1))
        .unwrap();
    let request = json!({
        "urdf": reference_urdf(),
        "joint_names": model.joint_names,
        "frames": frames,
        "dt": dt,
        "cases": cases.iter().map(|(q, v, a, tau)| json!({
            "q": q.as_slice(), "v": v.as_slice(), "a": a.as_slice(), "tau": tau.as_slice(),
            "fext": fext.wrenches().iter().map(|w| w.as_slice().to_vec()).collect::<Vec<_>>(),
        })).collect::<Vec<_>>(),
    });
    let reply = run_pinocchio(&request);
    let mut worst = Worst::default();
    let mut jac = DMatrix::zeros(6, model.nv);
    for (c, ((q, v, a, tau), pin)) in cases
        .iter()
        .zip(reply["cases"].as_array().unwrap())
        .enumerate()
    {
        let (q, v) = (q.as_slice(), v.as_slice());
        // 1e-8 relative (max-norm) as required: far above rounding (~1e-13 here), far below any
        // modelling difference (a wrong convention or merge shows up at 1e-2 or more).
        let tol = 1e-8;
        crba(&model, &mut data, q).unwrap();
        worst.check(
            "mass matrix",
            c,
            data.mass_matrix.as_slice(),
            matrix(&pin["mass_matrix"]).as_slice(),
            tol,
        );
        com_jacobian(&model, &mut data, q).unwrap();
        worst.check("CoM", c, data.com.as_slice(), &vector(&pin["com"]), tol);
        worst.check(
            "CoM Jacobian",
            c,
            data.com_jacobian.as_slice(),
            matrix(&pin["com_jacobian"]).as_slice(),
            tol,
        );
        centroidal_momentum_matrix(&model, &mut data, q).unwrap();
        worst.check(
            "A_G",
            c,
            data.centroidal_matrix.as_slice(),
            matrix(&pin["centroidal_matrix"]).as_slice(),
            tol,
        );
        worst.check(
            "locked inertia",
            c,
            data.centroidal_inertia.as_slice(),
            matrix(&pin["centroidal_inertia"]).as_slice(),
            tol,
        );
        centroidal_momentum(&model, &mut data, q, v).unwrap();
        worst.check(
            "h_G",
            c,
            data.centroidal_momentum.as_slice(),
            &vector(&pin["centroidal_momentum"]),
            tol,
        );
        rnea(&model, &mut data, q, v, a.as_slice(), None).unwrap();
        worst.check("RNEA", c, data.tau.as_slice(), &vector(&pin["rnea"]), tol);
        aba(&model, &mut data, q, v, tau.as_slice(), None).unwrap();
        worst.check("ABA", c, data.ddq.as_slice(), &vector(&pin["aba"]), tol);
        aba(&model, &mut data, q, v, tau.as_slice(), Some(&fext)).unwrap();
        worst.check(
            "ABA with external forces",
            c,
            data.ddq.as_slice(),
            &vector(&pin["aba_fext"]),
            tol,
        );
        let mut qn = vec![0.0; model.nq];
        model.integrate(q, v, dt, &mut qn).unwrap();
        worst.check("integrate", c, &qn, &vector(&pin["integrate"]), 1e-12);
        forward_kinematics(&model, &mut data, q, None).unwrap();
        for (f, pf) in frame_ids.iter().zip(pin["frames"].as_array().unwrap()) {
            let p = frame_placement(&model, &data, *f).unwrap();
            worst.check(
                "frame translation",
                c,
                p.translation.as_slice(),
                &vector(&pf["translation"]),
                1e-12,
            );
            worst.check(
                "frame rotation",
                c,
                p.rotation.as_slice(),
                matrix(&pf["rotation"]).as_slice(),
                1e-12,
            );
            frame_jacobian(
                &model,
                &data,
                *f,
                ReferenceFrame::LocalWorldAligned,
                &mut jac,
            )
            .unwrap();
            worst.check(
                "LWA Jacobian",
                c,
                jac.as_slice(),
                matrix(&pf["jacobian_lwa"]).as_slice(),
                tol,
            );
            frame_jacobian(&model, &data, *f, ReferenceFrame::Local, &mut jac).unwrap();
            worst.check(
                "local Jacobian",
                c,
                jac.as_slice(),
                matrix(&pf["jacobian_local"]).as_slice(),
                tol,
            );
        }
    }
    eprintln!(
        "Pinocchio {} — worst relative differences: {:?}",
        reply["pinocchio_version"], worst.0
    );
}
