//! The MPC's prediction model: the 27-state momentum dynamics linearised at the measured state
//! (`docs/flight.md`, "The MPC"), continuous time, frozen over the horizon, plus the first-order
//! effect of the attitude on gravity and momentum directions that the lab's model omits.

use crate::jets::JetLinearisation;
use crate::sizes::{NS, NV, NX};
use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

jc_model::named_enum! {
    /// Which prediction model the MPC uses.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
    pub enum MpcModel("MPC model") {
        /// The project's: linearised on the rigid robot at its commanded posture turned to the
        /// measured locked-body attitude, with the first-order attitude terms in gravity and
        /// momentum direction (docs/flight.md, "Flight model choices").
        #[default]
        Attitude = "attitude",
        /// The lab's: chest rotation frozen over the horizon (no attitude terms), linearised at the
        /// chest's measured pose and angular rate on the measured configuration.
        Lab = "lab",
    }
}

/// Offsets of the state blocks.
pub mod idx {
    pub const COM: usize = 0;
    pub const LIN_MOM: usize = 3;
    pub const RPY: usize = 6;
    pub const ANG_MOM: usize = 9;
    pub const THRUST: usize = 12;
    pub const THRUST_RATE: usize = 16;
    pub const COM_ERR: usize = 20;
    pub const RPY_ERR: usize = 23;
    pub const ALPHA_G: usize = 26;
}

pub type StateMatrix = SMatrix<f64, NX, NX>;
pub type JointInputMatrix = SMatrix<f64, NX, NS>;
pub type ThrottleInputMatrix = SMatrix<f64, NX, NV>;
pub type StateVector = SVector<f64, NX>;

/// Everything the prediction model needs from the measured robot state (chest = body frame B).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OperatingPoint {
    pub mass_kg: f64,
    /// World-from-chest rotation R.
    pub rotation: Matrix3<f64>,
    /// Chest angular velocity in chest axes.
    pub omega_body: Vector3<f64>,
    /// Locked inertia about the CoM in chest axes.
    pub inertia_body: Matrix3<f64>,
    /// Current (wrapped) chest roll, pitch, yaw.
    pub rpy: Vector3<f64>,
    /// Thrust map A_B: per jet [a_i ; r_i × a_i] in chest axes (rows: force 0..3, torque 3..6).
    pub thrust_map: SMatrix<f64, 6, NV>,
    /// Λ = ∂(A_B(s) T₀)/∂s over the 8 arm joints (rows: force, torque).
    pub joint_map: SMatrix<f64, 6, NS>,
    pub jets: [JetLinearisation; NV],
    /// World gravity vector.
    pub gravity: Vector3<f64>,
}

/// Continuous-time x' = A x + B_s Δs + B_v v + c.
#[derive(Debug, Clone, PartialEq)]
pub struct ContinuousModel {
    pub a: StateMatrix,
    pub b_joint: JointInputMatrix,
    pub b_throttle: ThrottleInputMatrix,
    pub c: StateVector,
}

impl ContinuousModel {
    /// An all-zero model (preallocated, filled by `linearise`).
    pub fn zeros() -> Self {
        Self {
            a: StateMatrix::zeros(),
            b_joint: JointInputMatrix::zeros(),
            b_throttle: ThrottleInputMatrix::zeros(),
            c: StateVector::zeros(),
        }
    }
}

/// W⁻¹(φ): body angular velocity → rpy rates for R = Rz(yaw) Ry(pitch) Rx(roll).
pub fn rpy_rate_from_body_rate(rpy: &Vector3<f64>) -> Matrix3<f64> {
    let (sr, cr) = rpy.x.sin_cos();
    let (sp, cp) = rpy.y.sin_cos();
    let tp = sp / cp;
    Matrix3::new(1.0, sr * tp, cr * tp, 0.0, cr, -sr, 0.0, sr / cp, cr / cp)
}

/// W(φ): rpy rates → body angular velocity for R = Rz(yaw) Ry(pitch) Rx(roll).
pub fn body_rate_from_rpy_rate(rpy: &Vector3<f64>) -> Matrix3<f64> {
    let (sr, cr) = rpy.x.sin_cos();
    let (sp, cp) = rpy.y.sin_cos();
    Matrix3::new(1.0, 0.0, -sp, 0.0, cr, sr * cp, 0.0, -sr, cr * cp)
}

/// Fills `out` with the model linearised at `op` and the initial state `x0` (its rpy, linear
/// momentum and α_g are the expansion point of the attitude terms), for CoM reference
/// `com_ref_now` and rpy reference `rpy_ref` (what the integral states accumulate against).
pub fn linearise(
    op: &OperatingPoint,
    x0: &StateVector,
    com_ref_now: &Vector3<f64>,
    rpy_ref: &Vector3<f64>,
    out: &mut ContinuousModel,
) {
    linearise_as(MpcModel::Attitude, op, x0, com_ref_now, rpy_ref, out);
}

/// [`linearise`] for a chosen prediction model: [`MpcModel::Lab`] leaves the attitude terms out
/// (R frozen over the horizon, as the lab's model).
pub fn linearise_as(
    kind: MpcModel,
    op: &OperatingPoint,
    x0: &StateVector,
    com_ref_now: &Vector3<f64>,
    rpy_ref: &Vector3<f64>,
    out: &mut ContinuousModel,
) {
    use idx::*;
    out.a.fill(0.0);
    out.b_joint.fill(0.0);
    out.b_throttle.fill(0.0);
    out.c.fill(0.0);
    let m = op.mass_kg;
    let s_omega = jc_dynamics::spatial::skew(&op.omega_body);
    // ṗ = R l / m
    out.a
        .fixed_view_mut::<3, 3>(COM, LIN_MOM)
        .copy_from(&(op.rotation / m));
    // l̇ = −S(ω) l + A_lin T + Λ_lin Δs + α_g m Rᵀ g
    out.a
        .fixed_view_mut::<3, 3>(LIN_MOM, LIN_MOM)
        .copy_from(&(-s_omega));
    out.a
        .fixed_view_mut::<3, 4>(LIN_MOM, THRUST)
        .copy_from(&op.thrust_map.fixed_view::<3, 4>(0, 0));
    out.a
        .fixed_view_mut::<3, 1>(LIN_MOM, ALPHA_G)
        .copy_from(&(op.rotation.transpose() * op.gravity * m));
    // φ̇ = W⁻¹ I⁻¹ k (joint-motion term dropped, as the lab)
    let inertia_inv = op.inertia_body.try_inverse().unwrap_or_else(Matrix3::zeros);
    out.a
        .fixed_view_mut::<3, 3>(RPY, ANG_MOM)
        .copy_from(&(rpy_rate_from_body_rate(&op.rpy) * inertia_inv));
    // k̇ = −S(ω) k + A_ang T + Λ_ang Δs
    out.a
        .fixed_view_mut::<3, 3>(ANG_MOM, ANG_MOM)
        .copy_from(&(-s_omega));
    out.a
        .fixed_view_mut::<3, 4>(ANG_MOM, THRUST)
        .copy_from(&op.thrust_map.fixed_view::<3, 4>(3, 0));
    out.b_joint
        .fixed_view_mut::<6, 8>(LIN_MOM, 0)
        .rows_mut(0, 3)
        .copy_from(&op.joint_map.fixed_view::<3, 8>(0, 0));
    out.b_joint
        .fixed_view_mut::<3, 8>(ANG_MOM, 0)
        .copy_from(&op.joint_map.fixed_view::<3, 8>(3, 0));
    // First-order effect of the attitude on translation, which the lab's model leaves out by
    // freezing R over the horizon. Turning the body by δθ = W δφ (body axes) turns gravity in body
    // axes by S(Rᵀg) W δφ and the world direction of the momentum by −R S(l) W δφ. Without it the
    // MPC believes a tilt costs nothing but W_φ, trades attitude for height, and the tilted
    // ≈ 650 N of thrust (≈ 11 N per degree) then drives the slow x–z oscillation that the lab's
    // weights cannot damp on this plant. Expanded about x0, so the affine term cancels it there.
    if kind == MpcModel::Attitude {
        let rpy0 = Vector3::from(x0.fixed_rows::<3>(RPY));
        let l0 = Vector3::from(x0.fixed_rows::<3>(LIN_MOM));
        // φ is the locked body's attitude, R the chest's: rpy rates → locked-body rates (W) → chest
        // axes (Cᵀ, C = R_lockedᵀ R).
        let locked =
            nalgebra::Rotation3::from_euler_angles(op.rpy.x, op.rpy.y, op.rpy.z).into_inner();
        let w = op.rotation.transpose() * locked * body_rate_from_rpy_rate(&op.rpy);
        let gravity_turn = jc_dynamics::spatial::skew(&(op.rotation.transpose() * op.gravity))
            * w
            * (m * x0[ALPHA_G]);
        let momentum_turn = -(op.rotation * jc_dynamics::spatial::skew(&l0) * w) / m;
        out.a
            .fixed_view_mut::<3, 3>(LIN_MOM, RPY)
            .copy_from(&gravity_turn);
        out.a
            .fixed_view_mut::<3, 3>(COM, RPY)
            .copy_from(&momentum_turn);
        out.c
            .fixed_rows_mut::<3>(LIN_MOM)
            .copy_from(&(-(gravity_turn * rpy0)));
        out.c
            .fixed_rows_mut::<3>(COM)
            .copy_from(&(-(momentum_turn * rpy0)));
    }
    // Thrust dynamics, per jet.
    for (i, jet) in op.jets.iter().enumerate() {
        out.a[(THRUST + i, THRUST_RATE + i)] = 1.0;
        out.a[(THRUST_RATE + i, THRUST + i)] = jet.h_thrust;
        out.a[(THRUST_RATE + i, THRUST_RATE + i)] = jet.h_rate;
        out.b_throttle[(THRUST_RATE + i, i)] = jet.input_gain;
        out.c[THRUST_RATE + i] = jet.affine;
    }
    // Error "integrals" against the current references.
    for k in 0..3 {
        out.a[(COM_ERR + k, COM + k)] = 1.0;
        out.c[COM_ERR + k] = -com_ref_now[k];
        out.a[(RPY_ERR + k, RPY + k)] = 1.0;
        out.c[RPY_ERR + k] = -rpy_ref[k];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rpy_rate_map_inverts_the_body_rate_map() {
        let rpy: Vector3<f64> = Vector3::new(0.2, -0.4, 1.0);
        let (sr, cr) = rpy.x.sin_cos();
        let (sp, cp) = rpy.y.sin_cos();
        // W: rpy rates → body rates (ZYX).
        let w = Matrix3::new(1.0, 0.0, -sp, 0.0, cr, sr * cp, 0.0, -sr, cr * cp);
        let prod = rpy_rate_from_body_rate(&rpy) * w;
        assert!((prod - Matrix3::identity()).norm() < 1e-12);
    }

    /// A hovering operating point with a tilted, turned chest (no thrust needed for these rows).
    fn tilted_point(rpy: Vector3<f64>) -> OperatingPoint {
        OperatingPoint {
            mass_kg: 66.0,
            rotation: nalgebra::Rotation3::from_euler_angles(rpy.x, rpy.y, rpy.z).into_inner(),
            omega_body: Vector3::zeros(),
            inertia_body: Matrix3::from_diagonal(&Vector3::new(7.0, 6.8, 2.2)),
            rpy,
            thrust_map: SMatrix::zeros(),
            joint_map: SMatrix::zeros(),
            jets: [JetLinearisation {
                h_thrust: 0.0,
                h_rate: 0.0,
                input_gain: 0.0,
                affine: 0.0,
            }; NV],
            gravity: Vector3::new(0.0, 0.0, -9.81),
        }
    }

    #[test]
    fn attitude_terms_are_the_first_order_expansion_of_gravity_and_momentum_directions() {
        // Nonlinear body-frame terms: l̇ ∋ α_g m R(φ)ᵀ g and ṗ = R(φ) l / m. The linear model at φ0
        // must reproduce them at φ0 exactly and their change for a small δφ to first order.
        let rpy0 = Vector3::new(0.1, 0.3, -0.8);
        let op = tilted_point(rpy0);
        let l0 = Vector3::new(20.0, -5.0, 8.0);
        let mut x0 = StateVector::zeros();
        x0.fixed_rows_mut::<3>(idx::RPY).copy_from(&rpy0);
        x0.fixed_rows_mut::<3>(idx::LIN_MOM).copy_from(&l0);
        x0[idx::ALPHA_G] = 1.0;
        let mut model = ContinuousModel::zeros();
        linearise(&op, &x0, &Vector3::zeros(), &rpy0, &mut model);
        let rot =
            |p: Vector3<f64>| nalgebra::Rotation3::from_euler_angles(p.x, p.y, p.z).into_inner();
        let exact = |p: Vector3<f64>| {
            let r = rot(p);
            (r.transpose() * op.gravity * op.mass_kg, r * l0 / op.mass_kg)
        };
        for d in [Vector3::zeros(), Vector3::new(1e-4, -2e-4, 3e-4)] {
            let mut x = x0;
            x.fixed_rows_mut::<3>(idx::RPY).copy_from(&(rpy0 + d));
            let dx = model.a * x + model.c;
            let (l_dot, p_dot) = exact(rpy0 + d);
            let l_model = Vector3::from(dx.fixed_rows::<3>(idx::LIN_MOM));
            let p_model = Vector3::from(dx.fixed_rows::<3>(idx::COM));
            // Second-order remainder: |δφ|² · |m g| ≈ 1e-7 · 650.
            assert!((l_model - l_dot).norm() < 1e-4, "{l_model} vs {l_dot}");
            assert!((p_model - p_dot).norm() < 1e-7, "{p_model} vs {p_dot}");
        }
        // The attitude block is not empty: a 1 mrad pitch turns ≈ 0.65 N of gravity into body x.
        let tilt = model.a[(idx::LIN_MOM, idx::RPY + 1)] * 1e-3;
        assert!((tilt.abs() - 0.647).abs() < 0.05, "{tilt}");
    }

    #[test]
    fn lab_model_is_the_attitude_model_without_its_attitude_terms() {
        let rpy0 = Vector3::new(0.1, 0.3, -0.8);
        let op = tilted_point(rpy0);
        let mut x0 = StateVector::zeros();
        x0.fixed_rows_mut::<3>(idx::RPY).copy_from(&rpy0);
        x0.fixed_rows_mut::<3>(idx::LIN_MOM)
            .copy_from(&Vector3::new(20.0, -5.0, 8.0));
        x0[idx::ALPHA_G] = 1.0;
        let (mut lab, mut att) = (ContinuousModel::zeros(), ContinuousModel::zeros());
        linearise_as(MpcModel::Lab, &op, &x0, &Vector3::zeros(), &rpy0, &mut lab);
        linearise(&op, &x0, &Vector3::zeros(), &rpy0, &mut att);
        for row in [idx::LIN_MOM, idx::COM] {
            assert_eq!(lab.a.fixed_view::<3, 3>(row, idx::RPY).norm(), 0.0);
            assert!(att.a.fixed_view::<3, 3>(row, idx::RPY).norm() > 1e-3);
            att.a.fixed_view_mut::<3, 3>(row, idx::RPY).fill(0.0);
            att.c.fixed_rows_mut::<3>(row).fill(0.0);
        }
        assert_eq!(lab, att);
    }

    #[test]
    fn body_rate_map_matches_finite_differences_of_the_rotation() {
        // ω_body = Rᵀ Ṙ (vee); with R(φ) = Rz Ry Rx, φ̇ = W⁻¹ ω_body.
        let rpy: Vector3<f64> = Vector3::new(0.3, 0.2, -0.7);
        let rate = Vector3::new(0.5, -0.2, 0.9);
        let rot =
            |p: Vector3<f64>| nalgebra::Rotation3::from_euler_angles(p.x, p.y, p.z).into_inner();
        let h = 1e-6;
        let rdot = (rot(rpy + rate * h) - rot(rpy - rate * h)) / (2.0 * h);
        let s = rot(rpy).transpose() * rdot;
        let omega = Vector3::new(s[(2, 1)], s[(0, 2)], s[(1, 0)]);
        let back = rpy_rate_from_body_rate(&rpy) * omega;
        assert!((back - rate).norm() < 1e-8, "{back} vs {rate}");
    }
}
