//! The lab's per-jet extended Kalman filter on (T, Ṫ) (lab-mpc-reference §4.4): the process
//! model is the MPC's polynomial jet ([`JetModel`]) stepped by semi-implicit Euler
//! (Ṫ⁺ = Ṫ + dt·T̈, then T⁺ = T + dt·Ṫ⁺), the measurement is the network's (T, Ṫ) with H = I,
//! P₀ = 0.1·I, Q = 0.1·I, R = 0.5·I. As in the lab the prediction Jacobian is evaluated at the
//! already propagated state. Its estimate is both the force the plant applies and the thrust the
//! MPC measures.

use crate::jets::{JetModel, JetState};

/// Initial, process and measurement covariances (diagonal, the same on T and Ṫ).
pub const EKF_P0: f64 = 0.1;
pub const EKF_Q: f64 = 0.1;
pub const EKF_R: f64 = 0.5;

/// One jet's filter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JetEkf {
    /// Estimate (T, Ṫ).
    pub estimate: JetState,
    /// Covariance, row-major.
    pub p: [[f64; 2]; 2],
}

impl JetEkf {
    /// A filter started at `estimate` with P₀.
    pub fn new(estimate: JetState) -> Self {
        Self {
            estimate,
            p: [[EKF_P0, 0.0], [0.0, EKF_P0]],
        }
    }

    /// One step: predict with auxiliary input `v` over `dt_s`, then update with the measured
    /// thrust and rate.
    pub fn step(&mut self, model: &JetModel, v: f64, dt_s: f64, measured: JetState) {
        let x = self.estimate;
        let rate = x.rate_n_per_s + dt_s * model.thrust_accel(x.thrust_n, x.rate_n_per_s, v);
        let pred = JetState {
            thrust_n: x.thrust_n + dt_s * rate,
            rate_n_per_s: rate,
        };
        // Jacobian of the semi-implicit step, at the propagated state (the lab's quirk).
        let lin = model.linearise(pred, v);
        let (ht, hr) = (lin.h_thrust, lin.h_rate);
        let d_rate = [dt_s * ht, 1.0 + dt_s * hr];
        let f = [[1.0 + dt_s * d_rate[0], dt_s * d_rate[1]], d_rate];
        let p = &self.p;
        // P⁻ = F P Fᵀ + Q.
        let mut fp = [[0.0; 2]; 2];
        for (r, row) in fp.iter_mut().enumerate() {
            for (c, x) in row.iter_mut().enumerate() {
                *x = f[r][0] * p[0][c] + f[r][1] * p[1][c];
            }
        }
        let mut pm = [[0.0; 2]; 2];
        for (r, row) in pm.iter_mut().enumerate() {
            for (c, x) in row.iter_mut().enumerate() {
                *x = fp[r][0] * f[c][0] + fp[r][1] * f[c][1] + if r == c { EKF_Q } else { 0.0 };
            }
        }
        // K = P⁻ (P⁻ + R)⁻¹, x = x⁻ + K (z − x⁻), P = (I − K) P⁻.
        let s = [[pm[0][0] + EKF_R, pm[0][1]], [pm[1][0], pm[1][1] + EKF_R]];
        let det = s[0][0] * s[1][1] - s[0][1] * s[1][0];
        let s_inv = [
            [s[1][1] / det, -s[0][1] / det],
            [-s[1][0] / det, s[0][0] / det],
        ];
        let mut k = [[0.0; 2]; 2];
        for (r, row) in k.iter_mut().enumerate() {
            for (c, x) in row.iter_mut().enumerate() {
                *x = pm[r][0] * s_inv[0][c] + pm[r][1] * s_inv[1][c];
            }
        }
        let innov = [
            measured.thrust_n - pred.thrust_n,
            measured.rate_n_per_s - pred.rate_n_per_s,
        ];
        self.estimate = JetState {
            thrust_n: pred.thrust_n + k[0][0] * innov[0] + k[0][1] * innov[1],
            rate_n_per_s: pred.rate_n_per_s + k[1][0] * innov[0] + k[1][1] * innov[1],
        };
        let mut pn = [[0.0; 2]; 2];
        for (r, row) in pn.iter_mut().enumerate() {
            for (c, x) in row.iter_mut().enumerate() {
                let ik = |i: usize, j: usize| if i == j { 1.0 } else { 0.0 } - k[i][j];
                *x = ik(r, 0) * pm[0][c] + ik(r, 1) * pm[1][c];
            }
        }
        self.p = pn;
    }
}
