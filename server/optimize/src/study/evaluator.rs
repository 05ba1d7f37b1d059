//! One evaluation of a study: a candidate (representative design + weight multipliers) in,
//! objectives or a failure out.

use jc_flight::evaluate::{QpBackend, fly_with};
use jc_flight::flight::{FlightResult, FlightSettings};
use jc_flight::mpc::weights::WeightMultipliers;
use jc_flight::trajectory::Track;
use jc_model::DesignParams;
use jc_model::variation::{Variation, VariationSpec};
use serde::{Deserialize, Serialize};

use crate::space::Genome;
use crate::study::config::StudyConfig;
use crate::study::designs::Representative;
use crate::study::error::StudyError;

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
}

impl Outcome {
    /// A successful evaluation.
    pub fn feasible(mse_total_m2: f64, energy_j: f64, diagnostics: serde_json::Value) -> Self {
        Self {
            objectives: Some([mse_total_m2, energy_j]),
            violation: 0.0,
            diagnostics,
        }
    }

    /// A failed evaluation: no objective values, only its violation (> 0).
    pub fn infeasible(violation: f64, diagnostics: serde_json::Value) -> Self {
        Self {
            objectives: None,
            violation,
            diagnostics,
        }
    }
}

/// Evaluates candidates; must be deterministic (the same candidate always gives the same
/// objectives and violation) for studies to resume identically.
pub trait Evaluator: Sync {
    /// Evaluates one candidate.
    fn evaluate(&self, candidate: &Candidate) -> Outcome;
}

/// Diagnostics stored with a flight evaluation.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct FlightDiagnostics {
    failure_reason: Option<String>,
    objectives: Option<jc_flight::objectives::Objectives>,
    flight: Option<jc_flight::flight::Diagnostics>,
}

/// The real evaluation: realise the representative design and fly it along the study's track
/// with the MPC at the candidate's weights.
pub struct FlightEvaluator {
    variation: Variation,
    track: Track,
    mpc_period_s: f64,
    backend: QpBackend,
}

impl FlightEvaluator {
    /// The evaluator of a study configuration.
    pub fn new(config: &StudyConfig) -> Result<Self, StudyError> {
        let base = jc_model::builtin::ironcub_mk3();
        Ok(Self {
            variation: Variation::new(&base, &VariationSpec::ironcub_mk3())?,
            track: config.track.clone(),
            mpc_period_s: config.mpc_period_s,
            backend: config.qp_backend,
        })
    }

    /// Flies a candidate, with a replay log at `log_rate_hz` if given.
    pub fn fly(
        &self,
        candidate: &Candidate,
        log_rate_hz: Option<f64>,
    ) -> Result<FlightResult, StudyError> {
        let robot = self.variation.realise(&candidate.params)?;
        let settings = FlightSettings {
            track: self.track.clone(),
            weights: candidate.weights,
            mpc_period_s: self.mpc_period_s,
            log_rate_hz,
            push: None,
            duration_s: None,
        };
        Ok(fly_with(&robot, &settings, self.backend)?)
    }
}

impl Evaluator for FlightEvaluator {
    fn evaluate(&self, candidate: &Candidate) -> Outcome {
        let result = match self.fly(candidate, None) {
            Ok(r) => r,
            Err(e) => {
                let diag = FlightDiagnostics {
                    failure_reason: Some(format!("flight did not start: {e}")),
                    objectives: None,
                    flight: None,
                };
                return Outcome::infeasible(NOT_STARTED_VIOLATION, to_json(&diag));
            }
        };
        let d = result.diagnostics;
        let objectives = result.objectives;
        let finite = objectives
            .as_ref()
            .is_some_and(|o| o.mse_total_m2.is_finite() && o.energy_j.is_finite());
        let failure_reason = if !d.feasible {
            d.failure_reason.clone().or(Some("flight failed".into()))
        } else if !finite {
            Some("flight gave no finite objectives".into())
        } else {
            None
        };
        let violation = d.violation;
        let diag = to_json(&FlightDiagnostics {
            failure_reason: failure_reason.clone(),
            objectives,
            flight: Some(d),
        });
        match (failure_reason, objectives) {
            (None, Some(o)) => Outcome::feasible(o.mse_total_m2, o.energy_j, diag),
            _ => Outcome::infeasible(
                if violation.is_finite() {
                    violation.max(MIN_FAILED_VIOLATION)
                } else {
                    NOT_STARTED_VIOLATION
                },
                diag,
            ),
        }
    }
}

fn to_json<T: Serialize>(value: &T) -> serde_json::Value {
    // Serialising plain structs of numbers and strings cannot fail; NaN becomes null.
    serde_json::to_value(value).unwrap_or(serde_json::Value::Null)
}
