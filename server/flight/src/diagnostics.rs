//! What a flight reports besides its objectives, in two parts that never mix:
//!
//! - [`Diagnostics`]: the deterministic part (feasibility, violation, failure reason, counts and
//!   extremes of the flown loop). A flight is a pure function of (robot, settings, backend), so
//!   these are the same bits on any machine, process, thread count or Slurm node.
//! - [`Timings`]: wall-clock measurements, different on every run. [`Timings::FIELDS`] is the
//!   one list of their names.
//!
//! [`TimedDiagnostics`] is the JSON form of both together, one flat object (the `diagnostics` of
//! `jetcodesign evaluate --batch` results and the `flight` of a study's stored diagnostics).
//! serde_json writes a non-finite number as `null`; the readers here take `null` back as NaN,
//! so that everything written can be read again. An optional number is absent when `None`, so
//! that its `null` too means a non-finite `Some` and reads back as one.

use serde::{Deserialize, Deserializer, Serialize};

/// The deterministic diagnostics of one flight.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Diagnostics {
    pub feasible: bool,
    pub failure_reason: Option<String>,
    /// Unflown fraction of the flight's duration plus the fraction of failed QP solves.
    #[serde(deserialize_with = "f64_or_nan")]
    pub violation: f64,
    /// Simulated time flown (s).
    #[serde(deserialize_with = "f64_or_nan")]
    pub flown_s: f64,
    /// Largest ‖CoM − reference‖ seen (m).
    #[serde(deserialize_with = "f64_or_nan")]
    pub max_com_error_m: f64,
    pub qp_solves: u64,
    pub qp_failures: u64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub peak_thrust_n: f64,
    /// Mean over jets and MPC ticks (N).
    #[serde(deserialize_with = "f64_or_nan")]
    pub mean_thrust_n: f64,
    /// Time with some throttle command at 0 % or 100 % (s).
    #[serde(deserialize_with = "f64_or_nan")]
    pub throttle_limit_s: f64,
    /// Arm joint targets commanded at a limit, summed over joints and ticks.
    pub joint_limit_hits: u64,
    /// The energy integral ∫|P| dt at the physics rate (1 ms) instead of the objective's 0.1 s
    /// samples (J). Absent in evaluations stored before it existed.
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "some_f64_or_nan"
    )]
    pub energy_physics_rate_j: Option<f64>,
    /// The objective's E with its 0.1 s samples taken 0.05 s later (J): how much E depends on
    /// the sampling phase. Absent for a failed flight and in evaluations stored before it existed.
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "some_f64_or_nan"
    )]
    pub energy_shifted_j: Option<f64>,
}

/// Wall-clock measurements of one flight (s, except the ratio).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Timings {
    /// The whole flight, trim included.
    #[serde(deserialize_with = "f64_or_nan")]
    pub wall_s: f64,
    /// Flown time over wall time.
    #[serde(deserialize_with = "f64_or_nan")]
    pub realtime_factor: f64,
    /// Spent stepping the plant.
    #[serde(deserialize_with = "f64_or_nan")]
    pub physics_s: f64,
    /// Spent measuring and linearising for the MPC.
    #[serde(deserialize_with = "f64_or_nan")]
    pub linearisation_s: f64,
    /// Spent in the MPC tick (QP set-up and solve).
    #[serde(deserialize_with = "f64_or_nan")]
    pub qp_s: f64,
    /// Slowest QP solve, as the solver timed it.
    #[serde(deserialize_with = "f64_or_nan")]
    pub max_solve_s: f64,
    /// Mean QP solve time.
    #[serde(deserialize_with = "f64_or_nan")]
    pub mean_solve_s: f64,
}

impl Timings {
    /// The JSON names of the timing fields: what differs between two runs of the same flight.
    pub const FIELDS: [&'static str; 7] = [
        "wall_s",
        "realtime_factor",
        "physics_s",
        "linearisation_s",
        "qp_s",
        "max_solve_s",
        "mean_solve_s",
    ];
}

/// Both parts as one flat JSON object (the stored and exchanged form).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TimedDiagnostics {
    #[serde(flatten)]
    pub diagnostics: Diagnostics,
    #[serde(flatten)]
    pub timings: Timings,
}

/// An `f64` that serde_json wrote as `null` because it was not finite.
pub(crate) fn f64_or_nan<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// An optional `f64` that is present: `Some`, NaN when serde_json wrote it as `null` (a
/// non-finite `Some`; `None` is written as no field at all and `#[serde(default)]` reads it).
/// Without this, `Some(NaN)` would come back as `None`: a flight's diagnostics read from a
/// Slurm worker's results file would differ from the same flight's flown locally.
fn some_f64_or_nan<'de, D: Deserializer<'de>>(d: D) -> Result<Option<f64>, D::Error> {
    f64_or_nan(d).map(Some)
}

/// [`f64_or_nan`] for each element of a 3-vector.
pub(crate) fn f64s_or_nan<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 3], D::Error> {
    let values = <[Option<f64>; 3]>::deserialize(d)?;
    Ok(values.map(|v| v.unwrap_or(f64::NAN)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::Value;

    fn sample() -> TimedDiagnostics {
        TimedDiagnostics {
            diagnostics: Diagnostics {
                feasible: false,
                failure_reason: Some("CoM error 2.60 m above 2.5 m at t = 3.10 s".into()),
                violation: 0.1 + 0.2,
                flown_s: 3.1,
                max_com_error_m: 2.6,
                qp_solves: 620,
                qp_failures: 0,
                peak_thrust_n: 219.87654321,
                mean_thrust_n: f64::NAN,
                throttle_limit_s: 0.015,
                joint_limit_hits: 7,
                energy_physics_rate_j: Some(412.5),
                energy_shifted_j: None,
            },
            timings: Timings {
                wall_s: 1.25,
                realtime_factor: 2.48,
                physics_s: 0.5,
                linearisation_s: 0.25,
                qp_s: 0.5,
                max_solve_s: 0.003,
                mean_solve_s: 0.0007,
            },
        }
    }

    #[test]
    fn timing_fields_are_exactly_the_timings_keys() {
        let v = serde_json::to_value(Timings::default()).unwrap();
        let keys: Vec<&str> = v.as_object().unwrap().keys().map(String::as_str).collect();
        let mut fields = Timings::FIELDS.to_vec();
        fields.sort_unstable();
        assert_eq!(keys, fields);
        // And no deterministic field shares a name with a timing.
        let d = serde_json::to_value(Diagnostics::default()).unwrap();
        assert!(Timings::FIELDS.iter().all(|f| d.get(f).is_none()));
        assert_eq!(d.as_object().unwrap().len(), 11);
    }

    #[test]
    fn the_flat_form_round_trips_bit_for_bit_with_nan_as_null() {
        let d = sample();
        let text = serde_json::to_string(&d).unwrap();
        let v: Value = serde_json::from_str(&text).unwrap();
        // 11 required deterministic fields, the one optional field that is `Some`, 7 timings:
        // the `None` optional is left out, not written as null.
        assert_eq!(
            v.as_object().unwrap().len(),
            11 + 1 + 7,
            "one flat object: {text}"
        );
        assert!(v.get("energy_shifted_j").is_none(), "{text}");
        assert_eq!(v["energy_physics_rate_j"], 412.5);
        assert!(v["mean_thrust_n"].is_null());
        let back: TimedDiagnostics = serde_json::from_str(&text).unwrap();
        assert!(back.diagnostics.mean_thrust_n.is_nan());
        assert_eq!(back.diagnostics.energy_shifted_j, None);
        assert_eq!(back.diagnostics.energy_physics_rate_j, Some(412.5));
        assert_eq!(
            back.diagnostics.violation.to_bits(),
            d.diagnostics.violation.to_bits()
        );
        assert_eq!(
            back.diagnostics.peak_thrust_n.to_bits(),
            d.diagnostics.peak_thrust_n.to_bits()
        );
        assert_eq!(back.timings, d.timings);
        let mut a = back.diagnostics.clone();
        let mut b = d.diagnostics.clone();
        a.mean_thrust_n = 0.0;
        b.mean_thrust_n = 0.0;
        assert_eq!(a, b);
    }

    #[test]
    fn a_non_finite_optional_number_reads_back_as_some_nan_not_none() {
        let mut d = sample();
        d.diagnostics.energy_physics_rate_j = Some(f64::INFINITY);
        d.diagnostics.energy_shifted_j = Some(f64::NAN);
        let text = serde_json::to_string(&d).unwrap();
        let v: Value = serde_json::from_str(&text).unwrap();
        assert!(v["energy_physics_rate_j"].is_null() && v["energy_shifted_j"].is_null());
        let back: TimedDiagnostics = serde_json::from_str(&text).unwrap();
        assert!(
            back.diagnostics
                .energy_physics_rate_j
                .is_some_and(f64::is_nan)
        );
        assert!(back.diagnostics.energy_shifted_j.is_some_and(f64::is_nan));
        // Written again, the same text: what a Slurm worker reports is stored as the local
        // executor stores it.
        assert_eq!(serde_json::to_string(&back).unwrap(), text);
    }

    #[test]
    fn a_missing_field_is_an_error_naming_it() {
        let mut v = serde_json::to_value(sample()).unwrap();
        v.as_object_mut().unwrap().remove("qp_solves");
        let e = serde_json::from_value::<TimedDiagnostics>(v).unwrap_err();
        assert!(e.to_string().contains("qp_solves"), "{e}");
    }
}
