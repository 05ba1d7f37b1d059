//! One evaluation of a study: a candidate (representative design + weight multipliers) in,
//! objectives or a failure out.

use jc_design::Workbench;
use jc_flight::flight::{FlightResult, FlightSettings};
use jc_flight::mpc::weights::WeightMultipliers;
use jc_flight::objectives::ObjectiveBound;
use jc_flight::qp::{QpBackend, fly_with, fly_with_until};
use jc_flight::trajectory::Track;
use jc_model::DesignParams;
use jc_model::variation::Variation;
use jc_optimize::space::Genome;
use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::config::StudyConfig;
use crate::designs::Representative;
use crate::error::StudyError;
use crate::pruning::{PruneRule, PrunedBound};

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

/// What an evaluation gives: (MSE_total m², E J) for a success, only a violation for a failure.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Outcome {
    pub objectives: Option<[f64; 2]>,
    pub violation: f64,
    /// Stored as the evaluation's diagnostics; a top-level `failure_reason` string is shown in exports.
    pub diagnostics: serde_json::Value,
    /// Set when the flight was stopped because it could not survive selection
    /// ([`crate::pruning`]); `objectives` is then `None` and `violation` > 0, so that the
    /// database's rule holds (a row has objectives or a positive violation).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pruned: Option<PrunedBound>,
}

impl Outcome {
    /// A successful evaluation.
    pub fn feasible(mse_total_m2: f64, energy_j: f64, diagnostics: serde_json::Value) -> Self {
        Self {
            objectives: Some([mse_total_m2, energy_j]),
            violation: 0.0,
            diagnostics,
            pruned: None,
        }
    }

    /// A failed evaluation: no objective values, only its violation (> 0).
    pub fn infeasible(violation: f64, diagnostics: serde_json::Value) -> Self {
        Self {
            objectives: None,
            violation,
            diagnostics,
            pruned: None,
        }
    }

    /// A flight stopped because it could not survive selection: its lower bounds, no
    /// objectives, and `violation` the fraction of the track it did not fly (at least
    /// [`MIN_FAILED_VIOLATION`]).
    pub fn pruned(bound: PrunedBound, violation: f64, diagnostics: serde_json::Value) -> Self {
        Self {
            objectives: None,
            violation: violation.max(MIN_FAILED_VIOLATION),
            diagnostics,
            pruned: Some(bound),
        }
    }
}

/// Evaluates candidates; must be deterministic (the same candidate always gives the same
/// objectives and violation) for studies to resume identically.
pub trait Evaluator: Sync {
    /// Evaluates one candidate.
    fn evaluate(&self, candidate: &Candidate) -> Outcome;

    /// Evaluates one candidate, stopping as soon as `rule` proves it cannot survive selection
    /// (then a [`Outcome::pruned`]); must be deterministic too. By default the candidate is
    /// evaluated in full (an evaluator without running bounds prunes nothing).
    fn evaluate_pruned(&self, candidate: &Candidate, rule: &PruneRule) -> Outcome {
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
    options: jc_flight::options::FlightOptions,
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
    fn settings(&self, candidate: &Candidate, log_rate_hz: Option<f64>) -> FlightSettings {
        FlightSettings {
            track: self.track.clone(),
            weights: candidate.weights,
            mpc_period_s: self.mpc_period_s,
            log_rate_hz,
            push: None,
            duration_s: None,
            options: self.options.clone(),
        }
    }
}

impl FlightEvaluator {
    /// Flies a candidate to its outcome, stopped early when `rule` proves it cannot survive.
    fn outcome(&self, candidate: &Candidate, rule: Option<&PruneRule>) -> Outcome {
        // The messages of a flight that cannot start are the batch worker's
        // (`jc_flight::evaluate::evaluate_one`), so both executors store the same diagnostics.
        let robot = match self.variation.realise(&candidate.params) {
            Ok(r) => r,
            Err(e) => {
                return flight_outcome(Some(&format!("design: {e}")), &Value::Null, &Value::Null);
            }
        };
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
                pruned_outcome(&b, self.track.end_time_s(), &to_json(&r.diagnostics))
            }
            (Ok(r), None) => {
                flight_outcome(None, &to_json(&r.objectives), &to_json(&r.diagnostics))
            }
            (Err(e), _) => flight_outcome(Some(&e.to_string()), &Value::Null, &Value::Null),
        }
    }
}

impl Evaluator for FlightEvaluator {
    fn evaluate(&self, candidate: &Candidate) -> Outcome {
        self.outcome(candidate, None)
    }

    fn evaluate_pruned(&self, candidate: &Candidate, rule: &PruneRule) -> Outcome {
        self.outcome(candidate, Some(rule))
    }
}

/// The outcome of a flight pruned at `bound` on a track of `track_s`: the bounds and flown
/// time, the flight's diagnostics, and no objectives (those of the flown part are not the
/// flight's).
pub fn pruned_outcome(bound: &ObjectiveBound, track_s: f64, flight: &Value) -> Outcome {
    let reason = format!(
        "pruned at t = {:.1} s: dominated by every parent (MSE_total >= {:.6} m², E >= {:.1} J)",
        bound.time_s, bound.mse_total_m2, bound.energy_j
    );
    Outcome::pruned(
        PrunedBound {
            mse_total_m2: bound.mse_total_m2,
            energy_j: bound.energy_j,
            flown_s: bound.time_s,
        },
        1.0 - (bound.time_s / track_s).min(1.0),
        diagnostics_json(Some(reason), Value::Null, flight.clone()),
    )
}

/// The outcome of a flight given as JSON: `objectives` a serialised
/// `Option<jc_flight::objectives::Objectives>`, `flight` a serialised
/// `jc_flight::flight::Diagnostics`, and `not_started` why the flight could not start.
///
/// Both executors go through here: the local one with the flight's own values, the Slurm one
/// with the worker's results file, so a candidate gets the same stored outcome from either.
/// Working on JSON is what makes that exact: a non-finite number is `null` in both (serde_json
/// writes it so), and finite ones round-trip bit for bit.
pub fn flight_outcome(not_started: Option<&str>, objectives: &Value, flight: &Value) -> Outcome {
    if let Some(e) = not_started {
        let diag = diagnostics_json(
            Some(format!("flight did not start: {e}")),
            Value::Null,
            Value::Null,
        );
        return Outcome::infeasible(NOT_STARTED_VIOLATION, diag);
    }
    let number = |v: &Value, key: &str| v.get(key).and_then(Value::as_f64);
    let mse = number(objectives, "mse_total_m2");
    let energy = number(objectives, "energy_j");
    let feasible = flight.get("feasible").and_then(Value::as_bool) == Some(true);
    let failure_reason = if !feasible {
        Some(
            flight
                .get("failure_reason")
                .and_then(Value::as_str)
                .unwrap_or("flight failed")
                .to_string(),
        )
    } else if mse.is_none() || energy.is_none() {
        Some("flight gave no finite objectives".to_string())
    } else {
        None
    };
    // A non-finite violation was written as null.
    let violation = number(flight, "violation");
    let diag = diagnostics_json(failure_reason.clone(), objectives.clone(), flight.clone());
    match (failure_reason, mse.zip(energy)) {
        (None, Some((mse, energy))) => Outcome::feasible(mse, energy, diag),
        _ => Outcome::infeasible(
            violation.map_or(NOT_STARTED_VIOLATION, |v| v.max(MIN_FAILED_VIOLATION)),
            diag,
        ),
    }
}

/// Diagnostics stored with a flight evaluation: `{failure_reason, objectives, flight}`.
fn diagnostics_json(failure_reason: Option<String>, objectives: Value, flight: Value) -> Value {
    let mut map = serde_json::Map::new();
    map.insert(
        "failure_reason".into(),
        failure_reason.map_or(Value::Null, Value::String),
    );
    map.insert("objectives".into(), objectives);
    map.insert("flight".into(), flight);
    Value::Object(map)
}

fn to_json<T: Serialize>(value: &T) -> Value {
    // Serialising plain structs of numbers and strings cannot fail; NaN becomes null.
    serde_json::to_value(value).unwrap_or(Value::Null)
}
