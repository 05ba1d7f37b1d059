//! Centre of mass and its Jacobian.

use nalgebra::Vector3;

use crate::data::Data;
use crate::error::DynamicsError;
use crate::kinematics::update_bodies;
use crate::model::{JOINT_V_OFFSET, Model};
use crate::spatial::{angular, linear};

/// Subtree masses and first moments (about the base origin, world axes) for the current placements.
fn subtree_moments(model: &Model, data: &mut Data) {
    for i in 0..model.n_bodies() {
        let b = &model.body_inertia[i];
        let placement = &data.body_placements[i];
        data.subtree_mass[i] = b.mass_kg;
        data.subtree_moment[i] = (data.rel_position[i] + placement.rotation * b.com_m) * b.mass_kg;
    }
    for i in (1..model.n_bodies()).rev() {
        let lambda = model.parent[i];
        data.subtree_mass[lambda] += data.subtree_mass[i];
        let m = data.subtree_moment[i];
        data.subtree_moment[lambda] += m;
    }
}

/// Centre of mass at `q` into `data.com` (world), also updating the body placements.
pub fn center_of_mass(model: &Model, data: &mut Data, q: &[f64]) -> Result<(), DynamicsError> {
    update_bodies(model, data, q)?;
    let mut moment = Vector3::zeros();
    for i in 0..model.n_bodies() {
        let b = &model.body_inertia[i];
        moment += (data.rel_position[i] + data.body_placements[i].rotation * b.com_m) * b.mass_kg;
    }
    data.mass_kg = model.total_mass_kg;
    data.com = data.base_position + moment / model.total_mass_kg;
    Ok(())
}

/// CoM and CoM Jacobian at `q` (`data.com`, `data.com_jacobian`, 3 × nv, world axes: ċ = J v).
pub fn com_jacobian(model: &Model, data: &mut Data, q: &[f64]) -> Result<(), DynamicsError> {
    update_bodies(model, data, q)?;
    com_jacobian_from_kinematics(model, data);
    Ok(())
}

/// [`com_jacobian`] for the body placements already in `data`.
pub(crate) fn com_jacobian_from_kinematics(model: &Model, data: &mut Data) {
    subtree_moments(model, data);
    let m = model.total_mass_kg;
    let rc = data.subtree_moment[0] / m;
    data.mass_kg = m;
    data.com = data.base_position + rc;
    let r0 = data.body_placements[0].rotation;
    let j = &mut data.com_jacobian;
    for k in 0..3 {
        let e = r0.column(k).into_owned();
        let ang = e.cross(&rc);
        for row in 0..3 {
            j[(row, k)] = e[row];
            j[(row, 3 + k)] = ang[row];
        }
    }
    for i in 1..model.n_bodies() {
        let s = &data.subspace[i];
        // Σ over the subtree of m_b (s_lin + s_ang × c_b) / m.
        let col =
            (linear(s) * data.subtree_mass[i] + angular(s).cross(&data.subtree_moment[i])) / m;
        for row in 0..3 {
            j[(row, JOINT_V_OFFSET + i - 1)] = col[row];
        }
    }
    data.com_jacobian_current = true;
}
