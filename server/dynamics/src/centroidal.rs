//! Centroidal quantities about the CoM in world axes: the centroidal momentum matrix A_G
//! (h_G = A_G v), the momentum h_G itself and the composite (locked) rotational inertia.

use nalgebra::{Vector3, Vector6};

use crate::com::com_jacobian_from_kinematics;
use crate::data::Data;
use crate::error::DynamicsError;
use crate::kinematics::{update_bodies, update_inertias, update_velocities};
use crate::model::{JOINT_V_OFFSET, Model};
use crate::spatial::{SpatialInertia, angular, linear, spatial};

/// Moves a momentum from the base origin to the CoM (`rc` = CoM relative to the base origin).
#[inline]
fn to_com(h: &Vector6<f64>, rc: &Vector3<f64>) -> Vector6<f64> {
    let l = linear(h);
    spatial(&l, &(angular(h) - rc.cross(&l)))
}

/// A_G at `q` into `data.centroidal_matrix` (6 × nv, `[linear; angular]` rows about the CoM, world
/// axes), with `data.com` and the locked inertia `data.centroidal_inertia`.
pub fn centroidal_momentum_matrix(
    model: &Model,
    data: &mut Data,
    q: &[f64],
) -> Result<(), DynamicsError> {
    update_bodies(model, data, q)?;
    update_inertias(model, data);
    composite_matrix(model, data);
    data.com = data.base_position + data.inertia[0].com();
    Ok(())
}

/// A_G and the locked inertia from the body inertias in `data.inertia` (current at the
/// kinematics), which it turns into composite inertias; sets `data.mass_kg` to their sum.
fn composite_matrix(model: &Model, data: &mut Data) {
    // Composite inertias, children before parents.
    for i in (1..model.n_bodies()).rev() {
        let child = data.inertia[i];
        data.inertia[model.parent[i]].add(&child);
    }
    let total: SpatialInertia = data.inertia[0];
    let rc = total.com();
    data.mass_kg = total.mass;
    data.centroidal_inertia = total.rotational_about_com();
    let r0 = data.body_placements[0].rotation;
    for k in 0..6 {
        let e = r0.column(k % 3).into_owned();
        let s = if k < 3 {
            spatial(&e, &Vector3::zeros())
        } else {
            spatial(&Vector3::zeros(), &e)
        };
        let h = to_com(&total.apply(&s), &rc);
        data.centroidal_matrix.column_mut(k).copy_from(&h);
    }
    for i in 1..model.n_bodies() {
        let h = to_com(&data.inertia[i].apply(&data.subspace[i]), &rc);
        data.centroidal_matrix
            .column_mut(JOINT_V_OFFSET + i - 1)
            .copy_from(&h);
    }
}

/// [`centroidal_momentum`] and [`centroidal_momentum_matrix`] at one `(q, v)` from one pass of
/// the kinematics and the body inertias: `data.com`, `data.mass_kg` and
/// `data.centroidal_momentum` as `centroidal_momentum` leaves them, `data.centroidal_matrix`
/// and `data.centroidal_inertia` as `centroidal_momentum_matrix` does (bit for bit: the same
/// operations on the same inputs); also leaves the body velocities current.
pub fn centroidal_momentum_and_matrix(
    model: &Model,
    data: &mut Data,
    q: &[f64],
    v: &[f64],
) -> Result<(), DynamicsError> {
    centroidal_momentum(model, data, q, v)?;
    composite_matrix(model, data);
    data.mass_kg = model.total_mass_kg;
    Ok(())
}

/// [`centroidal_momentum_matrix`] then [`com_jacobian`](crate::com::com_jacobian) at one `q`
/// from one pass of the kinematics: `data` ends as after the two calls in that order, bit for bit
/// (`data.com` and `data.mass_kg` are then the CoM Jacobian's).
pub fn centroidal_matrix_and_com_jacobian(
    model: &Model,
    data: &mut Data,
    q: &[f64],
) -> Result<(), DynamicsError> {
    centroidal_momentum_matrix(model, data, q)?;
    com_jacobian_from_kinematics(model, data);
    Ok(())
}

/// h_G at `(q, v)` into `data.centroidal_momentum` (about the CoM, world axes), with `data.com`;
/// also leaves the body velocities current.
pub fn centroidal_momentum(
    model: &Model,
    data: &mut Data,
    q: &[f64],
    v: &[f64],
) -> Result<(), DynamicsError> {
    update_bodies(model, data, q)?;
    update_velocities(model, data, v)?;
    update_inertias(model, data);
    let mut h = Vector6::zeros();
    let mut moment = Vector3::zeros();
    for i in 0..model.n_bodies() {
        h += data.inertia[i].apply(&data.velocity[i]);
        moment += data.inertia[i].first_moment;
    }
    let rc = moment / model.total_mass_kg;
    data.mass_kg = model.total_mass_kg;
    data.com = data.base_position + rc;
    data.centroidal_momentum = to_com(&h, &rc);
    Ok(())
}
