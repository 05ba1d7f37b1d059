//! The files a Slurm array task reads and writes: one `jetcodesign evaluate --batch` request
//! per candidate (formats in `jc_flight::evaluate`), and the mapping of its results back to
//! outcomes. The worker flies the same code with the same settings as the in-process
//! [`FlightEvaluator`](crate::FlightEvaluator), and both go through
//! [`flight_outcome`], so a candidate gets a bit-identical outcome from either.

use std::collections::BTreeMap;

use jc_flight::evaluate::{DesignSpec, EvaluationRequest, EvaluationSettings, TrackSource};
use jc_flight::mpc::weights::WEIGHT_NAMES;
use jc_flight::trajectory::{Track, TrackSpec};
use serde_json::Value;

use crate::config::StudyConfig;
use crate::error::StudyError;
use crate::evaluator::{Candidate, Outcome, flight_outcome};

/// How a study's candidates are written as batch requests.
#[derive(Debug, Clone)]
pub struct BatchSpec {
    track: TrackSpec,
    settings: EvaluationSettings,
}

/// The label of evaluation `index` of a generation, echoed by the worker in its result.
pub fn label(study: i64, generation: u64, index: usize) -> String {
    format!("study {study} generation {generation} index {index}")
}

impl BatchSpec {
    /// The batch form of a study's flight settings, checked to give back exactly the track and
    /// MPC period the study flies (the worker reads milliseconds and divides by 1000).
    pub fn new(config: &StudyConfig, study: i64) -> Result<Self, StudyError> {
        let period_s = config.mpc_period_s;
        let ms = period_s * 1e3;
        let mpc_period_ms = [ms, ms.next_up(), ms.next_down()]
            .into_iter()
            .find(|m| *m / 1000.0 == period_s)
            .ok_or_else(|| StudyError::Slurm {
                study,
                message: format!(
                    "the MPC period {period_s} s has no millisecond value that the batch worker turns back into exactly {period_s} s"
                ),
            })?;
        let spec = Self {
            track: config.track.spec().clone(),
            settings: EvaluationSettings {
                mpc_period_ms,
                qp: config.qp_backend,
                duration_s: None,
                jet_plant: config.flight_options.jet_plant,
                jet_nn: config.flight_options.jet_nn.clone(),
                mpc_model: config.flight_options.mpc_model,
            },
        };
        // The worker rebuilds the track from its JSON spec: it must be the study's track.
        let text = serde_json::to_string(&spec.track).map_err(StudyError::json("track spec"))?;
        let back: TrackSpec =
            serde_json::from_str(&text).map_err(StudyError::json("track spec"))?;
        let rebuilt = Track::from_spec(back, "inline track")?;
        if rebuilt != config.track {
            return Err(StudyError::Slurm {
                study,
                message: format!(
                    "track '{}' does not survive its JSON form unchanged",
                    config.track.name()
                ),
            });
        }
        Ok(spec)
    }

    /// The request flying `candidate`.
    pub fn request(&self, label: String, candidate: &Candidate) -> EvaluationRequest {
        EvaluationRequest {
            label: Some(label),
            design: DesignSpec::Identified {
                id: candidate.design_id,
                params: candidate.params,
            },
            weights: weights_by_name(&candidate.weights.0),
            track: TrackSource::Inline(self.track.clone()),
            settings: self.settings.clone(),
        }
    }

    /// A batch file's text: `{"requests": [...]}`.
    pub fn batch_text(&self, requests: &[EvaluationRequest]) -> Result<String, StudyError> {
        serde_json::to_string(&serde_json::json!({ "requests": requests }))
            .map_err(StudyError::json("batch"))
    }
}

fn weights_by_name(weights: &[f64; 8]) -> BTreeMap<String, f64> {
    WEIGHT_NAMES
        .iter()
        .zip(weights)
        .map(|(n, w)| (n.to_string(), *w))
        .collect()
}

/// One evaluation a results file must hold, in file order.
#[derive(Debug, Clone)]
pub struct Expected<'a> {
    pub index: usize,
    pub label: String,
    pub candidate: &'a Candidate,
}

/// Reads a worker's results file: the outcome and flight wall time of each expected
/// evaluation. Any mismatch (count, label, design, weights) is an error: the file belongs to
/// another batch.
pub fn read_results(
    text: &str,
    expected: &[Expected<'_>],
) -> Result<Vec<(usize, Outcome, f64)>, String> {
    // Read as JSON values, not typed results: a non-finite number is written as null, which
    // the typed form cannot read back, and `flight_outcome` works on the values anyway.
    let value: Value = serde_json::from_str(text).map_err(|e| format!("not valid JSON: {e}"))?;
    let results = value
        .get("results")
        .and_then(Value::as_array)
        .ok_or("no \"results\" array")?;
    if results.len() != expected.len() {
        return Err(format!(
            "{} results for a batch of {}",
            results.len(),
            expected.len()
        ));
    }
    results
        .iter()
        .zip(expected)
        .map(|(r, e)| {
            let label = r.get("label").and_then(Value::as_str);
            if label != Some(e.label.as_str()) {
                return Err(format!(
                    "result labelled {label:?} where '{}' was expected",
                    e.label
                ));
            }
            let design = r.get("design_id").and_then(Value::as_u64);
            if design != Some(u64::from(e.candidate.design_id)) {
                return Err(format!(
                    "{}: design {design:?}, expected {}",
                    e.label, e.candidate.design_id
                ));
            }
            let expected_weights = weights_by_name(&e.candidate.weights.0);
            let weights_match = expected_weights.iter().all(|(name, w)| {
                r.get("weights")
                    .and_then(|ws| ws.get(name))
                    .and_then(Value::as_f64)
                    .is_some_and(|v| v.to_bits() == w.to_bits())
            });
            if !weights_match {
                return Err(format!("{}: weights differ from the candidate's", e.label));
            }
            let null = Value::Null;
            let objectives = r.get("objectives").unwrap_or(&null);
            let diagnostics = r.get("diagnostics").unwrap_or(&null);
            let error = match r.get("error") {
                None | Some(Value::Null) => None,
                Some(Value::String(s)) => Some(s.as_str()),
                Some(other) => return Err(format!("{}: error {other} is not text", e.label)),
            };
            if error.is_none() && !diagnostics.is_object() {
                return Err(format!("{}: neither diagnostics nor an error", e.label));
            }
            let outcome = flight_outcome(error, objectives, diagnostics);
            let wall_s = diagnostics
                .get("wall_s")
                .and_then(Value::as_f64)
                .filter(|w| *w >= 0.0)
                .unwrap_or(0.0);
            Ok((e.index, outcome, wall_s))
        })
        .collect()
}
