//! The one-pass variants equal the separate algorithms they stand for bit for bit: the fused
//! centroidal calls, the selected Jacobian columns and the CoM alone (the MPC's measurement
//! relies on it, `server/flight/src/mpc/operating_point.rs`).

use crate::common;

use common::*;
use jc_dynamics::{
    Data, ReferenceFrame, center_of_mass, centroidal_matrix_and_com_jacobian, centroidal_momentum,
    centroidal_momentum_and_matrix, centroidal_momentum_matrix, com_jacobian,
    frame_com_offset_jacobian, frame_jacobian, frame_joint_columns, joint_axis_world,
    relative_frame_jacobian,
};
use nalgebra::{DMatrix, Vector3};

/// Bitwise equality of two float slices, naming the first entry that differs.
fn assert_bits(what: &str, a: &[f64], b: &[f64]) {
    assert_eq!(a.len(), b.len(), "{what}: lengths");
    for (k, (x, y)) in a.iter().zip(b).enumerate() {
        assert_eq!(x.to_bits(), y.to_bits(), "{what}[{k}]: {x} vs {y}");
    }
}

#[test]
fn fused_centroidal_calls_equal_the_separate_ones_bit_for_bit() {
    let model = reference_model();
    let (mut fused, mut apart) = (Data::new(&model), Data::new(&model));
    let mut rng = rng(11);
    for _ in 0..20 {
        let q = random_q(&model, &mut rng, 50.0);
        let v = random_vec(model.nv, &mut rng, 2.0);
        centroidal_momentum_and_matrix(&model, &mut fused, q.as_slice(), v.as_slice()).unwrap();
        centroidal_momentum(&model, &mut apart, q.as_slice(), v.as_slice()).unwrap();
        let (com, h, mass) = (apart.com, apart.centroidal_momentum, apart.mass_kg);
        centroidal_momentum_matrix(&model, &mut apart, q.as_slice()).unwrap();
        assert_bits("com", fused.com.as_slice(), com.as_slice());
        assert_bits(
            "momentum",
            fused.centroidal_momentum.as_slice(),
            h.as_slice(),
        );
        assert_bits("mass", &[fused.mass_kg], &[mass]);
        assert_bits(
            "centroidal matrix",
            fused.centroidal_matrix.as_slice(),
            apart.centroidal_matrix.as_slice(),
        );
        assert_bits(
            "locked inertia",
            fused.centroidal_inertia.as_slice(),
            apart.centroidal_inertia.as_slice(),
        );

        centroidal_matrix_and_com_jacobian(&model, &mut fused, q.as_slice()).unwrap();
        centroidal_momentum_matrix(&model, &mut apart, q.as_slice()).unwrap();
        com_jacobian(&model, &mut apart, q.as_slice()).unwrap();
        assert_bits(
            "com (Jacobian's)",
            fused.com.as_slice(),
            apart.com.as_slice(),
        );
        assert_bits("mass (Jacobian's)", &[fused.mass_kg], &[apart.mass_kg]);
        assert_bits(
            "com Jacobian",
            fused.com_jacobian.as_slice(),
            apart.com_jacobian.as_slice(),
        );
        assert_bits(
            "centroidal matrix (with the Jacobian)",
            fused.centroidal_matrix.as_slice(),
            apart.centroidal_matrix.as_slice(),
        );
        assert_bits(
            "locked inertia (with the Jacobian)",
            fused.centroidal_inertia.as_slice(),
            apart.centroidal_inertia.as_slice(),
        );
    }
}

#[test]
fn center_of_mass_equals_the_centroidal_momentums_com_bit_for_bit() {
    let model = reference_model();
    let mut data = Data::new(&model);
    let mut rng = rng(12);
    for _ in 0..50 {
        let q = random_q(&model, &mut rng, 500.0);
        let v = random_vec(model.nv, &mut rng, 2.0);
        centroidal_momentum(&model, &mut data, q.as_slice(), v.as_slice()).unwrap();
        let com = data.com;
        center_of_mass(&model, &mut data, q.as_slice()).unwrap();
        assert_bits("com", data.com.as_slice(), com.as_slice());
    }
}

#[test]
fn frame_joint_columns_equal_the_full_jacobians_entries_bit_for_bit() {
    let model = reference_model();
    let mut data = Data::new(&model);
    let mut rng = rng(13);
    let joints: Vec<usize> = (0..model.n_joints).collect();
    let mut rel = DMatrix::zeros(6, model.nv);
    let mut off = DMatrix::zeros(3, model.nv);
    let mut rel_cols = vec![Vector3::zeros(); joints.len()];
    let mut off_cols = vec![Vector3::zeros(); joints.len()];
    let mut moved_alone = [0usize; 2];
    for _ in 0..4 {
        let q = random_q(&model, &mut rng, 5.0);
        com_jacobian(&model, &mut data, q.as_slice()).unwrap();
        for frame in 0..model.frames.len() {
            // Reference frames on the base, on a leaf and in between.
            for reference in [0, frame / 2, model.frames.len() - 1] {
                relative_frame_jacobian(&model, &data, frame, reference, &mut rel).unwrap();
                frame_com_offset_jacobian(&model, &data, frame, &mut off).unwrap();
                frame_joint_columns(
                    &model,
                    &data,
                    frame,
                    reference,
                    &joints,
                    &mut rel_cols,
                    &mut off_cols,
                )
                .unwrap();
                for (k, (r, o)) in rel_cols.iter().zip(&off_cols).enumerate() {
                    let col = 6 + k;
                    let full_rel = [rel[(3, col)], rel[(4, col)], rel[(5, col)]];
                    let full_off = [off[(0, col)], off[(1, col)], off[(2, col)]];
                    assert_bits("relative angular column", r.as_slice(), &full_rel);
                    assert_bits("CoM-offset column", o.as_slice(), &full_off);
                    if full_rel.iter().any(|&x| x > 0.0) {
                        moved_alone[0] += 1;
                    }
                    if full_rel.iter().any(|&x| x < 0.0) {
                        moved_alone[1] += 1;
                    }
                }
            }
        }
    }
    // Both branches (the frame's, +, and the reference's, −) were exercised.
    assert!(moved_alone[0] > 0 && moved_alone[1] > 0, "{moved_alone:?}");
    // A column count that does not match the joints is an error, not a panic.
    assert!(
        frame_joint_columns(
            &model,
            &data,
            1,
            0,
            &joints,
            &mut rel_cols[..1],
            &mut off_cols
        )
        .is_err()
    );
}

#[test]
fn joint_axes_are_the_world_aligned_jacobians_angular_columns() {
    // Equal as numbers (the Jacobian's identity rotation may turn a −0 into +0): the columns a
    // sum over a frame's chain reads in place of the Jacobian.
    let model = reference_model();
    let mut data = Data::new(&model);
    let mut rng = rng(14);
    let mut jac = DMatrix::zeros(6, model.nv);
    let mut on_chains = 0;
    for _ in 0..4 {
        let q = random_q(&model, &mut rng, 5.0);
        com_jacobian(&model, &mut data, q.as_slice()).unwrap();
        for frame in 0..model.frames.len() {
            frame_jacobian(
                &model,
                &data,
                frame,
                ReferenceFrame::LocalWorldAligned,
                &mut jac,
            )
            .unwrap();
            let mut body = model.frames[frame].body;
            while body != 0 {
                let axis = joint_axis_world(&model, &data, body - 1).unwrap();
                for r in 0..3 {
                    assert_eq!(
                        axis[r],
                        jac[(3 + r, 6 + body - 1)],
                        "frame {frame} body {body}"
                    );
                }
                on_chains += 1;
                body = model.parent[body];
            }
        }
    }
    assert!(on_chains > 0);
    assert!(joint_axis_world(&model, &data, model.n_joints).is_err());
}
