//! The lab's multi-rate prediction grid: 7 small steps growing linearly (a quadratic time warp)
//! that fill the first throttle period, then 10 large steps of one throttle period each.

use serde::{Deserialize, Serialize};

use crate::mpc::MpcError;

/// Number of knots after the initial state.
pub const KNOTS: usize = 17;
/// Knots in the fine first part of the horizon.
pub const SMALL_STEPS: usize = 7;
/// Distinct joint-increment inputs (the lab's control horizon).
pub const JOINT_INPUTS: usize = 12;
/// Distinct throttle inputs: one per large step plus one for the fine part.
pub const THROTTLE_INPUTS: usize = JOINT_INPUTS - SMALL_STEPS + 1;
/// Throttle (large step) period in seconds.
pub const THROTTLE_PERIOD_S: f64 = 0.1;

/// Step lengths and input sharing of the horizon.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Grid {
    /// MPC period (s): the first small step and the joint command period.
    pub period_s: f64,
    /// Step length of knot i → i+1 (s).
    pub dt_s: [f64; KNOTS],
    /// Time of knot i+1 from now (s).
    pub knot_time_s: [f64; KNOTS],
    /// MPC calls per throttle period (20 at 5 ms).
    pub calls_per_throttle: usize,
}

impl Grid {
    /// Builds the grid for an MPC period that divides the 0.1 s throttle period.
    pub fn new(period_s: f64) -> Result<Self, MpcError> {
        let ratio = THROTTLE_PERIOD_S / period_s;
        if !period_s.is_finite()
            || period_s <= 0.0
            || (ratio - ratio.round()).abs() > 1e-9
            || ratio.round() < 1.0
        {
            return Err(MpcError::Settings(format!(
                "MPC period {:.4} ms must divide the 100 ms throttle period",
                period_s * 1e3
            )));
        }
        let calls_per_throttle = ratio.round() as usize;
        // Quadratic warp w(τ) = β1 τ + β2 τ² with w(1) = period and w(7) = 0.1 s.
        let n = SMALL_STEPS as f64;
        let beta2 = (THROTTLE_PERIOD_S - n * period_s) / (n * (n - 1.0));
        let beta1 = period_s - beta2;
        let mut dt_s = [THROTTLE_PERIOD_S; KNOTS];
        for (i, dt) in dt_s.iter_mut().enumerate().take(SMALL_STEPS) {
            *dt = beta1 + beta2 * (2.0 * i as f64 + 1.0);
        }
        if dt_s.iter().any(|&d| d <= 0.0) {
            return Err(MpcError::Settings(format!(
                "MPC period {:.4} ms is too long for the 7-step fine grid",
                period_s * 1e3
            )));
        }
        let mut knot_time_s = [0.0; KNOTS];
        let mut t = 0.0;
        for i in 0..KNOTS {
            t += dt_s[i];
            knot_time_s[i] = t;
        }
        Ok(Self {
            period_s,
            dt_s,
            knot_time_s,
            calls_per_throttle,
        })
    }

    /// Which joint-increment input drives step i (held for the tail of the horizon).
    pub fn joint_input(i: usize) -> usize {
        i.min(JOINT_INPUTS - 1)
    }

    /// Which throttle input drives step i: one for the fine part, then one per large step.
    pub fn throttle_input(i: usize) -> usize {
        if i < SMALL_STEPS {
            0
        } else {
            (i - SMALL_STEPS + 1).min(THROTTLE_INPUTS - 1)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_grid_matches_the_labs_numbers() {
        let g = Grid::new(0.005).unwrap();
        let expected_small = [
            0.005, 0.0080952, 0.0111905, 0.0142857, 0.0173810, 0.0204762, 0.0235714,
        ];
        for (a, b) in g.dt_s.iter().zip(expected_small) {
            assert!((a - b).abs() < 1e-7, "{a} vs {b}");
        }
        // The fine part fills exactly one throttle period; the whole horizon is 1.1 s.
        assert!((g.knot_time_s[SMALL_STEPS - 1] - 0.1).abs() < 1e-12);
        assert!((g.knot_time_s[KNOTS - 1] - 1.1).abs() < 1e-12);
        assert_eq!(g.calls_per_throttle, 20);
        assert_eq!(Grid::joint_input(16), 11);
        assert_eq!(Grid::throttle_input(6), 0);
        assert_eq!(Grid::throttle_input(7), 1);
        assert_eq!(Grid::throttle_input(16), 5);
    }

    #[test]
    fn periods_that_do_not_divide_100_ms_are_rejected() {
        assert!(Grid::new(0.003).unwrap_err().to_string().contains("divide"));
        assert!(Grid::new(0.0).is_err());
        assert!(Grid::new(f64::NAN).is_err());
        assert!(Grid::new(0.01).is_ok());
    }
}
