//! Flying prepared requests on a thread pool, and the results file, typed.

use std::collections::BTreeMap;

use jc_flight::{FlightSettings, Objectives, TimedDiagnostics, fly_with};
use jc_model::variation::{Variation, VariationSpec};
use jc_model::{DesignParams, Robot};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::ProtocolError;
use super::request::{EvaluationSettings, PreparedEvaluation, weights_by_name};
use super::scenario::ScenarioEcho;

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
    /// The scenario a scenario request flew.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scenario: Option<ScenarioEcho>,
}

/// The results file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvaluationOutput {
    pub results: Vec<EvaluationResult>,
}

impl EvaluationOutput {
    /// Reads a results file's text; an error names the field at fault
    /// (`results[3].objectives.energy_j`; within the flat `diagnostics` object only the object).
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
        settings: request.settings.clone(),
        objectives: None,
        diagnostics: None,
        error: None,
        scenario: request.scenario.as_ref().map(|s| s.echo(false)),
    };
    let robot = match variation.realise(&request.params) {
        Ok(r) => r,
        Err(e) => {
            result.error = Some(format!("design: {e}"));
            return result;
        }
    };
    let mut options = request.settings.flight_options();
    let mut perturbation = Default::default();
    if let Some(scenario) = &request.scenario {
        match scenario.perturbation(&robot) {
            Ok(p) => perturbation = p,
            Err(why) => {
                result.error = Some(why);
                return result;
            }
        }
        options = scenario.options(&options);
        result.scenario = Some(scenario.echo(true));
    }
    let settings = FlightSettings {
        track: request.track.clone(),
        weights: request.weights,
        mpc_period_s: request.settings.mpc_period_ms / 1000.0,
        log_rate_hz: None,
        push: None,
        duration_s: request.settings.duration_s,
        options,
        perturbation,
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

#[cfg(test)]
mod tests {
    use super::*;

    const RESULT: &str = r#"{"results": [{"index": 0, "label": "a", "design_id": 3,
        "params": {"jet_angle_deg": 0, "jet_offset_mm": 0, "jet_height_mm": 0, "forearm_mm": 0,
                   "shoulder_mm": 0, "hip_mm": 0, "ankle_mm": 0, "foot_mm": 0},
        "weights": {"w_x": 0.30000000000000004}, "track": "short",
        "settings": {"mpc_period_ms": 5.0, "qp": "fast", "duration_s": null},
        "objectives": {"mse_m2": [1e-5, null, 2e-5], "mse_total_m2": 3e-5, "energy_j": 1234.5, "samples": 151},
        "diagnostics": {"feasible": true, "failure_reason": null, "violation": 0.0, "flown_s": 15.0,
            "max_com_error_m": 0.01, "qp_solves": 3000, "qp_failures": 0, "peak_thrust_n": 200.0,
            "mean_thrust_n": null, "throttle_limit_s": 0.0, "joint_limit_hits": 0,
            "wall_s": 1.5, "realtime_factor": 10.0, "physics_s": 0.5, "linearisation_s": 0.4,
            "qp_s": 0.6, "max_solve_s": 0.001, "mean_solve_s": 0.0002},
        "error": null}]}"#;

    #[test]
    fn a_results_file_reads_typed_with_nulls_as_nan_and_exact_floats() {
        let out = EvaluationOutput::parse(RESULT).unwrap();
        let r = &out.results[0];
        assert_eq!(r.weights["w_x"].to_bits(), (0.1f64 + 0.2).to_bits());
        let o = r.objectives.unwrap();
        assert!(o.mse_m2[1].is_nan());
        assert_eq!(o.energy_j, 1234.5);
        let d = r.diagnostics.as_ref().unwrap();
        assert_eq!(d.diagnostics.qp_solves, 3000);
        assert!(d.diagnostics.mean_thrust_n.is_nan());
        assert_eq!(d.timings.qp_s, 0.6);
    }

    #[test]
    fn a_malformed_results_file_names_the_field() {
        let bad = RESULT.replace(r#""qp_solves": 3000"#, r#""qp_solves": "many""#);
        let e = EvaluationOutput::parse(&bad).unwrap_err();
        // The flat diagnostics are two flattened structs: the path stops at the object.
        assert!(
            e.starts_with("results[0].diagnostics: invalid type: string \"many\", expected u64"),
            "{e}"
        );
        let bad = RESULT.replace(r#""samples": 151"#, r#""samples": -1"#);
        let e = EvaluationOutput::parse(&bad).unwrap_err();
        assert!(
            e.starts_with("results[0].objectives.samples: invalid value"),
            "{e}"
        );
        let bad = RESULT.replace(r#""track": "short","#, "");
        let e = EvaluationOutput::parse(&bad).unwrap_err();
        assert!(
            e.contains("results[0]") && e.contains("missing field `track`"),
            "{e}"
        );
    }
}
