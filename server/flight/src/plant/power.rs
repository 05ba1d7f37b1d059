//! Thrust power: the mechanical power of the jets' thrusts on the moving robot, the P of the
//! energy objective (`docs/flight.md`, "Objectives and diagnostics"). It is physics, so it sits
//! with the plant, which also integrates it at its own 1 ms rate.

use nalgebra::Vector3;

/// Per-jet arguments of [`thrust_power_w`] of different lengths.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
#[error("thrust power: {field} has {got} entries, expected {expected}")]
pub struct ThrustPowerError {
    pub field: &'static str,
    pub got: usize,
    pub expected: usize,
}

/// Thrust power P = F_thᵀ v_B + τ_thᵀ ω_B (W) with F_th = Σ T_i a_i and
/// τ_th = Σ (p_i − p_B) × T_i a_i; all vectors in world axes, `thrust_axes` = direction of each
/// thrust force (a_i, the jet frame's −z), `jet_positions_m` = points of application.
pub fn thrust_power_w(
    thrusts_n: &[f64],
    jet_positions_m: &[Vector3<f64>],
    thrust_axes: &[Vector3<f64>],
    base_position_m: &Vector3<f64>,
    base_linear_velocity_m_s: &Vector3<f64>,
    base_angular_velocity_rad_s: &Vector3<f64>,
) -> Result<f64, ThrustPowerError> {
    let n = thrusts_n.len();
    for (field, got) in [
        ("jet_positions_m", jet_positions_m.len()),
        ("thrust_axes", thrust_axes.len()),
    ] {
        if got != n {
            return Err(ThrustPowerError {
                field,
                got,
                expected: n,
            });
        }
    }
    let mut force = Vector3::zeros();
    let mut torque = Vector3::zeros();
    for i in 0..n {
        let f = thrust_axes[i] * thrusts_n[i];
        force += f;
        torque += (jet_positions_m[i] - base_position_m).cross(&f);
    }
    Ok(force.dot(base_linear_velocity_m_s) + torque.dot(base_angular_velocity_rad_s))
}
