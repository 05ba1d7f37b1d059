//! The 8 tunable MPC weight groups (the paper's W_x … W_uth) and the fixed ones.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::mpc::MpcError;

/// Names of the 8 tunable groups, in the order of the study genes.
pub const WEIGHT_NAMES: [&str; 8] = [
    "w_x", "w_l", "w_phi", "w_omega", "w_ex", "w_ephi", "w_ds", "w_uth",
];

/// Scalar multipliers of the lab's default weight vectors (1 = the lab's weights).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WeightMultipliers(pub [f64; 8]);

impl Default for WeightMultipliers {
    fn default() -> Self {
        Self([1.0; 8])
    }
}

impl WeightMultipliers {
    /// Parses `NAME=VALUE,...` (the command line's `--weights`; unnamed groups stay at 1).
    pub fn parse(text: &str) -> Result<Self, MpcError> {
        let mut pairs = Vec::new();
        for item in text.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            let (name, value) = item
                .split_once('=')
                .ok_or_else(|| MpcError::Weights(format!("'{item}' is not NAME=VALUE")))?;
            let name = name.trim();
            let value: f64 = value.trim().parse().map_err(|_| {
                MpcError::Weights(format!("{name}: '{}' is not a number", value.trim()))
            })?;
            pairs.push((name, value));
        }
        Self::from_named(pairs)
    }

    /// Multipliers given by group name (a weights file, a JSON object of the API or a batch
    /// request): unnamed groups stay at 1, a later value of a name wins; an unknown name or a
    /// value that is not finite and positive is an error naming it.
    pub fn from_named<'a>(
        pairs: impl IntoIterator<Item = (&'a str, f64)>,
    ) -> Result<Self, MpcError> {
        let mut out = Self::default();
        for (name, value) in pairs {
            let idx = WEIGHT_NAMES
                .iter()
                .position(|n| *n == name)
                .ok_or_else(|| {
                    MpcError::Weights(format!(
                        "unknown weight '{name}' (expected one of {})",
                        WEIGHT_NAMES.join(", ")
                    ))
                })?;
            out.0[idx] = value;
        }
        out.validate()?;
        Ok(out)
    }

    /// All 8 multipliers by group name (the form every output writes them in).
    pub fn by_name(&self) -> BTreeMap<String, f64> {
        WEIGHT_NAMES
            .iter()
            .zip(self.0)
            .map(|(n, v)| (n.to_string(), v))
            .collect()
    }

    /// Every multiplier must be finite and positive.
    pub fn validate(&self) -> Result<(), MpcError> {
        for (name, v) in WEIGHT_NAMES.iter().zip(self.0) {
            if !v.is_finite() || v <= 0.0 {
                return Err(MpcError::Weights(format!(
                    "{name} = {v}: must be a finite positive number"
                )));
            }
        }
        Ok(())
    }
}

/// The concrete weights the QP uses (diagonals on raw SI quantities).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Weights {
    pub com_position: [f64; 3],
    pub linear_momentum: [f64; 3],
    pub rpy: [f64; 3],
    pub angular_momentum: [f64; 3],
    pub com_error: [f64; 3],
    pub rpy_error: [f64; 3],
    pub joint_delta: f64,
    pub throttle_rate: f64,
    /// Continuity of the first throttle with the previous one (fixed).
    pub initial_throttle: f64,
    /// Pull of the arms back to their start posture (fixed).
    pub posture_regularisation: f64,
}

impl Weights {
    /// The lab's defaults scaled by the multipliers.
    pub fn from_multipliers(m: &WeightMultipliers) -> Self {
        let s = |v: [f64; 3], k: f64| [v[0] * k, v[1] * k, v[2] * k];
        let m = m.0;
        Self {
            com_position: s([500.0, 500.0, 5000.0], m[0]),
            linear_momentum: s([1.0, 1.0, 1.5], m[1]),
            rpy: s([1000.0; 3], m[2]),
            angular_momentum: s([80.0; 3], m[3]),
            com_error: s([25000.0, 25000.0, 50000.0], m[4]),
            rpy_error: s([10000.0; 3], m[5]),
            joint_delta: 65000.0 * m[6],
            throttle_rate: 80000.0 * m[7],
            initial_throttle: 80000.0,
            posture_regularisation: 20.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parse_scales_named_groups() {
        let m = WeightMultipliers::parse("w_x=2, w_uth=0.5").unwrap();
        let w = Weights::from_multipliers(&m);
        assert_eq!(w.com_position, [1000.0, 1000.0, 10000.0]);
        assert_eq!(w.throttle_rate, 40000.0);
        assert_eq!(w.joint_delta, 65000.0);
    }

    #[test]
    fn bad_weights_are_named() {
        assert!(
            WeightMultipliers::parse("w_q=1")
                .unwrap_err()
                .to_string()
                .contains("unknown weight 'w_q'")
        );
        assert!(
            WeightMultipliers::parse("w_x=-1")
                .unwrap_err()
                .to_string()
                .contains("w_x")
        );
        assert!(WeightMultipliers::parse("w_x=inf").is_err());
        assert!(WeightMultipliers::parse("w_x=abc").is_err());
        assert!(WeightMultipliers::parse("w_x").is_err());
    }

    #[test]
    fn by_name_round_trips() {
        let m =
            WeightMultipliers::from_named([("w_ds", 0.25), ("w_l", 3.0), ("w_ds", 0.5)]).unwrap();
        assert_eq!(
            m.0,
            [1.0, 3.0, 1.0, 1.0, 1.0, 1.0, 0.5, 1.0],
            "last value wins"
        );
        let named = m.by_name();
        assert_eq!(named.len(), 8);
        assert_eq!(named["w_l"], 3.0);
        let back = WeightMultipliers::from_named(named.iter().map(|(k, v)| (k.as_str(), *v)));
        assert_eq!(back.unwrap(), m);
        let e = WeightMultipliers::from_named([("w_uth", 0.0)])
            .unwrap_err()
            .to_string();
        assert!(e.contains("w_uth = 0"), "{e}");
        let e = WeightMultipliers::from_named([("x", 1.0)])
            .unwrap_err()
            .to_string();
        assert!(e.contains("unknown weight 'x'"), "{e}");
    }
}
