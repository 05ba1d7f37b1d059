//! The co-design objectives from flight samples taken every Δt = 0.1 s (`docs/flight.md`, "Objectives and diagnostics"):
//! CoM tracking MSE per axis and its 2-norm (m²), and thrust energy E = Σ |P|·Δt (J) with the
//! thrust power P = F_thᵀ v_B + τ_thᵀ ω_B (world axes, B = chest).

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::diagnostics::{f64_or_nan, f64s_or_nan};
// P is the plant's thrust power (the plant integrates it at its own rate too).
pub use crate::plant::thrust_power_w;

/// Sampling interval of the objectives (s).
pub const OBJECTIVE_DT_S: f64 = 0.1;

/// Errors of the objective computation.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ObjectiveError {
    /// No samples were given.
    #[error("objectives: no samples")]
    Empty,
    /// A sample value is NaN or infinite.
    #[error("objectives: sample {index} ({field}) is not finite")]
    NonFinite { index: usize, field: &'static str },
    /// The sampling interval is not positive and finite.
    #[error("objectives: sampling interval {dt_s} s must be positive and finite")]
    BadInterval { dt_s: f64 },
}

/// One sample of a flight for the objectives.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ObjectiveSample {
    /// Simulation time (s).
    pub time_s: f64,
    /// CoM position (m, world).
    pub com_m: [f64; 3],
    /// CoM reference (m, world).
    pub com_ref_m: [f64; 3],
    /// Thrust power P at this instant (W), see [`thrust_power_w`].
    pub thrust_power_w: f64,
}

/// The objectives of one flight. Read back from JSON, `null` (how serde_json writes a
/// non-finite number) is NaN.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Objectives {
    /// Mean squared CoM error per world axis (m²).
    #[serde(deserialize_with = "f64s_or_nan")]
    pub mse_m2: [f64; 3],
    /// ‖(MSE_x, MSE_y, MSE_z)‖₂ (m²).
    #[serde(deserialize_with = "f64_or_nan")]
    pub mse_total_m2: f64,
    /// Σ |P|·Δt (J).
    #[serde(deserialize_with = "f64_or_nan")]
    pub energy_j: f64,
    /// Number of samples used.
    pub samples: usize,
}

/// A running lower bound of a flight's objectives, at one objective sample
/// ([`ObjectiveAccumulator::lower_bound`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ObjectiveBound {
    /// Simulation time of the sample (s).
    pub time_s: f64,
    /// MSE_total can only end at or above this (m²).
    pub mse_total_m2: f64,
    /// E can only end at or above this (J).
    pub energy_j: f64,
}

/// Running sums for the objectives, so a simulator can feed samples without storing them.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ObjectiveAccumulator {
    sum_sq_m2: [f64; 3],
    sum_abs_power_w: f64,
    samples: usize,
}

impl ObjectiveAccumulator {
    /// Empty accumulator.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds one sample; non-finite values are rejected and leave the sums unchanged.
    pub fn push(&mut self, s: &ObjectiveSample) -> Result<(), ObjectiveError> {
        let index = self.samples;
        let bad = |field| Err(ObjectiveError::NonFinite { index, field });
        if !s.com_m.iter().all(|x| x.is_finite()) {
            return bad("com_m");
        }
        if !s.com_ref_m.iter().all(|x| x.is_finite()) {
            return bad("com_ref_m");
        }
        if !s.thrust_power_w.is_finite() {
            return bad("thrust_power_w");
        }
        for k in 0..3 {
            let e = s.com_m[k] - s.com_ref_m[k];
            self.sum_sq_m2[k] += e * e;
        }
        self.sum_abs_power_w += s.thrust_power_w.abs();
        self.samples += 1;
        Ok(())
    }

    /// Number of samples so far.
    pub fn samples(&self) -> usize {
        self.samples
    }

    /// The objectives for a sampling interval `dt_s` (normally [`OBJECTIVE_DT_S`]).
    pub fn finish(&self, dt_s: f64) -> Result<Objectives, ObjectiveError> {
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return Err(ObjectiveError::BadInterval { dt_s });
        }
        if self.samples == 0 {
            return Err(ObjectiveError::Empty);
        }
        let (mse_m2, mse_total_m2, energy_j) = self.over(self.samples, dt_s);
        Ok(Objectives {
            mse_m2,
            mse_total_m2,
            energy_j,
            samples: self.samples,
        })
    }

    /// Lower bounds (MSE_total m², E J) of the objectives of a flight that will have taken
    /// `total_samples` samples once complete, from the samples so far: the sums only grow
    /// (every term is ≥ 0, and rounding a sum of non-negative terms never makes it smaller), and
    /// MSE divides by the final count, so the bound is ≤ the finished flight's objectives bit
    /// for bit — at the last sample it *is* them (the same arithmetic as [`Self::finish`]).
    /// Allocation-free.
    pub fn lower_bound(&self, total_samples: usize, dt_s: f64) -> [f64; 2] {
        let (_, mse_total_m2, energy_j) = self.over(total_samples.max(1), dt_s);
        [mse_total_m2, energy_j]
    }

    /// (MSE per axis, MSE_total, E) with the squared errors averaged over `n` samples.
    fn over(&self, n: usize, dt_s: f64) -> ([f64; 3], f64, f64) {
        let n = n as f64;
        let mse_m2 = self.sum_sq_m2.map(|s| s / n);
        (
            mse_m2,
            Vector3::from(mse_m2).norm(),
            self.sum_abs_power_w * dt_s,
        )
    }
}

/// The objectives of a list of samples taken every `dt_s`.
pub fn compute_objectives(
    samples: &[ObjectiveSample],
    dt_s: f64,
) -> Result<Objectives, ObjectiveError> {
    let mut acc = ObjectiveAccumulator::new();
    for s in samples {
        acc.push(s)?;
    }
    acc.finish(dt_s)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Jets of a synthetic robot (world axes): positions around a base at `base`, unit thrust axes
    /// tilted by ±37° in x–z like the real jets' ≈20° lean, but with round numbers.
    fn jets(base: Vector3<f64>) -> ([Vector3<f64>; 4], [Vector3<f64>; 4]) {
        let pos = [
            base + Vector3::new(0.1, 0.3, -0.2),
            base + Vector3::new(0.1, -0.3, -0.2),
            base + Vector3::new(-0.2, 0.1, -0.1),
            base + Vector3::new(-0.2, -0.1, -0.1),
        ];
        let s = 0.6f64;
        let c = 0.8f64;
        let axes = [
            Vector3::new(s, 0.0, c),
            Vector3::new(s, 0.0, c),
            Vector3::new(0.0, 0.0, 1.0),
            Vector3::new(-s, 0.0, c),
        ];
        (pos, axes)
    }

    #[test]
    fn power_of_a_translating_robot() {
        let base = Vector3::new(1.0, 2.0, 3.0);
        let (pos, axes) = jets(base);
        let t = [100.0, 110.0, 120.0, 130.0];
        let v = Vector3::new(0.5, -0.2, 1.0);
        let p = thrust_power_w(&t, &pos, &axes, &base, &v, &Vector3::zeros()).unwrap();
        // F = (0.6·100 + 0.6·110 − 0.6·130, 0, 0.8·100 + 0.8·110 + 120 + 0.8·130) = (48, 0, 392);
        // P = 48·0.5 + 392·1.0 = 416 W.
        assert!((p - 416.0).abs() < 1e-12, "{p}");
    }

    #[test]
    fn power_equals_sum_of_point_velocities_dot_forces() {
        // Independent form: P = Σ F_i · (v_B + ω × (p_i − p_B)) for a rigid body.
        let base = Vector3::new(-0.3, 0.2, 2.0);
        let (pos, axes) = jets(base);
        let t = [160.0, 163.0, 185.0, 188.0];
        let v = Vector3::new(0.2, 0.1, -0.4);
        let w = Vector3::new(0.3, -1.1, 0.7);
        let p = thrust_power_w(&t, &pos, &axes, &base, &v, &w).unwrap();
        let direct: f64 = (0..4)
            .map(|i| (axes[i] * t[i]).dot(&(v + w.cross(&(pos[i] - base)))))
            .sum();
        assert!((p - direct).abs() < 1e-10, "{p} vs {direct}");
        // Pure spin about z with a tangential thrust: P = r·T·ω.
        let p = thrust_power_w(
            &[50.0],
            &[Vector3::new(2.0, 0.0, 0.0)],
            &[Vector3::new(0.0, 1.0, 0.0)],
            &Vector3::zeros(),
            &Vector3::zeros(),
            &Vector3::new(0.0, 0.0, 3.0),
        )
        .unwrap();
        assert!((p - 300.0).abs() < 1e-12);
        assert!(matches!(
            thrust_power_w(&[1.0, 2.0], &pos[..1], &axes[..2], &base, &v, &w),
            Err(crate::plant::ThrustPowerError {
                field: "jet_positions_m",
                ..
            })
        ));
    }

    #[test]
    fn synthetic_flight_log() {
        // 10 s at 0.1 s = 101 samples: constant CoM offsets (0.1, −0.2, 0.3) m from a reference
        // moving at constant velocity, and a robot translating at that velocity with constant
        // thrusts except the power flips sign for the second half (descending).
        let base0 = Vector3::new(0.0, 0.0, 1.0);
        let vel = Vector3::new(0.5, -0.2, 1.0);
        let t = [100.0, 110.0, 120.0, 130.0];
        let mut samples = Vec::new();
        for k in 0..=100 {
            let time = k as f64 * OBJECTIVE_DT_S;
            let v = if k <= 50 { vel } else { -vel };
            let base = base0 + vel * time;
            let (pos, axes) = jets(base);
            let reference = base;
            let p = thrust_power_w(&t, &pos, &axes, &base, &v, &Vector3::zeros()).unwrap();
            samples.push(ObjectiveSample {
                time_s: time,
                com_m: [reference.x + 0.1, reference.y - 0.2, reference.z + 0.3],
                com_ref_m: [reference.x, reference.y, reference.z],
                thrust_power_w: p,
            });
        }
        let o = compute_objectives(&samples, OBJECTIVE_DT_S).unwrap();
        assert_eq!(o.samples, 101);
        // Hand-computed: MSE = (0.01, 0.04, 0.09), total = √(1e-4 + 1.6e-3 + 8.1e-3) = √0.0098.
        for (got, want) in o.mse_m2.iter().zip([0.01, 0.04, 0.09]) {
            assert!((got - want).abs() < 1e-12, "{got} vs {want}");
        }
        assert!((o.mse_total_m2 - 0.0098f64.sqrt()).abs() < 1e-12);
        // |P| = 416 W throughout (sign flips): E = 101 · 416 · 0.1 = 4201.6 J.
        assert!((o.energy_j - 4201.6).abs() < 1e-9, "{}", o.energy_j);
        // A signed sum would give (51 − 50)·41.6 J: the |·| matters.
        let signed: f64 = samples
            .iter()
            .map(|s| s.thrust_power_w * OBJECTIVE_DT_S)
            .sum();
        assert!((signed - 41.6).abs() < 1e-9);
    }

    #[test]
    fn bad_samples_are_errors() {
        assert_eq!(compute_objectives(&[], 0.1), Err(ObjectiveError::Empty));
        let good = ObjectiveSample {
            time_s: 0.0,
            com_m: [0.0; 3],
            com_ref_m: [0.0; 3],
            thrust_power_w: 1.0,
        };
        let mut bad = good;
        bad.com_m[1] = f64::NAN;
        assert_eq!(
            compute_objectives(&[good, bad], 0.1),
            Err(ObjectiveError::NonFinite {
                index: 1,
                field: "com_m"
            })
        );
        assert!(matches!(
            compute_objectives(&[good], 0.0),
            Err(ObjectiveError::BadInterval { .. })
        ));
        let mut acc = ObjectiveAccumulator::new();
        acc.push(&good).unwrap();
        assert!(acc.push(&bad).is_err());
        assert_eq!(
            acc.samples(),
            1,
            "rejected samples leave the sums unchanged"
        );
    }

    #[test]
    fn lower_bounds_grow_to_the_objectives() {
        // 50 samples with growing errors and powers of both signs: the bound over the final
        // count never decreases, stays at or below the objectives, and ends equal to them.
        let mut acc = ObjectiveAccumulator::new();
        let total = 50;
        let mut last = [0.0, 0.0];
        let mut samples = Vec::new();
        for k in 0..total {
            let x = k as f64;
            let s = ObjectiveSample {
                time_s: x * OBJECTIVE_DT_S,
                com_m: [0.01 * x, -0.003 * x * x, 0.2],
                com_ref_m: [0.0, 0.001, 0.19],
                thrust_power_w: if k % 3 == 0 { -40.0 * x } else { 25.0 + x },
            };
            acc.push(&s).unwrap();
            samples.push(s);
            let b = acc.lower_bound(total, OBJECTIVE_DT_S);
            assert!(b[0] >= last[0] && b[1] >= last[1], "{b:?} after {last:?}");
            last = b;
        }
        let o = compute_objectives(&samples, OBJECTIVE_DT_S).unwrap();
        assert_eq!(last[0].to_bits(), o.mse_total_m2.to_bits());
        assert_eq!(last[1].to_bits(), o.energy_j.to_bits());
        // Halfway, the MSE bound is the partial sum over all 50 samples.
        let half = compute_objectives(&samples[..25], OBJECTIVE_DT_S).unwrap();
        let mut acc = ObjectiveAccumulator::new();
        samples[..25].iter().for_each(|s| acc.push(s).unwrap());
        let b = acc.lower_bound(total, OBJECTIVE_DT_S);
        assert!((b[0] - half.mse_total_m2 * 0.5).abs() < 1e-15 * half.mse_total_m2.max(1.0));
        assert_eq!(b[1].to_bits(), half.energy_j.to_bits());
    }
}
