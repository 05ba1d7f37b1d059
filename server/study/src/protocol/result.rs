//! Flying prepared requests on a thread pool, and the results file, typed.

use std::collections::BTreeMap;

use jc_flight::qp::fly_with;
use jc_flight::flight::{FlightSettings, TimedDiagnostics};
use jc_flight::objectives::Objectives;
use jc_model::variation::{Variation, VariationSpec};
use jc_model::{DesignParams, Robot};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::ProtocolError;
use super::request::{EvaluationSettings, PreparedEvaluation, weights_by_name};

/// The outcome of one request.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvaluationResult {
    /// Position of the request in the batch.
    pub index: usize,
    pub label: Option<String>,
    pub design_id: Option<u32>,
    pub params: DesignParams,
    /// All 8 weight multipliers by name.
    pub weights: BTreeMap<String, f64>,
    /// The track's name.
    pub track: String,
    pub settings: EvaluationSettings,
    /// Objectives over the flown part (None when the flight did not start or took no sample).
    pub objectives: Option<Objectives>,
    /// The flight's deterministic diagnostics and its timings, one flat object.
    pub diagnostics: Option<TimedDiagnostics>,
    /// Why the flight could not start.
    pub error: Option<String>,
}

/// The results file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvaluationOutput {
    pub results: Vec<EvaluationResult>,
}

impl EvaluationOutput {
    /// Reads a results file's text; an error names the field at fault
    /// (`results[3].diagnostics.qp_solves`).
    pub fn parse(text: &str) -> Result<Self, String> {
        let mut de = serde_json::Deserializer::from_str(text);
        serde_path_to_error::deserialize(&mut de).map_err(|e| {
            let path = e.path().to_string();
            if path == "." {
                e.inner().to_string()
            } else {
                format!("{path}: {}", e.inner())
            }
        })
    }
}

/// Flies every request on a pool of `threads` threads (None: one per core), results in input
/// order and independent of the thread count. Designs are realised from `base` by `spec`.
pub fn evaluate_batch(
    base: &Robot,
    spec: &VariationSpec,
    requests: &[PreparedEvaluation],
    threads: Option<usize>,
) -> Result<Vec<EvaluationResult>, ProtocolError> {
    let variation = Variation::new(base, spec)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(0))
        .build()
        .map_err(|e| ProtocolError::Threads(e.to_string()))?;
    Ok(pool.install(|| {
        requests
            .par_iter()
            .enumerate()
            .map(|(index, r)| evaluate_one(&variation, index, r))
            .collect()
    }))
}

/// Flies one prepared request.
pub fn evaluate_one(
    variation: &Variation,
    index: usize,
    request: &PreparedEvaluation,
) -> EvaluationResult {
    let mut result = EvaluationResult {
        index,
        label: request.label.clone(),
        design_id: request.design_id,
        params: request.params,
        weights: weights_by_name(&request.weights),
        track: request.track.name().to_string(),
        settings: request.settings,
        objectives: None,
        diagnostics: None,
        error: None,
    };
    let robot = match variation.realise(&request.params) {
        Ok(r) => r,
        Err(e) => {
            result.error = Some(format!("design: {e}"));
            return result;
        }
    };
    let settings = FlightSettings {
        track: request.track.clone(),
        weights: request.weights,
        mpc_period_s: request.settings.mpc_period_ms / 1000.0,
        log_rate_hz: None,
        push: None,
        duration_s: request.settings.duration_s,
    };
    match fly_with(&robot, &settings, request.settings.qp) {
        Ok(flight) => {
            result.diagnostics = Some(flight.timed_diagnostics());
            result.objectives = flight.objectives;
        }
        Err(e) => result.error = Some(e.to_string()),
    }
    result
}
