//! Every Jacobian against central finite differences of forward kinematics through `integrate`
//! (so base columns are checked on the manifold, w.r.t. the base twist in base axes).

use crate::common;

use common::*;
use jc_dynamics::{
    Data, Model, ReferenceFrame, Se3, center_of_mass, com_jacobian, forward_kinematics,
    frame_com_offset_jacobian, frame_jacobian, frame_placement, relative_frame_jacobian,
};
use nalgebra::{DMatrix, DVector, Vector3, Vector6};

/// Step of the central differences: truncation ~h²·(second derivatives ≲ 10) ~ 1e-9, rounding
/// ~1e-16·|p|/h ~ 1e-10 for positions up to 10 m.
const H: f64 = 1e-5;
/// Tolerance on Jacobian entries (of order 1 m/rad or 1): a few times the FD error above.
const TOL: f64 = 1e-7;

/// Placements of every frame at q ⊕ (±H e_k), for each velocity index k.
fn perturbed_placements(
    model: &Model,
    data: &mut Data,
    q: &DVector<f64>,
) -> Vec<(Vec<Se3>, Vec<Se3>)> {
    (0..model.nv)
        .map(|k| {
            let mut e = DVector::zeros(model.nv);
            e[k] = 1.0;
            let mut at = |t: f64| {
                let qt = integrate(model, q, &e, t);
                forward_kinematics(model, data, qt.as_slice(), None).unwrap();
                (0..model.frames.len())
                    .map(|f| frame_placement(model, data, f).unwrap())
                    .collect::<Vec<_>>()
            };
            (at(H), at(-H))
        })
        .collect()
}

fn fd_column(plus: &Se3, minus: &Se3, reference: ReferenceFrame, nominal: &Se3) -> Vector6<f64> {
    let lin = (plus.translation - minus.translation) / (2.0 * H);
    // ω in world axes from R₊R₋ᵀ (second-order accurate: the BCH commutator term is O(h³)).
    let w = log3(&(plus.rotation * minus.rotation.transpose())) / (2.0 * H);
    let (lin, w) = match reference {
        ReferenceFrame::LocalWorldAligned => (lin, w),
        ReferenceFrame::Local => (
            nominal.rotation.transpose() * lin,
            nominal.rotation.transpose() * w,
        ),
    };
    Vector6::new(lin.x, lin.y, lin.z, w.x, w.y, w.z)
}

#[test]
fn frame_jacobians_match_finite_differences_for_every_frame() {
    let model = reference_model();
    let mut data = Data::new(&model);
    let mut rng = rng(7);
    let mut jac = DMatrix::zeros(6, model.nv);
    let mut worst: f64 = 0.0;
    for _ in 0..2 {
        let q = random_q(&model, &mut rng, 10.0);
        let perturbed = perturbed_placements(&model, &mut data, &q);
        forward_kinematics(&model, &mut data, q.as_slice(), None).unwrap();
        for f in 0..model.frames.len() {
            let nominal = frame_placement(&model, &data, f).unwrap();
            for reference in [ReferenceFrame::LocalWorldAligned, ReferenceFrame::Local] {
                frame_jacobian(&model, &data, f, reference, &mut jac).unwrap();
                for (k, (plus, minus)) in perturbed.iter().enumerate() {
                    let fd = fd_column(&plus[f], &minus[f], reference, &nominal);
                    let err = (jac.column(k) - fd).amax();
                    worst = worst.max(err);
                    assert!(
                        err < TOL,
                        "frame {} {reference:?} column {k}: {err:e}",
                        model.frames[f].name
                    );
                }
            }
        }
    }
    eprintln!("worst |J − FD| over all frames = {worst:e}");
}

#[test]
fn relative_jacobians_match_finite_differences() {
    // Jets relative to the chest (the MPC's J_ω), plus pairs on other branches and the reverse
    // direction, so both the "+" and "−" column rules are exercised.
    let model = reference_model();
    let mut data = Data::new(&model);
    let mut rng = rng(8);
    let pairs = [
        ("l_arm_jet_turbine", "chest"),
        ("r_arm_jet_turbine", "chest"),
        ("chest_l_jet_turbine", "chest"),
        ("chest", "l_arm_jet_turbine"),
        ("l_sole", "r_arm_jet_turbine"),
        ("head", "root_link"),
    ];
    let mut jac = DMatrix::zeros(6, model.nv);
    let mut worst: f64 = 0.0;
    for _ in 0..2 {
        let q = random_q(&model, &mut rng, 10.0);
        let perturbed = perturbed_placements(&model, &mut data, &q);
        forward_kinematics(&model, &mut data, q.as_slice(), None).unwrap();
        for (a, b) in pairs {
            let (fa, fb) = (model.frame_index(a).unwrap(), model.frame_index(b).unwrap());
            relative_frame_jacobian(&model, &data, fa, fb, &mut jac).unwrap();
            assert_eq!(
                jac.columns(0, 6).amax(),
                0.0,
                "base columns of a relative Jacobian vanish"
            );
            for (k, (plus, minus)) in perturbed.iter().enumerate() {
                // Pose of a in b: p = R_bᵀ(p_a − p_b), R = R_bᵀ R_a; ω from R₊R₋ᵀ in b's axes.
                let rel = |s: &[Se3]| s[fb].inverse().compose(&s[fa]);
                let (rp, rm) = (rel(plus), rel(minus));
                let lin = (rp.translation - rm.translation) / (2.0 * H);
                let w = log3(&(rp.rotation * rm.rotation.transpose())) / (2.0 * H);
                let fd = Vector6::new(lin.x, lin.y, lin.z, w.x, w.y, w.z);
                let err = (jac.column(k) - fd).amax();
                worst = worst.max(err);
                assert!(err < TOL, "{a} relative to {b}, column {k}: {err:e}");
            }
        }
    }
    // The chest jets are rigid with the chest: no joint moves them relative to it.
    let q = random_q(&model, &mut rng, 1.0);
    forward_kinematics(&model, &mut data, q.as_slice(), None).unwrap();
    let (jet, chest) = (
        model.frame_index("chest_r_jet_turbine").unwrap(),
        model.frame_index("chest").unwrap(),
    );
    relative_frame_jacobian(&model, &data, jet, chest, &mut jac).unwrap();
    assert_eq!(jac.amax(), 0.0);
    eprintln!("worst |J_rel − FD| = {worst:e}");
}

#[test]
fn com_and_com_offset_jacobians_match_finite_differences() {
    let model = reference_model();
    let mut data = Data::new(&model);
    let mut rng = rng(9);
    let jets = [
        "l_arm_jet_turbine",
        "r_arm_jet_turbine",
        "chest_l_jet_turbine",
        "chest_r_jet_turbine",
    ];
    let mut offset = DMatrix::zeros(3, model.nv);
    let mut worst: f64 = 0.0;
    for _ in 0..3 {
        let q = random_q(&model, &mut rng, 10.0);
        com_jacobian(&model, &mut data, q.as_slice()).unwrap();
        let jcom = data.com_jacobian.clone();
        let mut offsets: Vec<DMatrix<f64>> = Vec::new();
        for jet in jets {
            frame_com_offset_jacobian(&model, &data, model.frame_index(jet).unwrap(), &mut offset)
                .unwrap();
            offsets.push(offset.clone());
        }
        for k in 0..model.nv {
            let mut e = DVector::zeros(model.nv);
            e[k] = 1.0;
            let mut at = |t: f64| {
                let qt = integrate(&model, &q, &e, t);
                center_of_mass(&model, &mut data, qt.as_slice()).unwrap();
                let c = data.com;
                let d: Vec<Vector3<f64>> = jets
                    .iter()
                    .map(|j| {
                        frame_placement(&model, &data, model.frame_index(j).unwrap())
                            .unwrap()
                            .translation
                            - c
                    })
                    .collect();
                (c, d)
            };
            let ((cp, dp), (cm, dm)) = (at(H), at(-H));
            let err = (jcom.column(k) - (cp - cm) / (2.0 * H)).amax();
            worst = worst.max(err);
            assert!(err < TOL, "CoM Jacobian column {k}: {err:e}");
            for (j, jet) in jets.iter().enumerate() {
                let err = (offsets[j].column(k) - (dp[j] - dm[j]) / (2.0 * H)).amax();
                worst = worst.max(err);
                assert!(err < TOL, "{jet} − CoM Jacobian column {k}: {err:e}");
            }
        }
    }
    // The offset Jacobian refuses stale input instead of returning garbage.
    let q = random_q(&model, &mut rng, 1.0);
    forward_kinematics(&model, &mut data, q.as_slice(), None).unwrap();
    assert!(frame_com_offset_jacobian(&model, &data, 0, &mut offset).is_err());
    eprintln!("worst |J_com − FD|, |J_(p−c) − FD| = {worst:e}");
}
