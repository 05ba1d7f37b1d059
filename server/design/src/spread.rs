//! The spread of a sample: its mean, population standard deviation, median and range. One type
//! for every such summary the workspace reports: a cluster's design parameters
//! ([`crate::ParamSpread`]), a survey cluster's objectives and a configuration's hypervolumes
//! over its seeds (jc-study).

use serde::{Deserialize, Serialize};

/// Mean, population standard deviation, median, smallest and largest value of a sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Spread {
    pub mean: f64,
    /// Population standard deviation (divisor n): sqrt(Σ (y − ȳ)² / n).
    pub std: f64,
    /// The middle value, or the mean of the two middle ones for an even count. `None` only in
    /// a cluster spread read from a record written before spreads carried the median (such
    /// records are read as they are, never rewritten).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub median: Option<f64>,
    pub min: f64,
    pub max: f64,
}

impl Spread {
    /// The spread of `values`; `None` for an empty sample or one with a NaN.
    pub fn of(values: &[f64]) -> Option<Self> {
        if values.is_empty() || values.iter().any(|v| v.is_nan()) {
            return None;
        }
        let n = values.len();
        let mean = values.iter().sum::<f64>() / n as f64;
        let ss: f64 = values.iter().map(|v| (v - mean) * (v - mean)).sum();
        let mut sorted = values.to_vec();
        sorted.sort_by(f64::total_cmp);
        let median = if n % 2 == 1 {
            sorted[n / 2]
        } else {
            (sorted[n / 2 - 1] + sorted[n / 2]) / 2.0
        };
        Some(Self {
            mean,
            std: (ss / n as f64).sqrt(),
            median: Some(median),
            min: sorted[0],
            max: sorted[n - 1],
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spread_of_small_samples_by_hand() {
        // {1, 2, 4, 9}: mean 4, deviations −3 −2 0 5 → variance 38/4, median (2 + 4)/2.
        let s = Spread::of(&[4.0, 1.0, 9.0, 2.0]).unwrap();
        assert_eq!((s.mean, s.median, s.min, s.max), (4.0, Some(3.0), 1.0, 9.0));
        assert!((s.std - 9.5f64.sqrt()).abs() < 1e-15);
        let odd = Spread::of(&[5.0, -1.0, 2.0]).unwrap();
        assert_eq!(odd.median, Some(2.0));
        let one = Spread::of(&[7.5]).unwrap();
        assert_eq!(
            (one.mean, one.std, one.median, one.min, one.max),
            (7.5, 0.0, Some(7.5), 7.5, 7.5)
        );
        assert_eq!(Spread::of(&[]), None);
        assert_eq!(Spread::of(&[1.0, f64::NAN]), None);
    }

    #[test]
    fn a_spread_without_a_median_reads_and_writes_as_stored() {
        // The form cluster spreads were stored in before they carried the median.
        let old = r#"{"mean":2.5,"std":0.5,"min":2.0,"max":3.0}"#;
        let s: Spread = serde_json::from_str(old).unwrap();
        assert_eq!(s.median, None);
        assert_eq!((s.mean, s.std, s.min, s.max), (2.5, 0.5, 2.0, 3.0));
        assert_eq!(serde_json::to_string(&s).unwrap(), old);
        let new = Spread::of(&[2.0, 3.0]).unwrap();
        assert_eq!(
            serde_json::to_string(&new).unwrap(),
            r#"{"mean":2.5,"std":0.5,"median":2.5,"min":2.0,"max":3.0}"#
        );
    }
}
