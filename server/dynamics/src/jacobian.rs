//! Frame Jacobians, 6 × nv, rows `[linear; angular]`: J v is the frame velocity (linear = velocity
//! of the frame origin). Columns follow `v`: base columns are w.r.t. the base twist in base axes.
//! All read the kinematics of the last algorithm that took `q` (e.g. `forward_kinematics`).

use nalgebra::{DMatrix, Matrix3, Vector3, Vector6};

use crate::data::Data;
use crate::error::DynamicsError;
use crate::kinematics::{ReferenceFrame, check_frame, frame_rel};
use crate::model::{JOINT_V_OFFSET, Model};
use crate::spatial::{angular, linear};

/// Checks the shape of an output matrix.
pub(crate) fn check_shape(
    what: &'static str,
    m: &DMatrix<f64>,
    rows: usize,
    cols: usize,
) -> Result<(), DynamicsError> {
    if m.nrows() == rows && m.ncols() == cols {
        Ok(())
    } else {
        Err(DynamicsError::Shape {
            what,
            rows: m.nrows(),
            cols: m.ncols(),
            expected_rows: rows,
            expected_cols: cols,
        })
    }
}

/// Writes one column `[lin; ang]` rotated by `rot_t` (world → output axes) and scaled by `sign`.
#[inline]
fn put(
    out: &mut DMatrix<f64>,
    col: usize,
    rot_t: &Matrix3<f64>,
    lin: &Vector3<f64>,
    ang: &Vector3<f64>,
    sign: f64,
) {
    let l = rot_t * lin * sign;
    let a = rot_t * ang * sign;
    for k in 0..3 {
        out[(k, col)] = l[k];
        out[(k + 3, col)] = a[k];
    }
}

/// Joint column of body `i` as the velocity of the point at `r` (relative to the base origin), world axes.
#[inline]
fn joint_column(s: &Vector6<f64>, r: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let a = angular(s);
    (linear(s) + a.cross(r), a)
}

/// Jacobian of a frame in `reference` axes at its origin (`Local`: J v = frame velocity in frame
/// axes; `LocalWorldAligned`: in world axes). `out` must be 6 × nv; it is fully overwritten.
pub fn frame_jacobian(
    model: &Model,
    data: &Data,
    frame: usize,
    reference: ReferenceFrame,
    out: &mut DMatrix<f64>,
) -> Result<(), DynamicsError> {
    check_frame(model, frame)?;
    check_shape("frame Jacobian", out, 6, model.nv)?;
    out.fill(0.0);
    let (rot, r) = frame_rel(model, data, frame);
    let rot_t = match reference {
        ReferenceFrame::Local => rot.transpose(),
        ReferenceFrame::LocalWorldAligned => Matrix3::identity(),
    };
    let r0 = data.body_placements[0].rotation;
    for k in 0..3 {
        let e = r0.column(k).into_owned();
        put(out, k, &rot_t, &e, &Vector3::zeros(), 1.0);
        put(out, 3 + k, &rot_t, &e.cross(&r), &e, 1.0);
    }
    let mut i = model.frames[frame].body;
    while i != 0 {
        let (l, a) = joint_column(&data.subspace[i], &r);
        put(out, JOINT_V_OFFSET + i - 1, &rot_t, &l, &a, 1.0);
        i = model.parent[i];
    }
    Ok(())
}

/// Jacobian of the motion of `frame` relative to `reference_frame`, expressed in
/// `reference_frame`'s axes: rows 0..3 = d/dt of Rᵣᵀ(p_f − p_r) (the origin velocity seen from the
/// reference frame), rows 3..6 = Rᵣᵀ(ω_f − ω_r). `out` must be 6 × nv. The base columns are zero
/// (moving the base moves both frames rigidly), and so are the columns of joints both frames share.
pub fn relative_frame_jacobian(
    model: &Model,
    data: &Data,
    frame: usize,
    reference_frame: usize,
    out: &mut DMatrix<f64>,
) -> Result<(), DynamicsError> {
    check_frame(model, frame)?;
    check_frame(model, reference_frame)?;
    check_shape("relative frame Jacobian", out, 6, model.nv)?;
    out.fill(0.0);
    let (_, r) = frame_rel(model, data, frame);
    let (ref_rot, _) = frame_rel(model, data, reference_frame);
    let rot_t = ref_rot.transpose();
    // A joint on the frame's branch only moves the frame (+); one on the reference's branch only
    // moves the reference, seen from which the frame moves with the opposite velocity (−).
    let (fb, rb) = (model.frames[frame].body, model.frames[reference_frame].body);
    for (start, other, sign) in [(fb, rb, 1.0), (rb, fb, -1.0)] {
        let mut i = start;
        while i != 0 {
            if !supports(model, other, i) {
                let (l, a) = joint_column(&data.subspace[i], &r);
                put(out, JOINT_V_OFFSET + i - 1, &rot_t, &l, &a, sign);
            }
            i = model.parent[i];
        }
    }
    Ok(())
}

/// Jacobian of the vector from the CoM to a frame's origin, world axes: d(p_f − c)/dt = J v,
/// 3 × nv (`out`). Needs `com_jacobian` at the current configuration.
pub fn frame_com_offset_jacobian(
    model: &Model,
    data: &Data,
    frame: usize,
    out: &mut DMatrix<f64>,
) -> Result<(), DynamicsError> {
    check_frame(model, frame)?;
    check_shape("frame-CoM offset Jacobian", out, 3, model.nv)?;
    if !data.com_jacobian_current {
        return Err(DynamicsError::Stale {
            what: "CoM Jacobian",
            call: "com_jacobian",
        });
    }
    out.copy_from(&data.com_jacobian);
    out.neg_mut();
    let (_, r) = frame_rel(model, data, frame);
    let r0 = data.body_placements[0].rotation;
    for k in 0..3 {
        let e = r0.column(k).into_owned();
        let ang = e.cross(&r);
        for row in 0..3 {
            out[(row, k)] += e[row];
            out[(row, 3 + k)] += ang[row];
        }
    }
    let mut i = model.frames[frame].body;
    while i != 0 {
        let (l, _) = joint_column(&data.subspace[i], &r);
        for row in 0..3 {
            out[(row, JOINT_V_OFFSET + i - 1)] += l[row];
        }
        i = model.parent[i];
    }
    Ok(())
}

/// The angular rows of [`relative_frame_jacobian`] and the columns of
/// [`frame_com_offset_jacobian`] for the joints `joints` only (joint indices, so column
/// `JOINT_V_OFFSET + k` of each), bit for bit the entries those functions write: what a caller
/// that needs a few joint columns reads without filling two matrices of nv columns.
/// `rel_angular` and `com_offset` must hold one vector per joint. Needs `com_jacobian` at the
/// current configuration.
pub fn frame_joint_columns(
    model: &Model,
    data: &Data,
    frame: usize,
    reference_frame: usize,
    joints: &[usize],
    rel_angular: &mut [Vector3<f64>],
    com_offset: &mut [Vector3<f64>],
) -> Result<(), DynamicsError> {
    check_frame(model, frame)?;
    check_frame(model, reference_frame)?;
    if !data.com_jacobian_current {
        return Err(DynamicsError::Stale {
            what: "CoM Jacobian",
            call: "com_jacobian",
        });
    }
    if rel_angular.len() != joints.len() || com_offset.len() != joints.len() {
        return Err(DynamicsError::Shape {
            what: "frame joint columns",
            rows: rel_angular.len().min(com_offset.len()),
            cols: 1,
            expected_rows: joints.len(),
            expected_cols: 1,
        });
    }
    let (_, r) = frame_rel(model, data, frame);
    let (ref_rot, _) = frame_rel(model, data, reference_frame);
    let rot_t = ref_rot.transpose();
    let (fb, rb) = (model.frames[frame].body, model.frames[reference_frame].body);
    for ((&k, ang), off) in joints.iter().zip(rel_angular).zip(com_offset) {
        if k >= model.n_joints {
            return Err(DynamicsError::Index {
                kind: "joint",
                index: k,
                count: model.n_joints,
            });
        }
        let i = k + 1;
        let col = JOINT_V_OFFSET + k;
        let (on_frame, on_reference) = (supports(model, fb, i), supports(model, rb, i));
        let (l, a) = joint_column(&data.subspace[i], &r);
        // As `put` scales them: the sign of the branch the joint moves alone.
        *ang = match (on_frame, on_reference) {
            (true, false) => rot_t * a * 1.0,
            (false, true) => rot_t * a * -1.0,
            _ => Vector3::zeros(),
        };
        let j = &data.com_jacobian;
        let neg = Vector3::new(-j[(0, col)], -j[(1, col)], -j[(2, col)]);
        *off = if on_frame {
            Vector3::new(neg[0] + l[0], neg[1] + l[1], neg[2] + l[2])
        } else {
            neg
        };
    }
    Ok(())
}

/// Whether joint body `joint` lies on the path from `body` to the root (moves `body`).
#[inline]
fn supports(model: &Model, mut body: usize, joint: usize) -> bool {
    while body > joint {
        body = model.parent[body];
    }
    body == joint
}
