//! Composite-rigid-body algorithm: the joint-space inertia matrix M(q).

use nalgebra::Vector3;

use crate::data::Data;
use crate::error::DynamicsError;
use crate::kinematics::{update_bodies, update_inertias};
use crate::model::{JOINT_V_OFFSET, Model};
use crate::spatial::{angular, linear, spatial};

/// M(q) into `data.mass_matrix` (nv × nv, both triangles filled); kinetic energy ½ vᵀ M v.
pub fn crba(model: &Model, data: &mut Data, q: &[f64]) -> Result<(), DynamicsError> {
    update_bodies(model, data, q)?;
    update_inertias(model, data);
    for i in (1..model.n_bodies()).rev() {
        let child = data.inertia[i];
        data.inertia[model.parent[i]].add(&child);
    }
    let r0t = data.body_placements[0].rotation.transpose();
    let m = &mut data.mass_matrix;
    m.fill(0.0);
    for i in 1..model.n_bodies() {
        let col = JOINT_V_OFFSET + i - 1;
        // With every quantity in one frame, the composite force of joint i needs no transport.
        let f = data.inertia[i].apply(&data.subspace[i]);
        m[(col, col)] = data.subspace[i].dot(&f);
        let mut k = model.parent[i];
        while k != 0 {
            let row = JOINT_V_OFFSET + k - 1;
            let x = data.subspace[k].dot(&f);
            m[(row, col)] = x;
            m[(col, row)] = x;
            k = model.parent[k];
        }
        let (fl, fa) = (r0t * linear(&f), r0t * angular(&f));
        for r in 0..3 {
            m[(r, col)] = fl[r];
            m[(col, r)] = fl[r];
            m[(3 + r, col)] = fa[r];
            m[(col, 3 + r)] = fa[r];
        }
    }
    let r0 = r0t.transpose();
    for k in 0..6 {
        let e = r0.column(k % 3).into_owned();
        let s = if k < 3 {
            spatial(&e, &Vector3::zeros())
        } else {
            spatial(&Vector3::zeros(), &e)
        };
        let f = data.inertia[0].apply(&s);
        let (fl, fa) = (r0t * linear(&f), r0t * angular(&f));
        // Upper triangle only, mirrored below: M is exactly symmetric.
        for r in 0..=k {
            let x = if r < 3 { fl[r] } else { fa[r - 3] };
            m[(r, k)] = x;
            m[(k, r)] = x;
        }
    }
    Ok(())
}
