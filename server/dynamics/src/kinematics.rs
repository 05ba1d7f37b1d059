//! Forward kinematics: body placements, joint motion subspaces and body velocities, plus frame
//! placements and velocities derived from them.

use nalgebra::{Vector3, Vector6};

use crate::data::Data;
use crate::error::DynamicsError;
use crate::model::{JOINT_Q_OFFSET, JOINT_V_OFFSET, Model, base_quaternion, check_len};
use crate::spatial::{Se3, SpatialInertia, angular, axis_rotation, linear, spatial};

/// Axes and reference point of a frame velocity, Jacobian or wrench (Pinocchio's names).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReferenceFrame {
    /// At the frame origin, in the frame's own axes.
    Local,
    /// At the frame origin, in world axes.
    LocalWorldAligned,
}

/// Placements (`data.body_placements`) and motion subspaces of every body at `q`.
pub(crate) fn update_bodies(
    model: &Model,
    data: &mut Data,
    q: &[f64],
) -> Result<(), DynamicsError> {
    check_len("q", model.nq, q.len())?;
    let r0 = *base_quaternion(q)?.to_rotation_matrix().matrix();
    let p0 = Vector3::new(q[0], q[1], q[2]);
    data.base_position = p0;
    data.body_placements[0] = Se3 {
        rotation: r0,
        translation: p0,
    };
    data.rel_position[0] = Vector3::zeros();
    for i in 1..model.n_bodies() {
        let lambda = model.parent[i];
        let jp = &model.joint_placement[i];
        let axis = &model.joint_axis[i];
        let parent_rot = data.body_placements[lambda].rotation;
        let joint_rot = parent_rot * jp.rotation;
        let rot = joint_rot * axis_rotation(axis, q[JOINT_Q_OFFSET + i - 1]);
        let r = data.rel_position[lambda] + parent_rot * jp.translation;
        // The axis is invariant under its own rotation, so the joint frame gives it directly.
        let a = joint_rot * axis;
        data.rel_position[i] = r;
        data.body_placements[i] = Se3 {
            rotation: rot,
            translation: p0 + r,
        };
        data.subspace[i] = spatial(&r.cross(&a), &a);
    }
    data.velocities_current = false;
    data.com_jacobian_current = false;
    Ok(())
}

/// Spatial velocities of every body (in G) for the placements already computed.
pub(crate) fn update_velocities(
    model: &Model,
    data: &mut Data,
    v: &[f64],
) -> Result<(), DynamicsError> {
    check_len("v", model.nv, v.len())?;
    let r0 = data.body_placements[0].rotation;
    data.velocity[0] = spatial(
        &(r0 * Vector3::new(v[0], v[1], v[2])),
        &(r0 * Vector3::new(v[3], v[4], v[5])),
    );
    for i in 1..model.n_bodies() {
        data.velocity[i] =
            data.velocity[model.parent[i]] + data.subspace[i] * v[JOINT_V_OFFSET + i - 1];
    }
    data.velocities_current = true;
    Ok(())
}

/// Spatial inertia of every body about the base origin, world axes, into `data.inertia`.
pub(crate) fn update_inertias(model: &Model, data: &mut Data) {
    for i in 0..model.n_bodies() {
        let b = &model.body_inertia[i];
        data.inertia[i] = SpatialInertia::of_body(
            b.mass_kg,
            &b.com_m,
            &b.inertia_kgm2,
            &data.body_placements[i].rotation,
            &data.rel_position[i],
        );
    }
}

/// Forward kinematics at `q` (and body velocities when `v` is given): fills
/// `data.body_placements`; frames are then read with `frame_placement` / `frame_velocity`.
pub fn forward_kinematics(
    model: &Model,
    data: &mut Data,
    q: &[f64],
    v: Option<&[f64]>,
) -> Result<(), DynamicsError> {
    update_bodies(model, data, q)?;
    if let Some(v) = v {
        update_velocities(model, data, v)?;
    }
    Ok(())
}

/// Checks a frame index.
pub(crate) fn check_frame(model: &Model, frame: usize) -> Result<(), DynamicsError> {
    if frame < model.frames.len() {
        Ok(())
    } else {
        Err(DynamicsError::Index {
            kind: "frame",
            index: frame,
            count: model.frames.len(),
        })
    }
}

/// Rotation (world) and origin relative to the base origin (world axes) of a frame.
#[inline]
pub(crate) fn frame_rel(
    model: &Model,
    data: &Data,
    frame: usize,
) -> (nalgebra::Matrix3<f64>, Vector3<f64>) {
    let f = &model.frames[frame];
    let body_rot = data.body_placements[f.body].rotation;
    (
        body_rot * f.placement.rotation,
        data.rel_position[f.body] + body_rot * f.placement.translation,
    )
}

/// World placement of a frame at the configuration of the last kinematics update.
pub fn frame_placement(model: &Model, data: &Data, frame: usize) -> Result<Se3, DynamicsError> {
    check_frame(model, frame)?;
    let (rot, r) = frame_rel(model, data, frame);
    Ok(Se3 {
        rotation: rot,
        translation: data.base_position + r,
    })
}

/// Velocity `[linear; angular]` of a frame (linear = velocity of its origin) in the axes of
/// `reference`; needs the velocities of the last `forward_kinematics(q, Some(v))`, `rnea` or `aba`.
pub fn frame_velocity(
    model: &Model,
    data: &Data,
    frame: usize,
    reference: ReferenceFrame,
) -> Result<Vector6<f64>, DynamicsError> {
    check_frame(model, frame)?;
    if !data.velocities_current {
        return Err(DynamicsError::Stale {
            what: "body velocities",
            call: "forward_kinematics with v (or rnea/aba)",
        });
    }
    let (rot, r) = frame_rel(model, data, frame);
    let vb = &data.velocity[model.frames[frame].body];
    let w = angular(vb);
    let lin = linear(vb) + w.cross(&r);
    Ok(match reference {
        ReferenceFrame::LocalWorldAligned => spatial(&lin, &w),
        ReferenceFrame::Local => spatial(&(rot.transpose() * lin), &(rot.transpose() * w)),
    })
}

/// World axis of joint `joint`'s rotation at the configuration of the last kinematics update:
/// the angular part of its motion subspace, which is the angular column of every Jacobian in
/// world axes ([`ReferenceFrame::LocalWorldAligned`]) of a frame the joint moves.
pub fn joint_axis_world(
    model: &Model,
    data: &Data,
    joint: usize,
) -> Result<Vector3<f64>, DynamicsError> {
    if joint >= model.n_joints {
        return Err(DynamicsError::Index {
            kind: "joint",
            index: joint,
            count: model.n_joints,
        });
    }
    Ok(angular(&data.subspace[joint + 1]))
}
