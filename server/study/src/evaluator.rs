//! One evaluation of a study: a candidate (representative design + weight multipliers) in,
//! objectives or a failure out.

use jc_design::Workbench;
use jc_flight::{
    Diagnostics, FlightResult, FlightSettings, ObjectiveBound, Objectives, QpBackend,
    TimedDiagnostics, Timings, Track, WeightMultipliers, fly_with, fly_with_until,
};
use jc_model::DesignParams;
use jc_model::variation::Variation;
use jc_optimize::space::Genome;
use serde::{Deserialize, Serialize};

use crate::config::StudyConfig;
use crate::designs::Representative;
use crate::error::StudyError;
use crate::pruning::{PruneRule, PrunedBound, RobustBound};
use crate::robust::{RobustSettings, ScenarioRecord, reduce};
use crate::scenarios::stress::scenario_options;

/// Violation recorded for a flight that could not even start (trim or model failure): the
/// largest a flight can accumulate (whole track unflown, every QP failed; see `Diagnostics::violation`).
pub const NOT_STARTED_VIOLATION: f64 = 2.0;

/// Violation floor of a failed flight, so that a failure at the very end still counts as infeasible.
pub const MIN_FAILED_VIOLATION: f64 = 1e-9;

/// A design–controller pair to evaluate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Candidate {
    pub cluster: usize,
    pub design_id: u32,
    pub params: DesignParams,
    pub weights: WeightMultipliers,
}

impl Candidate {
    /// The candidate a genome stands for: gene 0 picks the representative, genes 1–8 are
    /// log10 weight multipliers.
    pub fn from_genome(genome: &Genome, representatives: &[Representative]) -> Option<Self> {
        let rep = representatives.get(genome.category(0)?)?;
        let mut weights = [0.0; 8];
        for (k, w) in weights.iter_mut().enumerate() {
            *w = 10f64.powf(genome.real(k + 1)?);
        }
        Some(Self {
            cluster: rep.cluster,
            design_id: rep.design_id,
            params: rep.params,
            weights: WeightMultipliers(weights),
        })
    }
}

/// What an evaluation gives, all of it deterministic: (MSE_total m², E J) for a success, only
/// a violation for a failure, and what the flight reported. The same candidate gives an equal
/// `Outcome` (compared as values) from the local pool and from a Slurm worker.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    pub objectives: Option<[f64; 2]>,
    /// 0 for a success, > 0 for a failure.
    pub violation: f64,
    /// Why the evaluation failed; shown in exports.
    pub failure_reason: Option<String>,
    /// The flight's own objectives and diagnostics; `None` when no flight was flown (it could
    /// not start, or the evaluator is not a flight).
    pub flight: Option<FlightOutcome>,
    /// Set when the flight was stopped because it could not survive selection
    /// ([`crate::pruning`]); `objectives` is then `None` and `violation` > 0, so that the
    /// database's rule holds (a row has objectives or a positive violation).
    pub pruned: Option<PrunedBound>,
    /// A robust evaluation's scenarios in index order ([`crate::robust`]); empty for a
    /// single flight.
    pub scenarios: Vec<ScenarioRecord>,
}

/// The deterministic part of a flown flight.
#[derive(Debug, Clone, PartialEq)]
pub struct FlightOutcome {
    /// Over the flown part; `None` when not one sample was taken.
    pub objectives: Option<Objectives>,
    pub diagnostics: Diagnostics,
}

impl Outcome {
    /// A successful evaluation.
    pub fn feasible(mse_total_m2: f64, energy_j: f64) -> Self {
        Self {
            objectives: Some([mse_total_m2, energy_j]),
            violation: 0.0,
            failure_reason: None,
            flight: None,
            pruned: None,
            scenarios: Vec::new(),
        }
    }

    /// A failed evaluation: no objective values, only its violation (> 0) and why.
    pub fn infeasible(violation: f64, failure_reason: impl Into<String>) -> Self {
        Self {
            objectives: None,
            violation,
            failure_reason: Some(failure_reason.into()),
            flight: None,
            pruned: None,
            scenarios: Vec::new(),
        }
    }

    /// A flight stopped because it could not survive selection: its lower bounds, no
    /// objectives, `violation` the fraction of the track it did not fly (at least
    /// [`MIN_FAILED_VIOLATION`]), and why.
    pub fn pruned(bound: PrunedBound, violation: f64, failure_reason: impl Into<String>) -> Self {
        Self {
            objectives: None,
            violation: violation.max(MIN_FAILED_VIOLATION),
            failure_reason: Some(failure_reason.into()),
            flight: None,
            pruned: Some(bound),
            scenarios: Vec::new(),
        }
    }
}

/// An outcome with how long its flight took: the timings are stored, never compared.
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluated {
    pub outcome: Outcome,
    pub timings: Option<Timings>,
}

impl From<Outcome> for Evaluated {
    fn from(outcome: Outcome) -> Self {
        Self {
            outcome,
            timings: None,
        }
    }
}

impl Evaluated {
    /// The diagnostics stored with the evaluation (JSON, see [`StoredDiagnostics`]).
    pub fn diagnostics_json(&self) -> String {
        let flight = self.outcome.flight.as_ref();
        let stored = StoredDiagnostics {
            failure_reason: self.outcome.failure_reason.clone(),
            objectives: flight.and_then(|f| f.objectives),
            flight: flight.map(|f| TimedDiagnostics {
                diagnostics: f.diagnostics.clone(),
                timings: self.timings.unwrap_or_default(),
            }),
        };
        // Through a `Value` so that the keys are sorted, as in every database written so far.
        serde_json::to_value(&stored)
            .unwrap_or(serde_json::Value::Null)
            .to_string()
    }

    /// An evaluation as stored: its row's objectives, violation and pruning bounds with its
    /// diagnostics JSON (also those of databases written before the outcomes were typed: the
    /// same shape).
    pub fn from_stored(
        objectives: Option<[f64; 2]>,
        violation: f64,
        pruned: Option<PrunedBound>,
        diagnostics_json: &str,
    ) -> Result<Self, serde_json::Error> {
        let stored: StoredDiagnostics = serde_json::from_str(diagnostics_json)?;
        let timings = stored.flight.as_ref().map(|f| f.timings);
        Ok(Self {
            outcome: Outcome {
                objectives,
                violation,
                failure_reason: stored.failure_reason,
                flight: stored.flight.map(|f| FlightOutcome {
                    objectives: stored.objectives,
                    diagnostics: f.diagnostics,
                }),
                pruned,
                scenarios: Vec::new(),
            },
            timings,
        })
    }
}

/// The diagnostics JSON of a stored evaluation: `{"failure_reason", "objectives", "flight"}`,
/// `objectives` the flight's [`Objectives`] and `flight` its [`TimedDiagnostics`] (both `null`
/// when it did not start).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StoredDiagnostics {
    #[serde(default)]
    pub failure_reason: Option<String>,
    #[serde(default)]
    pub objectives: Option<Objectives>,
    #[serde(default)]
    pub flight: Option<TimedDiagnostics>,
}

/// Evaluates candidates; must be deterministic (the same candidate always gives the same
/// objectives and violation) for studies to resume identically.
pub trait Evaluator: Sync {
    /// Evaluates one candidate.
    fn evaluate(&self, candidate: &Candidate) -> Evaluated;

    /// Evaluates one candidate, stopping as soon as `rule` proves it cannot survive selection
    /// (then a [`Outcome::pruned`]); must be deterministic too. By default the candidate is
    /// evaluated in full (an evaluator without running bounds prunes nothing).
    fn evaluate_pruned(&self, candidate: &Candidate, rule: &PruneRule) -> Evaluated {
        let _ = rule;
        self.evaluate(candidate)
    }
}

/// The real evaluation: realise the representative design and fly it along the study's track
/// with the MPC at the candidate's weights.
pub struct FlightEvaluator {
    variation: Variation,
    track: Track,
    mpc_period_s: f64,
    backend: QpBackend,
    options: jc_flight::FlightOptions,
    /// A robust study's scenarios and the flight options they fly (the set's plant jet).
    robust: Option<(RobustSettings, jc_flight::FlightOptions)>,
}

impl FlightEvaluator {
    /// The evaluator of a study configuration on the study's robot.
    pub fn new(config: &StudyConfig, robot: &Workbench) -> Result<Self, StudyError> {
        Ok(Self {
            variation: robot.variation().clone(),
            track: config.track.clone(),
            mpc_period_s: config.mpc_period_s,
            backend: config.qp_backend,
            options: config.flight_options.clone(),
            // `lab` flies the lab's network when the study has one (its `jet_nn`).
            robust: config.robust.as_ref().map(|r| {
                let network = config.flight_options.jet_nn.as_deref();
                let (options, _) = scenario_options(&r.set, &config.flight_options, network);
                (r.clone(), options)
            }),
        })
    }

    /// Flies a candidate, with a replay log at `log_rate_hz` if given.
    pub fn fly(
        &self,
        candidate: &Candidate,
        log_rate_hz: Option<f64>,
    ) -> Result<FlightResult, StudyError> {
        let robot = self.variation.realise(&candidate.params)?;
        Ok(fly_with(
            &robot,
            &self.settings(candidate, log_rate_hz),
            self.backend,
        )?)
    }

    /// The flight settings of a candidate: the whole track at the study's MPC period.
    pub fn settings(&self, candidate: &Candidate, log_rate_hz: Option<f64>) -> FlightSettings {
        FlightSettings {
            track: self.track.clone(),
            weights: candidate.weights,
            mpc_period_s: self.mpc_period_s,
            log_rate_hz,
            push: None,
            duration_s: None,
            options: self.options.clone(),
            perturbation: Default::default(),
        }
    }
}

impl FlightEvaluator {
    /// Flies a candidate to its outcome, stopped early when `rule` proves it cannot survive.
    fn outcome(&self, candidate: &Candidate, rule: Option<&PruneRule>) -> Evaluated {
        // The messages of a flight that cannot start are the batch worker's, so both executors
        // store the same diagnostics.
        let robot = match self.variation.realise(&candidate.params) {
            Ok(r) => r,
            Err(e) => return not_started(&format!("design: {e}")),
        };
        if let Some((robust, options)) = &self.robust {
            return self.robust_outcome(candidate, &robot, robust, options, rule);
        }
        let mut stopped: Option<ObjectiveBound> = None;
        let settings = self.settings(candidate, None);
        let flown = match rule {
            None => fly_with(&robot, &settings, self.backend),
            Some(rule) => fly_with_until(&robot, &settings, self.backend, |b| {
                let stop = rule.cannot_survive([b.mse_total_m2, b.energy_j]);
                if stop {
                    stopped = Some(*b);
                }
                stop
            }),
        };
        match (flown, stopped) {
            (Ok(r), Some(b)) => {
                pruned_outcome(&b, self.track.end_time_s(), r.diagnostics, r.timings)
            }
            (Ok(r), None) => flight_outcome(r.objectives, r.diagnostics, r.timings),
            (Err(e), _) => not_started(&e.to_string()),
        }
    }
}

impl FlightEvaluator {
    /// Flies every scenario of a robust study and reduces them ([`reduce`]). Without a pruning
    /// rule the scenarios fly in parallel, collected in index order, so the outcome does not
    /// depend on which finished first; with one they fly in index order on this thread, so
    /// that the running bound ([`RobustBound`]) and with it the stop are a function of the
    /// candidate and the rule alone (`docs/optimization.md`, "Exact pruning of robust
    /// evaluations").
    fn robust_outcome(
        &self,
        candidate: &Candidate,
        robot: &jc_model::Robot,
        robust: &RobustSettings,
        options: &jc_flight::FlightOptions,
        rule: Option<&PruneRule>,
    ) -> Evaluated {
        use rayon::prelude::*;
        let drawn = match crate::scenarios::draw(
            &robust.set,
            robust.scenario_count,
            robust.scenario_seed,
            robot,
        ) {
            Ok(d) => d,
            Err(e) => return not_started(&format!("scenarios: {e}")),
        };
        let base = self.settings(candidate, None);
        let settings_of = |perturbation| FlightSettings {
            options: options.clone(),
            perturbation,
            ..base.clone()
        };
        let fly_one = |i: usize, perturbation| {
            let e = match fly_with(robot, &settings_of(perturbation), self.backend) {
                Ok(r) => flight_outcome(r.objectives, r.diagnostics, r.timings),
                Err(e) => not_started(&e.to_string()),
            };
            ScenarioRecord::of(i, &e)
        };
        let scenarios: Vec<ScenarioRecord> = match rule {
            None => drawn
                .into_par_iter()
                .enumerate()
                .map(|(i, p)| fly_one(i, p))
                .collect(),
            Some(rule) => {
                let mut bound =
                    RobustBound::new(robust.statistic, robust.max_failure, robust.scenario_count);
                let mut records = Vec::with_capacity(drawn.len());
                // Simulated time flown over the scenarios so far (s).
                let mut flown_s = 0.0;
                for (i, perturbation) in drawn.into_iter().enumerate() {
                    // Before a scenario starts, its running bound is 0.
                    if let Some(b) = bound.bound(None).filter(|b| rule.cannot_survive(*b)) {
                        return self.robust_pruned(robust, records, b, flown_s, None);
                    }
                    let mut stopped: Option<([f64; 2], ObjectiveBound)> = None;
                    let flown =
                        fly_with_until(robot, &settings_of(perturbation), self.backend, |b| {
                            let stop = bound
                                .bound(Some([b.mse_total_m2, b.energy_j]))
                                .filter(|s| rule.cannot_survive(*s));
                            if let Some(s) = stop {
                                stopped = Some((s, *b));
                            }
                            stop.is_some()
                        });
                    let e = match (flown, stopped) {
                        (Ok(_), Some((s, at))) => {
                            return self.robust_pruned(robust, records, s, flown_s, Some((i, at)));
                        }
                        (Ok(r), None) => {
                            flown_s += r.diagnostics.flown_s;
                            flight_outcome(r.objectives, r.diagnostics, r.timings)
                        }
                        (Err(e), _) => not_started(&e.to_string()),
                    };
                    bound.push(e.outcome.objectives);
                    records.push(ScenarioRecord::of(i, &e));
                }
                records
            }
        };
        let (objectives, violation, failure_reason) =
            reduce(robust.statistic, robust.max_failure, &scenarios);
        Outcome {
            objectives,
            violation,
            failure_reason,
            flight: None,
            pruned: None,
            scenarios,
        }
        .into()
    }

    /// A robust evaluation stopped because its statistic's bound `bound` is dominated by every
    /// parent: the scenarios done (`done`, `flown_s` of simulated time), and `stopped_in`, the
    /// scenario in flight with its running bound at the stop (`None` when the stop came
    /// between scenarios). Its violation is the unflown fraction of the N scenarios' time.
    fn robust_pruned(
        &self,
        robust: &RobustSettings,
        mut done: Vec<ScenarioRecord>,
        bound: [f64; 2],
        flown_s: f64,
        stopped_in: Option<(usize, ObjectiveBound)>,
    ) -> Evaluated {
        let track_s = self.track.end_time_s();
        let n = robust.scenario_count;
        let mut flown_s = flown_s;
        let place = match stopped_in {
            Some((i, at)) => {
                flown_s += at.time_s;
                done.push(ScenarioRecord {
                    scenario: i,
                    feasible: false,
                    objectives: None,
                    violation: (1.0 - (at.time_s / track_s).min(1.0)).max(MIN_FAILED_VIOLATION),
                    failure_reason: Some(format!(
                        "pruned at t = {:.1} s (MSE_total >= {:.6} m², E >= {:.1} J)",
                        at.time_s, at.mse_total_m2, at.energy_j
                    )),
                });
                format!("in scenario {i} at t = {:.1} s", at.time_s)
            }
            None => format!("before scenario {}", done.len()),
        };
        let reason = format!(
            "pruned {place}: the {} over {n} scenarios is dominated by every parent \
             (MSE_total >= {:.6} m², E >= {:.1} J)",
            robust.statistic, bound[0], bound[1]
        );
        let total_s = track_s * n as f64;
        let mut outcome = Outcome::pruned(
            PrunedBound {
                mse_total_m2: bound[0],
                energy_j: bound[1],
                flown_s,
            },
            1.0 - (flown_s / total_s).min(1.0),
            reason,
        );
        outcome.scenarios = done;
        outcome.into()
    }
}

impl Evaluator for FlightEvaluator {
    fn evaluate(&self, candidate: &Candidate) -> Evaluated {
        self.outcome(candidate, None)
    }

    fn evaluate_pruned(&self, candidate: &Candidate, rule: &PruneRule) -> Evaluated {
        self.outcome(candidate, Some(rule))
    }
}

/// The outcome of a flight pruned at `bound` on a track of `track_s`: the bounds and flown
/// time, the flight's diagnostics, and no objectives (those of the flown part are not the
/// flight's, so none are stored).
pub fn pruned_outcome(
    bound: &ObjectiveBound,
    track_s: f64,
    diagnostics: Diagnostics,
    timings: Timings,
) -> Evaluated {
    let reason = format!(
        "pruned at t = {:.1} s: dominated by every parent (MSE_total >= {:.6} m², E >= {:.1} J)",
        bound.time_s, bound.mse_total_m2, bound.energy_j
    );
    let mut outcome = Outcome::pruned(
        PrunedBound {
            mse_total_m2: bound.mse_total_m2,
            energy_j: bound.energy_j,
            flown_s: bound.time_s,
        },
        1.0 - (bound.time_s / track_s).min(1.0),
        reason,
    );
    outcome.flight = Some(FlightOutcome {
        objectives: None,
        diagnostics,
    });
    Evaluated {
        outcome,
        timings: Some(timings),
    }
}

/// The outcome of a flight that could not start (`why`: the trim or model error).
///
/// Both executors go through here and [`flight_outcome`]: the local one with the flight's own
/// values, the Slurm one with those read back from the worker's results file, which
/// round-trip bit for bit (serde_json with `float_roundtrip`), so a candidate gets an equal
/// outcome from either.
pub fn not_started(why: &str) -> Evaluated {
    Outcome::infeasible(
        NOT_STARTED_VIOLATION,
        format!("flight did not start: {why}"),
    )
    .into()
}

/// The outcome of a flown flight: feasible with (MSE_total, E) when the flight says so and
/// both objectives are finite, else infeasible with the flight's violation.
pub fn flight_outcome(
    objectives: Option<Objectives>,
    diagnostics: Diagnostics,
    timings: Timings,
) -> Evaluated {
    let finite = objectives
        .filter(|o| o.mse_total_m2.is_finite() && o.energy_j.is_finite())
        .map(|o| [o.mse_total_m2, o.energy_j]);
    let failure_reason = if !diagnostics.feasible {
        Some(
            diagnostics
                .failure_reason
                .clone()
                .unwrap_or_else(|| "flight failed".into()),
        )
    } else if finite.is_none() {
        Some("flight gave no finite objectives".to_string())
    } else {
        None
    };
    let violation = match (&failure_reason, finite) {
        (None, Some(_)) => 0.0,
        // A non-finite violation counts as the worst.
        _ if diagnostics.violation.is_finite() => diagnostics.violation.max(MIN_FAILED_VIOLATION),
        _ => NOT_STARTED_VIOLATION,
    };
    Evaluated {
        outcome: Outcome {
            objectives: finite.filter(|_| failure_reason.is_none()),
            violation,
            failure_reason,
            flight: Some(FlightOutcome {
                objectives,
                diagnostics,
            }),
            pruned: None,
            scenarios: Vec::new(),
        },
        timings: Some(timings),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A failed flight's diagnostics as a database written before the outcomes were typed
    /// stores them (`study run --preset paper-50 --k 5 --population 8 --generations 2 --track
    /// short --seed 4`).
    const STORED: &str = r#"{"failure_reason":"CoM error 2.51 m above 2.5 m at t = 9.70 s","flight":{"failure_reason":"CoM error 2.51 m above 2.5 m at t = 9.70 s","feasible":false,"flown_s":9.700000000000001,"joint_limit_hits":1310,"linearisation_s":0.3669675850000001,"max_com_error_m":2.5112835550185344,"max_solve_s":0.139822527,"mean_solve_s":0.006379262907731964,"mean_thrust_n":182.20460090347274,"peak_thrust_n":219.73022533708757,"physics_s":1.2978452899999986,"qp_failures":0,"qp_s":13.266789243999993,"qp_solves":1940,"realtime_factor":0.6495607254990137,"throttle_limit_s":1.7999999999999836,"violation":0.3533333333333333,"wall_s":14.933168862},"objectives":{"energy_j":2438.7980618324286,"mse_m2":[0.08788630184125758,0.000051028031330930594,0.15135339390764985],"mse_total_m2":0.17501958319730063,"samples":97}}"#;

    #[test]
    fn stored_diagnostics_of_existing_databases_read_typed_and_write_back_unchanged() {
        let e = Evaluated::from_stored(None, 0.3533333333333333, None, STORED).unwrap();
        let flight = e.outcome.flight.as_ref().unwrap();
        assert!(!flight.diagnostics.feasible);
        assert_eq!(flight.diagnostics.qp_solves, 1940);
        assert_eq!(flight.diagnostics.joint_limit_hits, 1310);
        assert_eq!(flight.objectives.unwrap().samples, 97);
        assert_eq!(
            e.outcome.failure_reason.as_deref(),
            Some("CoM error 2.51 m above 2.5 m at t = 9.70 s")
        );
        assert_eq!(e.timings.unwrap().wall_s, 14.933168862);
        // The same bytes back: every float round-trips and the keys keep their order.
        assert_eq!(e.diagnostics_json(), STORED);
        // And it is what the flight's own values give.
        let again = flight_outcome(
            flight.objectives,
            flight.diagnostics.clone(),
            e.timings.unwrap(),
        );
        assert_eq!(again, e);
    }

    #[test]
    fn a_flight_that_did_not_start_is_stored_with_null_flight_and_objectives() {
        let e = not_started("design: no trim");
        assert_eq!(e.outcome.violation, NOT_STARTED_VIOLATION);
        let json = e.diagnostics_json();
        assert_eq!(
            json,
            r#"{"failure_reason":"flight did not start: design: no trim","flight":null,"objectives":null}"#
        );
        let back = Evaluated::from_stored(None, NOT_STARTED_VIOLATION, None, &json).unwrap();
        assert_eq!(back, e);
        // Synthetic evaluators of older test databases stored only a reason.
        let old =
            Evaluated::from_stored(None, 0.5, None, r#"{"failure_reason": "synthetic"}"#).unwrap();
        assert_eq!(old.outcome, Outcome::infeasible(0.5, "synthetic"));
    }

    #[test]
    fn a_pruned_flight_keeps_its_bounds_and_diagnostics_through_the_store() {
        let flown = Evaluated::from_stored(None, 0.3533333333333333, None, STORED).unwrap();
        let flight = flown.outcome.flight.unwrap();
        let bound = ObjectiveBound {
            time_s: 6.0,
            mse_total_m2: 0.0125,
            energy_j: 1500.0,
        };
        let e = pruned_outcome(
            &bound,
            15.0,
            flight.diagnostics.clone(),
            flown.timings.unwrap(),
        );
        let p = e.outcome.pruned.unwrap();
        assert_eq!(
            (p.mse_total_m2, p.energy_j, p.flown_s),
            (0.0125, 1500.0, 6.0)
        );
        // The unflown 9 s of 15 s, within rounding of 1 − 6/15.
        assert!(
            (e.outcome.violation - 0.6).abs() < 1e-15,
            "{}",
            e.outcome.violation
        );
        assert_eq!(e.outcome.objectives, None);
        let reason = e.outcome.failure_reason.clone().unwrap();
        assert!(reason.starts_with("pruned at t = 6.0 s"), "{reason}");
        // Stored: the reason, the flown part's diagnostics, no objectives; read back with the
        // row's bounds, the same outcome.
        let json = e.diagnostics_json();
        let v: serde_json::Value = serde_json::from_str(&json).unwrap();
        assert!(v["objectives"].is_null());
        assert_eq!(v["flight"]["qp_solves"], 1940);
        let back = Evaluated::from_stored(None, e.outcome.violation, Some(p), &json).unwrap();
        assert_eq!(back, e);
    }
}
