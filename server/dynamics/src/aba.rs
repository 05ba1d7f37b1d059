//! Articulated-body algorithm: forward dynamics a = M(q)⁻¹ (τ − b(q, v) + Jᵀ f_ext), gravity
//! included, in O(n) with every quantity in one world-aligned frame at the base origin (no
//! per-joint 6 × 6 transforms).

use nalgebra::Vector3;

use crate::data::Data;
use crate::error::DynamicsError;
use crate::forces::ExternalForces;
use crate::kinematics::{update_bodies, update_velocities};
use crate::model::{JOINT_V_OFFSET, Model, check_len};
use crate::spatial::{
    SpatialInertia, angular, cross_force, cross_motion, force_to_world_axes, linear, spatial,
};

/// Generalised acceleration at `(q, v)` under the generalised forces `tau` (base part: wrench on
/// the base at its origin, base axes), gravity and `fext`, into `data.ddq`. Joint damping is not
/// applied (add −d·q̇ to `tau`).
pub fn aba(
    model: &Model,
    data: &mut Data,
    q: &[f64],
    v: &[f64],
    tau: &[f64],
    fext: Option<&ExternalForces>,
) -> Result<(), DynamicsError> {
    aba_with_armature(model, data, q, v, tau, fext, &[])
}

/// ABA for (M(q) + diag(armature)) a = τ − b(q, v) + Jᵀ f_ext, with one armature value per joint
/// (empty slice: none). The simulator uses it to integrate stiff joint servos implicitly: a
/// servo's `dt (kp dt + kv)` acts as added joint inertia.
pub fn aba_with_armature(
    model: &Model,
    data: &mut Data,
    q: &[f64],
    v: &[f64],
    tau: &[f64],
    fext: Option<&ExternalForces>,
    armature: &[f64],
) -> Result<(), DynamicsError> {
    check_len("tau", model.nv, tau.len())?;
    if !armature.is_empty() {
        check_len("armature", model.n_joints, armature.len())?;
    }
    update_bodies(model, data, q)?;
    update_velocities(model, data, v)?;
    let gravity = spatial(&model.gravity, &Vector3::zeros());
    let nb = model.n_bodies();
    for i in 0..nb {
        let b = &model.body_inertia[i];
        let placement = &data.body_placements[i];
        let inertia = SpatialInertia::of_body(
            b.mass_kg,
            &b.com_m,
            &b.inertia_kgm2,
            &placement.rotation,
            &data.rel_position[i],
        );
        let vi = data.velocity[i];
        let mut p = cross_force(&vi, &inertia.apply(&vi)) - inertia.apply(&gravity);
        if let Some(fext) = fext {
            p -= force_to_world_axes(
                &placement.rotation,
                &data.rel_position[i],
                &fext.wrenches()[i],
            );
        }
        data.bias[i] = p;
        data.articulated[i] = inertia.to_matrix();
        if i > 0 {
            let k = JOINT_V_OFFSET + i - 1;
            data.coriolis[i] =
                cross_motion(&data.velocity[model.parent[i]], &(data.subspace[i] * v[k]));
        }
    }
    for i in (1..nb).rev() {
        let s = data.subspace[i];
        let ia = data.articulated[i];
        let u = ia * s;
        let d = s.dot(&u) + armature.get(i - 1).copied().unwrap_or(0.0);
        if !d.is_finite() || d <= 0.0 {
            return Err(DynamicsError::Singular {
                body: model.body_names[i].clone(),
                value: d,
            });
        }
        let d_inv = 1.0 / d;
        let u_s = tau[JOINT_V_OFFSET + i - 1] - s.dot(&data.bias[i]);
        let ia_a = ia - (u * d_inv) * u.transpose();
        let pa = data.bias[i] + ia_a * data.coriolis[i] + u * (u_s * d_inv);
        let lambda = model.parent[i];
        data.articulated[lambda] += ia_a;
        data.bias[lambda] += pa;
        data.u_vec[i] = u;
        data.d_inv[i] = d_inv;
        data.u_scalar[i] = u_s;
    }
    let r0 = data.body_placements[0].rotation;
    let base_wrench = spatial(
        &(r0 * Vector3::new(tau[0], tau[1], tau[2])),
        &(r0 * Vector3::new(tau[3], tau[4], tau[5])),
    );
    let chol = data.articulated[0]
        .cholesky()
        .ok_or_else(|| DynamicsError::Singular {
            body: model.body_names[0].clone(),
            value: data.articulated[0].determinant(),
        })?;
    data.accel[0] = chol.solve(&(base_wrench - data.bias[0]));
    let (al, aa) = (
        r0.transpose() * linear(&data.accel[0]),
        r0.transpose() * angular(&data.accel[0]),
    );
    for k in 0..3 {
        data.ddq[k] = al[k];
        data.ddq[3 + k] = aa[k];
    }
    for i in 1..nb {
        let a_prev = data.accel[model.parent[i]] + data.coriolis[i];
        let qdd = (data.u_scalar[i] - data.u_vec[i].dot(&a_prev)) * data.d_inv[i];
        data.accel[i] = a_prev + data.subspace[i] * qdd;
        data.ddq[JOINT_V_OFFSET + i - 1] = qdd;
    }
    Ok(())
}
