//! The lab's second-order polynomial jet (turbine) model: throttle ↔ auxiliary input, thrust
//! dynamics, steady state, plant integration and the MPC linearisation
//! (`docs/flight.md`, "Jets").
//!
//! In standardised variables T̄ = (T − μ_T)/σ_T, Ṫ̄ = Ṫ/σ_T, ū = (u − μ_u)/σ_u the model is
//! T̈ = σ_T·[f(T̄, Ṫ̄) + g(T̄, Ṫ̄)·v] with full quadratics f, g and the auxiliary input
//! v = ū + c12·ū². Time is not scaled.

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Number of jets on the robot.
pub const NUM_JETS: usize = 4;

/// Jet names in the order used everywhere (state vectors, logs, thrust maps).
pub const JET_NAMES: [&str; NUM_JETS] = ["l_arm", "r_arm", "chest_l", "chest_r"];

/// Errors of the jet model.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum JetError {
    /// A value handed to the model is NaN or infinite.
    #[error("jet model: {field} = {value} is not finite")]
    NonFinite { field: &'static str, value: f64 },
    /// The steady-state equation f + g·v = 0 has no real root for this input.
    #[error("jet model: no steady-state thrust for auxiliary input v = {v}")]
    NoSteadyState { v: f64 },
    /// The requested steady thrust needs a throttle outside 0–100 %.
    #[error(
        "jet model: steady thrust {thrust_n} N needs throttle {throttle_pct} %, outside 0–100 %"
    )]
    ThrustOutOfRange { thrust_n: f64, throttle_pct: f64 },
}

/// Coefficients and limits of the polynomial jet model (one set shared by all jets).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct JetModel {
    /// Thrust standardisation mean μ_T (N).
    pub thrust_mean_n: f64,
    /// Thrust standardisation scale σ_T (N); also scales Ṫ and T̈.
    pub thrust_std_n: f64,
    /// Throttle standardisation mean μ_u (%).
    pub throttle_mean_pct: f64,
    /// Throttle standardisation scale σ_u (%).
    pub throttle_std_pct: f64,
    /// c0..c5 of f, c6..c11 of g, c12 of the throttle map.
    pub c: [f64; 13],
    /// Lower thrust clamp of the plant (N).
    pub thrust_min_n: f64,
    /// Upper thrust clamp of the plant (N).
    pub thrust_max_n: f64,
}

impl Default for JetModel {
    fn default() -> Self {
        Self::lab()
    }
}

/// Per-jet plant state.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct JetState {
    /// Thrust (N).
    pub thrust_n: f64,
    /// Thrust rate (N/s).
    pub rate_n_per_s: f64,
}

/// First-order model of T̈ about an operating point: T̈ ≈ h_T·T + h_Ṫ·Ṫ + input_gain·v + affine.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct JetLinearisation {
    /// ∂T̈/∂T (1/s²).
    pub h_thrust: f64,
    /// ∂T̈/∂Ṫ (1/s).
    pub h_rate: f64,
    /// σ_T·g at the gain operating point (N/s² per unit v).
    pub input_gain: f64,
    /// σ_T·f(T₀, Ṫ₀) − h_T·T₀ − h_Ṫ·Ṫ₀ (N/s²).
    pub affine: f64,
}

impl JetModel {
    /// The lab's coefficient set (MPC JetModel and EKF of the multi-rate MPC repository).
    pub fn lab() -> Self {
        Self {
            thrust_mean_n: 108.309,
            thrust_std_n: 65.793,
            throttle_mean_pct: 47.333,
            throttle_std_pct: 31.483,
            c: [
                -0.464730485,
                -8.13171858,
                -6.19539230,
                0.661113140,
                1.67673231,
                -0.483287064,
                8.77996617,
                -1.01096376,
                -0.586442286,
                0.519093322,
                -0.423782666,
                -1.45705257,
                -0.00783052261,
            ],
            thrust_min_n: 0.0,
            thrust_max_n: 250.0,
        }
    }

    /// Auxiliary input v for a throttle in % (not clamped; see [`Self::throttle_pct_from_v`]).
    pub fn v_from_throttle_pct(&self, throttle_pct: f64) -> f64 {
        let u = (throttle_pct - self.throttle_mean_pct) / self.throttle_std_pct;
        u + self.c[12] * u * u
    }

    /// Throttle in % for an auxiliary input v, clamped to 0–100 % (NaN maps to 0 %).
    pub fn throttle_pct_from_v(&self, v: f64) -> f64 {
        if v.is_nan() {
            return 0.0;
        }
        let c12 = self.c[12];
        // Positive root of c12·ū² + ū − v = 0 in the cancellation-free form 2v/(1 + √(1 + 4c12·v));
        // past the turning point of the quadratic (no real root) the throttle saturates anyway.
        let disc = 1.0 + 4.0 * c12 * v;
        let u = if disc > 0.0 {
            2.0 * v / (1.0 + disc.sqrt())
        } else {
            f64::INFINITY.copysign(v)
        };
        (self.throttle_mean_pct + self.throttle_std_pct * u).clamp(0.0, 100.0)
    }

    /// Auxiliary input at 0 % throttle (the MPC's lower bound on v).
    pub fn v_min(&self) -> f64 {
        self.v_from_throttle_pct(0.0)
    }

    /// Auxiliary input at 100 % throttle (the MPC's upper bound on v).
    pub fn v_max(&self) -> f64 {
        self.v_from_throttle_pct(100.0)
    }

    fn standardise(&self, thrust_n: f64, rate_n_per_s: f64) -> (f64, f64) {
        (
            (thrust_n - self.thrust_mean_n) / self.thrust_std_n,
            rate_n_per_s / self.thrust_std_n,
        )
    }

    /// f and g with their partial derivatives w.r.t. the standardised T̄ and Ṫ̄:
    /// returns (f, f_T, f_Ṫ, g, g_T, g_Ṫ).
    fn poly(&self, tb: f64, rb: f64) -> (f64, f64, f64, f64, f64, f64) {
        let c = &self.c;
        let f = c[0] + c[1] * tb + c[2] * rb + c[3] * tb * rb + c[4] * tb * tb + c[5] * rb * rb;
        let f_t = c[1] + c[3] * rb + 2.0 * c[4] * tb;
        let f_r = c[2] + c[3] * tb + 2.0 * c[5] * rb;
        let g = c[6] + c[7] * tb + c[8] * rb + c[9] * tb * rb + c[10] * tb * tb + c[11] * rb * rb;
        let g_t = c[7] + c[9] * rb + 2.0 * c[10] * tb;
        let g_r = c[8] + c[9] * tb + 2.0 * c[11] * rb;
        (f, f_t, f_r, g, g_t, g_r)
    }

    /// Thrust acceleration T̈ (N/s²) of the nonlinear model.
    pub fn thrust_accel(&self, thrust_n: f64, rate_n_per_s: f64, v: f64) -> f64 {
        let (tb, rb) = self.standardise(thrust_n, rate_n_per_s);
        let (f, _, _, g, _, _) = self.poly(tb, rb);
        self.thrust_std_n * (f + g * v)
    }

    /// Input gain σ_T·g(T, Ṫ) = ∂T̈/∂v (N/s²).
    pub fn input_gain(&self, thrust_n: f64, rate_n_per_s: f64) -> f64 {
        let (tb, rb) = self.standardise(thrust_n, rate_n_per_s);
        self.thrust_std_n * self.poly(tb, rb).3
    }

    /// Steady-state thrust (N) for an auxiliary input v: the stable root of f + g·v = 0 at Ṫ = 0.
    pub fn steady_thrust_for_v(&self, v: f64) -> Result<f64, JetError> {
        if !v.is_finite() {
            return Err(JetError::NonFinite {
                field: "v",
                value: v,
            });
        }
        let c = &self.c;
        // (c4 + c10 v) T̄² + (c1 + c7 v) T̄ + (c0 + c6 v) = 0.
        let a = c[4] + c[10] * v;
        let b = c[1] + c[7] * v;
        let k = c[0] + c[6] * v;
        let disc = b * b - 4.0 * a * k;
        if disc < 0.0 {
            return Err(JetError::NoSteadyState { v });
        }
        // The stable root is the one where ∂(aT̄² + bT̄ + k)/∂T̄ = 2aT̄ + b = −√disc < 0, i.e.
        // (−b − √disc)/(2a), written as 2k/(√disc − b) so that a → 0 is harmless.
        let den = disc.sqrt() - b;
        if den == 0.0 {
            return Err(JetError::NoSteadyState { v });
        }
        let tb = 2.0 * k / den;
        Ok(self.thrust_mean_n + self.thrust_std_n * tb)
    }

    /// Steady-state thrust (N) for a throttle in % (clamped to 0–100 % first).
    pub fn steady_thrust(&self, throttle_pct: f64) -> Result<f64, JetError> {
        if !throttle_pct.is_finite() {
            return Err(JetError::NonFinite {
                field: "throttle_pct",
                value: throttle_pct,
            });
        }
        self.steady_thrust_for_v(self.v_from_throttle_pct(throttle_pct.clamp(0.0, 100.0)))
    }

    /// Auxiliary input v holding a thrust steady (Ṫ = 0): v = −f/g.
    pub fn steady_v(&self, thrust_n: f64) -> Result<f64, JetError> {
        if !thrust_n.is_finite() {
            return Err(JetError::NonFinite {
                field: "thrust_n",
                value: thrust_n,
            });
        }
        let (tb, _) = self.standardise(thrust_n, 0.0);
        let (f, _, _, g, _, _) = self.poly(tb, 0.0);
        Ok(-f / g)
    }

    /// Throttle in % holding a thrust steady; errors if it lies outside 0–100 %.
    pub fn steady_throttle_pct(&self, thrust_n: f64) -> Result<f64, JetError> {
        let v = self.steady_v(thrust_n)?;
        let c12 = self.c[12];
        let disc = 1.0 + 4.0 * c12 * v;
        let pct = if disc >= 0.0 {
            self.throttle_mean_pct + self.throttle_std_pct * 2.0 * v / (1.0 + disc.sqrt())
        } else {
            f64::NAN
        };
        if !(0.0..=100.0).contains(&pct) {
            return Err(JetError::ThrustOutOfRange {
                thrust_n,
                throttle_pct: pct,
            });
        }
        Ok(pct)
    }

    /// Exact first-order Taylor model of T̈ about (T₀, Ṫ₀, v₀) (§4.2 with g at the same point).
    pub fn linearise(&self, state: JetState, v0: f64) -> JetLinearisation {
        self.linearise_with_gain_point(state, v0, state)
    }

    /// §4.2 linearisation with the input gain σ_T·g taken at `gain_point` (the lab uses the
    /// previous MPC prediction there); h_T, h_Ṫ and the affine term are taken at `state`, v₀.
    pub fn linearise_with_gain_point(
        &self,
        state: JetState,
        v0: f64,
        gain_point: JetState,
    ) -> JetLinearisation {
        let (tb, rb) = self.standardise(state.thrust_n, state.rate_n_per_s);
        let (f, f_t, f_r, _, g_t, g_r) = self.poly(tb, rb);
        // d/dT = (1/σ_T) d/dT̄ cancels the σ_T in front of f + g·v.
        let h_thrust = f_t + v0 * g_t;
        let h_rate = f_r + v0 * g_r;
        JetLinearisation {
            h_thrust,
            h_rate,
            input_gain: self.input_gain(gain_point.thrust_n, gain_point.rate_n_per_s),
            affine: self.thrust_std_n * f - h_thrust * state.thrust_n - h_rate * state.rate_n_per_s,
        }
    }

    /// Advances one jet by `dt_s` with v held constant, allocation-free.
    ///
    /// Integrator: classical 4th-order Runge–Kutta on (T, Ṫ) with zero-order-hold input (the
    /// polynomial is smooth and the local poles are ≥ −5 s⁻¹, so at 1 ms the step error is far
    /// below the model's own accuracy). Afterwards the thrust is clamped to
    /// [thrust_min_n, thrust_max_n]; when a clamp acts, the rate is set to zero, so the jet rests
    /// at the limit until the dynamics pull it back inside.
    pub fn step(&self, state: &mut JetState, v: f64, dt_s: f64) {
        let acc = |t: f64, r: f64| self.thrust_accel(t, r, v);
        let (t0, r0) = (state.thrust_n, state.rate_n_per_s);
        let k1t = r0;
        let k1r = acc(t0, r0);
        let k2t = r0 + 0.5 * dt_s * k1r;
        let k2r = acc(t0 + 0.5 * dt_s * k1t, k2t);
        let k3t = r0 + 0.5 * dt_s * k2r;
        let k3r = acc(t0 + 0.5 * dt_s * k2t, k3t);
        let k4t = r0 + dt_s * k3r;
        let k4r = acc(t0 + dt_s * k3t, k4t);
        let mut t1 = t0 + dt_s / 6.0 * (k1t + 2.0 * k2t + 2.0 * k3t + k4t);
        let mut r1 = r0 + dt_s / 6.0 * (k1r + 2.0 * k2r + 2.0 * k3r + k4r);
        if t1 <= self.thrust_min_n {
            t1 = self.thrust_min_n;
            r1 = 0.0;
        } else if t1 >= self.thrust_max_n {
            t1 = self.thrust_max_n;
            r1 = 0.0;
        }
        state.thrust_n = t1;
        state.rate_n_per_s = r1;
    }

    /// Advances all jets by `dt_s`, each with its own throttle in % (clamped to 0–100 %).
    pub fn step_all(
        &self,
        states: &mut [JetState; NUM_JETS],
        throttle_pct: &[f64; NUM_JETS],
        dt_s: f64,
    ) {
        for (s, &u) in states.iter_mut().zip(throttle_pct) {
            let u = if u.is_nan() { 0.0 } else { u.clamp(0.0, 100.0) };
            self.step(s, self.v_from_throttle_pct(u), dt_s);
        }
    }

    /// Steady state (Ṫ = 0) for a throttle in %.
    pub fn steady_state(&self, throttle_pct: f64) -> Result<JetState, JetError> {
        Ok(JetState {
            thrust_n: self.steady_thrust(throttle_pct)?,
            rate_n_per_s: 0.0,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Static map of the polynomial at rest (`docs/flight.md`, "Jets").
    const TABLE: [(f64, f64); 9] = [
        (0.0, 16.0),
        (20.0, 49.0),
        (40.0, 89.0),
        (50.0, 110.6),
        (60.0, 134.0),
        (70.0, 157.0),
        (80.0, 180.5),
        (90.0, 202.0),
        (100.0, 222.0),
    ];

    fn simulate(m: &JetModel, s: &mut JetState, throttle_pct: f64, dt: f64, duration_s: f64) {
        let v = m.v_from_throttle_pct(throttle_pct);
        let n = (duration_s / dt).round() as usize;
        for _ in 0..n {
            m.step(s, v, dt);
        }
    }

    #[test]
    fn static_map_matches_lab_table() {
        let m = JetModel::lab();
        for (u, t) in TABLE {
            let ts = m.steady_thrust(u).unwrap();
            println!("steady {u} % -> {ts:.3} N (table {t} N)");
            // The table is quoted to ≈ 1 N (0.5 N for the 50/80 % entries); allow 1 N.
            assert!((ts - t).abs() < 1.0, "{u} %: {ts} N vs {t} N");
            // The steady root really is an equilibrium of the nonlinear model.
            let acc = m.thrust_accel(ts, 0.0, m.v_from_throttle_pct(u));
            assert!(acc.abs() < 1e-9, "T̈ at steady state {acc}");
            // And steady_throttle_pct inverts it.
            let back = m.steady_throttle_pct(ts).unwrap();
            assert!((back - u).abs() < 1e-9, "{back} vs {u}");
        }
    }

    #[test]
    fn v_bounds_and_round_trip() {
        let m = JetModel::lab();
        // v bounds quoted to 5 decimals in §3.
        assert!((m.v_min() - -1.52115).abs() < 5e-6, "{}", m.v_min());
        assert!((m.v_max() - 1.65096).abs() < 5e-6, "{}", m.v_max());
        for i in 0..=100 {
            let u = i as f64;
            let v = m.v_from_throttle_pct(u);
            assert!((m.throttle_pct_from_v(v) - u).abs() < 1e-10);
        }
        // Clamping outside the range, and NaN.
        assert_eq!(m.throttle_pct_from_v(m.v_max() + 0.5), 100.0);
        assert_eq!(m.throttle_pct_from_v(m.v_min() - 0.5), 0.0);
        assert_eq!(m.throttle_pct_from_v(1e6), 100.0);
        assert_eq!(m.throttle_pct_from_v(-1e6), 0.0);
        assert_eq!(m.throttle_pct_from_v(f64::NAN), 0.0);
        assert!(
            m.steady_throttle_pct(240.0).is_err(),
            "240 N is above the 100 % thrust"
        );
        assert!(m.steady_thrust(f64::NAN).is_err());
    }

    #[test]
    fn hover_poles_and_gain_match_reference() {
        let m = JetModel::lab();
        let s = m.steady_state(77.0).unwrap();
        assert!((s.thrust_n - 174.0).abs() < 1.0, "{}", s.thrust_n);
        let lin = m.linearise(s, m.v_from_throttle_pct(77.0));
        // λ² − h_Ṫ λ − h_T = 0.
        let disc = lin.h_rate * lin.h_rate + 4.0 * lin.h_thrust;
        assert!(disc > 0.0);
        let p1 = 0.5 * (lin.h_rate + disc.sqrt());
        let p2 = 0.5 * (lin.h_rate - disc.sqrt());
        println!(
            "hover {:.3} N: poles {p1:.4}, {p2:.4} 1/s, gain {:.2} N/s²",
            s.thrust_n, lin.input_gain
        );
        // Reference quotes −1.66 and −3.94 s⁻¹ and ≈ 484 N/s² to 2–3 digits.
        assert!((p1 - -1.66).abs() < 0.02, "slow pole {p1}");
        assert!((p2 - -3.94).abs() < 0.02, "fast pole {p2}");
        assert!((lin.input_gain - 484.0).abs() < 2.0, "{}", lin.input_gain);
    }

    #[test]
    fn linearisation_matches_finite_differences() {
        let m = JetModel::lab();
        let cases = [(174.0, 0.0, 0.93), (60.0, 35.0, -0.5), (205.0, -80.0, 1.4)];
        for (t0, r0, v0) in cases {
            let s = JetState {
                thrust_n: t0,
                rate_n_per_s: r0,
            };
            let lin = m.linearise(s, v0);
            // Central differences of a quadratic are exact up to rounding; h chosen for ≈1e-9.
            let h = 1e-3;
            let d_t = (m.thrust_accel(t0 + h, r0, v0) - m.thrust_accel(t0 - h, r0, v0)) / (2.0 * h);
            let d_r = (m.thrust_accel(t0, r0 + h, v0) - m.thrust_accel(t0, r0 - h, v0)) / (2.0 * h);
            let d_v = (m.thrust_accel(t0, r0, v0 + h) - m.thrust_accel(t0, r0, v0 - h)) / (2.0 * h);
            assert!(
                (lin.h_thrust - d_t).abs() < 1e-7,
                "{} vs {d_t}",
                lin.h_thrust
            );
            assert!((lin.h_rate - d_r).abs() < 1e-7, "{} vs {d_r}", lin.h_rate);
            assert!(
                (lin.input_gain - d_v).abs() < 1e-7,
                "{} vs {d_v}",
                lin.input_gain
            );
            // The affine model reproduces T̈ exactly at the operating point.
            let lin_acc = lin.h_thrust * t0 + lin.h_rate * r0 + lin.input_gain * v0 + lin.affine;
            assert!((lin_acc - m.thrust_accel(t0, r0, v0)).abs() < 1e-9);
            // Second-order remainder: a small perturbation leaves an O(δ²) error only.
            let (dt, dr, dv) = (0.5, 0.5, 0.005);
            let pred = lin.h_thrust * (t0 + dt)
                + lin.h_rate * (r0 + dr)
                + lin.input_gain * (v0 + dv)
                + lin.affine;
            let err = (pred - m.thrust_accel(t0 + dt, r0 + dr, v0 + dv)).abs();
            assert!(err < 0.05, "remainder {err} N/s²");
        }
        // Gain point distinct from the linearisation point changes only the input gain.
        let s = JetState {
            thrust_n: 150.0,
            rate_n_per_s: 10.0,
        };
        let g = JetState {
            thrust_n: 170.0,
            rate_n_per_s: 0.0,
        };
        let a = m.linearise(s, 0.8);
        let b = m.linearise_with_gain_point(s, 0.8, g);
        assert_eq!(
            (a.h_thrust, a.h_rate, a.affine),
            (b.h_thrust, b.h_rate, b.affine)
        );
        assert!((b.input_gain - m.input_gain(170.0, 0.0)).abs() < 1e-12);
        assert!((a.input_gain - b.input_gain).abs() > 1.0);
    }

    #[test]
    fn step_response_settles_with_local_time_constants() {
        let m = JetModel::lab();
        let dt = 1e-3;
        // Large step 50 % → 80 %.
        let mut s = m.steady_state(50.0).unwrap();
        let target = m.steady_thrust(80.0).unwrap();
        let lin = m.linearise(m.steady_state(80.0).unwrap(), m.v_from_throttle_pct(80.0));
        let disc = (lin.h_rate * lin.h_rate + 4.0 * lin.h_thrust).sqrt();
        let slow = 0.5 * (lin.h_rate + disc);
        simulate(&m, &mut s, 80.0, dt, 8.0);
        let e8 = target - s.thrust_n;
        simulate(&m, &mut s, 80.0, dt, 2.0);
        let e10 = target - s.thrust_n;
        // Late in the tail the error is small enough for the linearisation at the final point to
        // hold, and the fast mode has decayed relative to the slow one by e^{−(3.78−1.71)·8} ≈
        // 6e-8, so the fitted decay rate must match the slow local pole.
        let rate = (e10 / e8).ln() / 2.0;
        println!("50→80 %: tail rate {rate:.5} 1/s vs slow pole {slow:.5} 1/s");
        assert!(
            e8 > 0.0 && e10 > 0.0,
            "monotone approach expected: {e8} {e10}"
        );
        assert!(
            (rate - slow).abs() < 1e-3 * slow.abs(),
            "tail rate {rate} vs pole {slow}"
        );
        simulate(&m, &mut s, 80.0, dt, 10.0);
        // After 20 s the error is ≈ 70 N·e^{−1.7·20} ≈ 1e-13 N.
        assert!(
            (s.thrust_n - target).abs() < 1e-6,
            "{} vs {target}",
            s.thrust_n
        );
        assert!(s.rate_n_per_s.abs() < 1e-6);

        // Small step 77 % → 78 %: matches the analytic response of the linearised system
        // (two real poles p1, p2, starting at rest): e(t) = ΔT·(p2 e^{p1 t} − p1 e^{p2 t})/(p2 − p1).
        let mut s = m.steady_state(77.0).unwrap();
        let final_t = m.steady_thrust(78.0).unwrap();
        let lin = m.linearise(s, m.v_from_throttle_pct(77.0));
        let disc = (lin.h_rate * lin.h_rate + 4.0 * lin.h_thrust).sqrt();
        let (p1, p2) = (0.5 * (lin.h_rate + disc), 0.5 * (lin.h_rate - disc));
        let d_thrust = final_t - s.thrust_n;
        let mut max_err: f64 = 0.0;
        for k in 1..=3000 {
            simulate(&m, &mut s, 78.0, dt, dt);
            let t = k as f64 * dt;
            let e = d_thrust * (p2 * (p1 * t).exp() - p1 * (p2 * t).exp()) / (p2 - p1);
            max_err = max_err.max(((final_t - s.thrust_n) - e).abs());
        }
        println!("77→78 %: max deviation from linear response {max_err:.4} N of {d_thrust:.3} N");
        // Nonlinearity over a 2.3 N step (measured 0.3 % of the step); 1 % allowed.
        assert!(
            max_err < 0.01 * d_thrust,
            "max deviation {max_err} N for a {d_thrust} N step"
        );
    }

    #[test]
    fn rk4_step_converges_at_fourth_order() {
        let m = JetModel::lab();
        let v = m.v_from_throttle_pct(90.0);
        let run = |dt: f64| {
            let mut s = JetState {
                thrust_n: 40.0,
                rate_n_per_s: 0.0,
            };
            let n = (0.5 / dt).round() as usize;
            for _ in 0..n {
                m.step(&mut s, v, dt);
            }
            s.thrust_n
        };
        let (a, b, c) = (run(0.02), run(0.01), run(0.005));
        let ratio = (a - b) / (b - c);
        println!("RK4 convergence ratio {ratio:.3}");
        // 4th order: halving dt divides the error by 16 (tolerance for higher-order terms).
        assert!((ratio - 16.0).abs() < 2.0, "convergence ratio {ratio}");
    }

    #[test]
    fn clamps_hold_thrust_inside_limits() {
        let m = JetModel::lab();
        let dt = 1e-3;
        // Pushed past the top with a large positive rate: stops at 250 N with zero rate.
        let mut s = JetState {
            thrust_n: 249.9,
            rate_n_per_s: 500.0,
        };
        m.step(&mut s, m.v_max(), dt);
        assert_eq!((s.thrust_n, s.rate_n_per_s), (250.0, 0.0));
        // At 100 % the steady thrust (222 N) is below the clamp, so it leaves the limit again.
        simulate(&m, &mut s, 100.0, dt, 0.2);
        assert!(s.thrust_n < 250.0 && s.rate_n_per_s < 0.0, "{s:?}");
        // Driven below zero: rests at 0 N.
        let mut s = JetState {
            thrust_n: 0.5,
            rate_n_per_s: -2000.0,
        };
        m.step(&mut s, m.v_min(), dt);
        assert_eq!((s.thrust_n, s.rate_n_per_s), (0.0, 0.0));
        // From 0 N at 0 % throttle it rises towards the 16 N idle thrust.
        simulate(&m, &mut s, 0.0, dt, 10.0);
        assert!(
            (s.thrust_n - m.steady_thrust(0.0).unwrap()).abs() < 1e-3,
            "{s:?}"
        );
        // step_all clamps throttles (150 % → 100 %, NaN → 0 %) and keeps the jet order.
        let mut all = [JetState::default(); NUM_JETS];
        for (j, s) in all.iter_mut().enumerate() {
            s.thrust_n = 100.0 + j as f64;
        }
        let mut single = all;
        m.step_all(&mut all, &[150.0, f64::NAN, 30.0, 100.0], dt);
        m.step(&mut single[0], m.v_max(), dt);
        m.step(&mut single[1], m.v_min(), dt);
        m.step(&mut single[2], m.v_from_throttle_pct(30.0), dt);
        m.step(&mut single[3], m.v_max(), dt);
        assert_eq!(all, single);
    }
}
