//! Robust studies (`docs/optimization.md`, "Robust objectives"): every evaluation flies the same
//! N scenarios of a scenario set (common random numbers: the draw depends only on the set, N and
//! the scenario seed), its objectives are one statistic of the scenarios that flew, and its
//! violation grows with the failures beyond the tolerated fraction.

use std::fmt;

use serde::{Deserialize, Serialize};

use crate::error::StudyError;
use crate::evaluator::Evaluated;
use crate::scenarios::statistics::{check_alpha, cvar, tail_count};
use crate::scenarios::{MAX_SCENARIOS, ScenarioSet};

/// The statistic of a robust study's objectives over its scenarios (each objective minimised).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Statistic {
    /// The mean over the scenarios that flew, summed in scenario order.
    Mean,
    /// CVaR at α: the mean of the ⌈α·n⌉ largest values.
    Cvar(f64),
    /// The largest value.
    Worst,
}

impl Statistic {
    /// Parses `mean`, `cvar:ALPHA` (α in (0, 1]) or `worst`; errors name the field `robust`.
    pub fn parse(text: &str) -> Result<Self, StudyError> {
        let bad = |reason: String| StudyError::Setting {
            field: "robust",
            value: text.to_string(),
            reason,
        };
        match text.trim() {
            "mean" => Ok(Self::Mean),
            "worst" => Ok(Self::Worst),
            t => match t.strip_prefix("cvar:") {
                Some(a) => {
                    let alpha: f64 = a
                        .trim()
                        .parse()
                        .map_err(|_| bad(format!("CVaR alpha `{a}` is not a number")))?;
                    check_alpha(alpha).map_err(|e| bad(e.to_string()))?;
                    Ok(Self::Cvar(alpha))
                }
                None => Err(bad(
                    "expected mean, cvar:ALPHA (0 < ALPHA <= 1) or worst".into()
                )),
            },
        }
    }

    /// The statistic of `values` (scenario order; not empty).
    pub fn of(self, values: &[f64]) -> f64 {
        match self {
            Self::Mean => values.iter().sum::<f64>() / values.len() as f64,
            Self::Worst => values.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            Self::Cvar(alpha) => cvar(values, alpha).unwrap_or(f64::NAN),
        }
    }

    /// [`Self::of`] without allocating, for the running bound of a flight in progress
    /// ([`crate::pruning::RobustBound`]): CVaR sorts `values` in place. The same bits as
    /// [`Self::of`]: values equal under `total_cmp` are bit-identical, so an unstable sort
    /// gives the same sequence as the stable one of [`cvar`].
    pub fn of_in_place(self, values: &mut [f64]) -> f64 {
        match self {
            Self::Mean | Self::Worst => self.of(values),
            Self::Cvar(alpha) => {
                if values.is_empty() {
                    return f64::NAN;
                }
                values.sort_unstable_by(|a, b| b.total_cmp(a));
                let k = tail_count(alpha, values.len());
                values[..k].iter().sum::<f64>() / k as f64
            }
        }
    }
}

impl fmt::Display for Statistic {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Mean => write!(f, "mean"),
            Self::Worst => write!(f, "worst"),
            Self::Cvar(a) => write!(f, "cvar:{a}"),
        }
    }
}

impl Serialize for Statistic {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&self.to_string())
    }
}

impl<'de> Deserialize<'de> for Statistic {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let text = String::deserialize(d)?;
        Self::parse(&text).map_err(serde::de::Error::custom)
    }
}

/// What makes a study robust; stored in its configuration (the set whole, so a resume flies
/// the scenarios it started with wherever the set's file went).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobustSettings {
    /// What the user asked for: a built-in set's name or a set file.
    pub scenarios: String,
    pub set: ScenarioSet,
    /// The set's content hash ([`ScenarioSet::hash`]).
    pub set_sha256: String,
    pub scenario_count: usize,
    pub scenario_seed: u64,
    pub statistic: Statistic,
    /// The fraction of scenarios allowed to fail before the evaluation is infeasible.
    pub max_failure: f64,
}

/// `scenario_seed` when not given.
pub const DEFAULT_SCENARIO_SEED: u64 = 1;

impl RobustSettings {
    /// Settings for `set` (loaded from `source`), checked.
    pub fn new(
        source: &str,
        set: ScenarioSet,
        scenario_count: usize,
        scenario_seed: u64,
        statistic: Statistic,
        max_failure: Option<f64>,
    ) -> Result<Self, StudyError> {
        let settings = Self {
            scenarios: source.to_string(),
            set_sha256: set.hash(),
            set,
            scenario_count,
            scenario_seed,
            statistic,
            max_failure: max_failure.unwrap_or(0.0),
        };
        settings.validate()?;
        Ok(settings)
    }

    /// Checks the count, the tolerated failure fraction and the set's hash.
    pub fn validate(&self) -> Result<(), StudyError> {
        let bad = |field, value: String, reason: String| StudyError::Setting {
            field,
            value,
            reason,
        };
        if self.scenario_count == 0 || self.scenario_count > MAX_SCENARIOS {
            return Err(bad(
                "scenario_count",
                self.scenario_count.to_string(),
                format!("must be 1 to {MAX_SCENARIOS}"),
            ));
        }
        if !(0.0..=1.0).contains(&self.max_failure) {
            return Err(bad(
                "max_failure",
                self.max_failure.to_string(),
                "must be in [0, 1]".into(),
            ));
        }
        if let Statistic::Cvar(a) = self.statistic {
            check_alpha(a).map_err(|e| bad("robust", self.statistic.to_string(), e.to_string()))?;
        }
        if self.set.hash() != self.set_sha256 {
            return Err(bad(
                "scenarios",
                self.scenarios.clone(),
                format!("the stored set's hash is not {}", self.set_sha256),
            ));
        }
        Ok(())
    }
}

/// Where a request's `scenarios` is looked up.
pub enum SetSource<'a> {
    /// The command line: a built-in set's name or a set file.
    BuiltinOrFile,
    /// The API, which never reads a path it is sent: the name of a set the server offers
    /// (`offered` lists the names for the message; `get` gives the set of a name).
    Offered {
        offered: Vec<&'a str>,
        get: &'a dyn Fn(&str) -> Option<ScenarioSet>,
    },
}

/// The robust settings a request asks for (the command line's flags or the API's keys, named
/// as the API names them): `None` when none is given; `robust` is required with any of the
/// others. `sets` says what `scenarios` may name.
pub fn request(
    scenarios: Option<&str>,
    scenario_count: Option<usize>,
    scenario_seed: Option<u64>,
    robust: Option<&str>,
    max_failure: Option<f64>,
    sets: SetSource<'_>,
) -> Result<Option<RobustSettings>, StudyError> {
    let bad = |field, value: String, reason: String| StudyError::Setting {
        field,
        value,
        reason,
    };
    let Some(robust) = robust else {
        let given = [
            ("scenarios", scenarios.is_some()),
            ("scenario_count", scenario_count.is_some()),
            ("scenario_seed", scenario_seed.is_some()),
            ("max_failure", max_failure.is_some()),
        ];
        if let Some((field, _)) = given.iter().find(|(_, g)| *g) {
            return Err(bad(
                field,
                "given".into(),
                "only a robust study flies scenarios: give robust (mean, cvar:ALPHA or worst) too"
                    .into(),
            ));
        }
        return Ok(None);
    };
    let statistic = Statistic::parse(robust)?;
    let Some(count) = scenario_count else {
        return Err(bad(
            "scenario_count",
            "missing".into(),
            format!("a robust study needs the number of scenarios (1 to {MAX_SCENARIOS})"),
        ));
    };
    let source = scenarios.unwrap_or("lab");
    let set = match sets {
        SetSource::BuiltinOrFile => match ScenarioSet::builtin(source) {
            Some(set) => set,
            None => ScenarioSet::load(source),
        }
        .map_err(|e| bad("scenarios", source.to_string(), e.to_string()))?,
        SetSource::Offered { offered, get } => get(source).ok_or_else(|| {
            bad(
                "scenarios",
                source.to_string(),
                format!(
                    "expected the name of a scenario set this server offers ({}), not a path",
                    offered.join(", ")
                ),
            )
        })?,
    };
    RobustSettings::new(
        source,
        set,
        count,
        scenario_seed.unwrap_or(DEFAULT_SCENARIO_SEED),
        statistic,
        max_failure,
    )
    .map(Some)
}

/// One scenario of a robust evaluation, as stored.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScenarioRecord {
    pub scenario: usize,
    pub feasible: bool,
    /// (MSE_total m², E J) of a scenario that flew the whole track.
    pub objectives: Option<[f64; 2]>,
    /// 0 when it flew, the flight's graded violation when it failed.
    pub violation: f64,
    pub failure_reason: Option<String>,
}

impl ScenarioRecord {
    /// Scenario `scenario`'s record from its single-flight evaluation.
    pub fn of(scenario: usize, e: &Evaluated) -> Self {
        Self {
            scenario,
            feasible: e.outcome.objectives.is_some(),
            objectives: e.outcome.objectives,
            violation: e.outcome.violation,
            failure_reason: e.outcome.failure_reason.clone(),
        }
    }
}

/// The spread of a robust evaluation's scenarios, as the dashboard's whiskers draw it: per
/// objective the smallest and largest value over the scenarios that flew, and how many failed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ScenarioRange {
    pub flown: usize,
    pub failed: usize,
    /// `[min, max]` of MSE_total (m²) over the scenarios that flew; `None` when none flew.
    pub mse_total_m2: Option<[f64; 2]>,
    /// `[min, max]` of E (J) over the scenarios that flew; `None` when none flew.
    pub energy_j: Option<[f64; 2]>,
}

impl ScenarioRange {
    /// The range of `scenarios`; `None` for a single flight (no scenarios).
    pub fn of(scenarios: &[ScenarioRecord]) -> Option<Self> {
        if scenarios.is_empty() {
            return None;
        }
        let flown: Vec<[f64; 2]> = scenarios.iter().filter_map(|s| s.objectives).collect();
        let span = |k: usize| -> Option<[f64; 2]> {
            let mut values = flown.iter().map(|o| o[k]);
            let first = values.next()?;
            Some(values.fold([first, first], |[lo, hi], v| [lo.min(v), hi.max(v)]))
        };
        Some(Self {
            flown: flown.len(),
            failed: scenarios.len() - flown.len(),
            mse_total_m2: span(0),
            energy_j: span(1),
        })
    }
}

/// A robust evaluation's (objectives, violation, failure reason) from its scenarios in index
/// order. With failure fraction f and tolerance P: f <= P and at least one flight gives the
/// statistic of the flown scenarios and violation 0; otherwise violation = max(f − P, 0) +
/// (Σ violations of the failed scenarios) / N, which is > 0 because a failed flight's violation is.
pub fn reduce(
    statistic: Statistic,
    max_failure: f64,
    scenarios: &[ScenarioRecord],
) -> (Option<[f64; 2]>, f64, Option<String>) {
    let n = scenarios.len();
    let flown: Vec<[f64; 2]> = scenarios.iter().filter_map(|s| s.objectives).collect();
    let failed = n - flown.len();
    let fraction = failed as f64 / n as f64;
    if !flown.is_empty() && fraction <= max_failure {
        let column = |k: usize| -> Vec<f64> { flown.iter().map(|o| o[k]).collect() };
        let objectives = [statistic.of(&column(0)), statistic.of(&column(1))];
        return (Some(objectives), 0.0, None);
    }
    let graded: f64 = scenarios
        .iter()
        .filter(|s| s.objectives.is_none())
        .map(|s| s.violation)
        .sum::<f64>()
        / n as f64;
    let first = scenarios
        .iter()
        .find(|s| s.objectives.is_none())
        .map(|s| {
            format!(
                " (first: scenario {}: {})",
                s.scenario,
                s.failure_reason.as_deref().unwrap_or("failed")
            )
        })
        .unwrap_or_default();
    (
        None,
        (fraction - max_failure).max(0.0) + graded,
        Some(format!(
            "{failed} of {n} scenarios failed, more than max_failure {max_failure}{first}"
        )),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rec(i: usize, o: Option<[f64; 2]>, v: f64) -> ScenarioRecord {
        ScenarioRecord {
            scenario: i,
            feasible: o.is_some(),
            objectives: o,
            violation: v,
            failure_reason: o.is_none().then(|| "CoM error".to_string()),
        }
    }

    #[test]
    fn statistics_parse_and_reduce() {
        assert_eq!(Statistic::parse("mean").unwrap(), Statistic::Mean);
        assert_eq!(Statistic::parse("cvar:0.5").unwrap(), Statistic::Cvar(0.5));
        for bad in ["median", "cvar:0", "cvar:1.5", "cvar:x"] {
            let e = Statistic::parse(bad).unwrap_err().to_string();
            assert!(e.contains("robust"), "{e}");
        }
        let all = [
            rec(0, Some([1.0, 10.0]), 0.0),
            rec(1, Some([3.0, 40.0]), 0.0),
            rec(2, Some([2.0, 20.0]), 0.0),
            rec(3, Some([6.0, 30.0]), 0.0),
        ];
        assert_eq!(reduce(Statistic::Mean, 0.0, &all).0, Some([3.0, 25.0]));
        assert_eq!(reduce(Statistic::Worst, 0.0, &all).0, Some([6.0, 40.0]));
        // ⌈0.5 · 4⌉ = 2 worst.
        assert_eq!(reduce(Statistic::Cvar(0.5), 0.0, &all).0, Some([4.5, 35.0]));
        let mixed = [
            all[0].clone(),
            rec(1, None, 0.4),
            all[2].clone(),
            rec(3, None, 0.2),
        ];
        // Half failed: infeasible at P = 0 with 0.5 + (0.4 + 0.2) / 4.
        let (o, v, why) = reduce(Statistic::Mean, 0.0, &mixed);
        assert_eq!(o, None);
        assert!((v - 0.65).abs() < 1e-12, "{v}");
        assert!(why.unwrap().contains("2 of 4 scenarios failed"));
        // Tolerated at P = 0.5: the mean of the two that flew.
        assert_eq!(
            reduce(Statistic::Mean, 0.5, &mixed),
            (Some([1.5, 15.0]), 0.0, None)
        );
        // All failed, even at P = 1: infeasible, violation the graded part.
        let none = [rec(0, None, 0.3), rec(1, None, 0.1)];
        let (o, v, _) = reduce(Statistic::Mean, 1.0, &none);
        assert_eq!(o, None);
        assert!((v - 0.2).abs() < 1e-12, "{v}");
        // The whiskers' range: over the scenarios that flew only.
        let range = ScenarioRange::of(&mixed).unwrap();
        assert_eq!((range.flown, range.failed), (2, 2));
        assert_eq!(range.mse_total_m2, Some([1.0, 2.0]));
        assert_eq!(range.energy_j, Some([10.0, 20.0]));
        let range = ScenarioRange::of(&all).unwrap();
        assert_eq!(range.mse_total_m2, Some([1.0, 6.0]));
        assert_eq!(range.energy_j, Some([10.0, 40.0]));
        let range = ScenarioRange::of(&none).unwrap();
        assert_eq!((range.flown, range.failed, range.energy_j), (0, 2, None));
        assert_eq!(ScenarioRange::of(&[]), None);
    }
}
