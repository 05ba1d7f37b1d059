//! Recursive Newton–Euler: inverse dynamics τ = M(q) a + b(q, v) − Jᵀ f_ext, gravity included.

use nalgebra::Vector3;

use crate::data::Data;
use crate::error::DynamicsError;
use crate::forces::ExternalForces;
use crate::kinematics::{update_bodies, update_inertias, update_velocities};
use crate::model::{JOINT_V_OFFSET, Model, check_len};
use crate::spatial::{angular, cross_force, cross_motion, force_to_world_axes, linear, spatial};

/// Generalised forces that produce acceleration `a` at `(q, v)` under gravity and `fext`, into
/// `data.tau` (base part: wrench on the base at its origin, base axes). Joint damping is not applied.
pub fn rnea(
    model: &Model,
    data: &mut Data,
    q: &[f64],
    v: &[f64],
    a: &[f64],
    fext: Option<&ExternalForces>,
) -> Result<(), DynamicsError> {
    check_len("a", model.nv, a.len())?;
    update_bodies(model, data, q)?;
    update_velocities(model, data, v)?;
    update_inertias(model, data);
    let gravity = spatial(&model.gravity, &Vector3::zeros());
    let r0 = data.body_placements[0].rotation;
    data.accel[0] = spatial(
        &(r0 * Vector3::new(a[0], a[1], a[2])),
        &(r0 * Vector3::new(a[3], a[4], a[5])),
    );
    for i in 0..model.n_bodies() {
        if i > 0 {
            let lambda = model.parent[i];
            let k = JOINT_V_OFFSET + i - 1;
            let s = data.subspace[i];
            data.accel[i] =
                data.accel[lambda] + s * a[k] + cross_motion(&data.velocity[lambda], &(s * v[k]));
        }
        let inertia = &data.inertia[i];
        let vi = data.velocity[i];
        let mut f =
            inertia.apply(&(data.accel[i] - gravity)) + cross_force(&vi, &inertia.apply(&vi));
        if let Some(fext) = fext {
            let placement = &data.body_placements[i];
            f -= force_to_world_axes(
                &placement.rotation,
                &data.rel_position[i],
                &fext.wrenches()[i],
            );
        }
        data.force[i] = f;
    }
    for i in (1..model.n_bodies()).rev() {
        let f = data.force[i];
        data.tau[JOINT_V_OFFSET + i - 1] = data.subspace[i].dot(&f);
        data.force[model.parent[i]] += f;
    }
    let f0 = data.force[0];
    let (fl, fa) = (r0.transpose() * linear(&f0), r0.transpose() * angular(&f0));
    for k in 0..3 {
        data.tau[k] = fl[k];
        data.tau[3 + k] = fa[k];
    }
    Ok(())
}
