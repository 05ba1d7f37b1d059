//! The files a Slurm array task reads and writes: one `jetcodesign evaluate --batch` request
//! per candidate, or per (candidate, scenario) flight of a robust study (formats in
//! [`crate::protocol`]), and the mapping of its results back to outcomes (a robust
//! evaluation's scenarios are reduced in [`super::flights`]). The worker flies the same code with the same settings as the in-process
//! [`FlightEvaluator`](crate::FlightEvaluator), and both go through
//! [`flight_outcome`], so a candidate gets a bit-identical outcome from either.

use jc_flight::{Track, TrackSpec};

use crate::config::StudyConfig;
use crate::error::StudyError;
use crate::evaluator::{Candidate, Evaluated, flight_outcome, not_started};
use crate::protocol::{
    BatchFile, DesignSpec, EvaluationOutput, EvaluationRequest, EvaluationSettings,
    IdentifiedDesign, ScenarioRequest, TrackSource, weights_by_name,
};
use crate::robust::RobustSettings;

/// How a study's candidates are written as batch requests.
#[derive(Debug, Clone)]
pub struct BatchSpec {
    track: TrackSpec,
    settings: EvaluationSettings,
    /// A robust study's scenarios.
    robust: Option<RobustSettings>,
}

/// The label of evaluation `index` of a generation, echoed by the worker in its result.
pub fn label(study: i64, generation: u64, index: usize) -> String {
    format!("study {study} generation {generation} index {index}")
}

/// The label of scenario `scenario` of evaluation `index` ([`label`] without a scenario).
pub fn flight_label(study: i64, generation: u64, index: usize, scenario: Option<usize>) -> String {
    match scenario {
        Some(s) => format!("{} scenario {s}", label(study, generation, index)),
        None => label(study, generation, index),
    }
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
            robust: config.robust.clone(),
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

    /// The robust settings of the study, if it is robust.
    pub fn robust(&self) -> Option<&RobustSettings> {
        self.robust.as_ref()
    }

    /// The request flying `candidate`: nominally, or its scenario `scenario` of the study's
    /// draw (`None` for a study that is not robust).
    pub fn flight_request(
        &self,
        label: String,
        candidate: &Candidate,
        scenario: Option<usize>,
    ) -> EvaluationRequest {
        let mut request = self.request(label, candidate);
        request.scenario = match (&self.robust, scenario) {
            (Some(r), Some(index)) => Some(ScenarioRequest {
                set: r.set.clone(),
                set_sha256: r.set_sha256.clone(),
                count: r.scenario_count,
                seed: r.scenario_seed,
                index,
            }),
            _ => None,
        };
        request
    }

    /// The request flying `candidate` nominally.
    pub fn request(&self, label: String, candidate: &Candidate) -> EvaluationRequest {
        EvaluationRequest {
            label: Some(label),
            design: DesignSpec::Identified(IdentifiedDesign {
                id: Some(candidate.design_id),
                params: candidate.params,
            }),
            weights: weights_by_name(&candidate.weights),
            track: TrackSource::Inline(self.track.clone()),
            settings: self.settings.clone(),
            scenario: None,
        }
    }

    /// A batch file's text: `{"requests": [...]}`.
    pub fn batch_text(&self, requests: &[EvaluationRequest]) -> Result<String, StudyError> {
        let file = BatchFile {
            requests: requests.to_vec(),
        };
        serde_json::to_string(&file).map_err(StudyError::json("batch"))
    }
}

/// One evaluation a results file must hold, in file order.
#[derive(Debug, Clone)]
pub struct Expected<'a> {
    pub index: usize,
    pub label: String,
    pub candidate: &'a Candidate,
}

/// One flight a results file must hold, in file order: an evaluation, or one scenario of it
/// (whose result must echo the scenario and the set's hash).
#[derive(Debug, Clone)]
pub struct ExpectedFlight<'a> {
    pub evaluation: Expected<'a>,
    /// The scenario and the set's hash.
    pub scenario: Option<(usize, &'a str)>,
}

/// A flight read back from a results file.
#[derive(Debug, Clone)]
pub struct FlownFlight {
    pub index: usize,
    /// The scenario flown, and whether it was drawn (when not, `evaluated` is the whole
    /// evaluation's failure: its design did not realise or its scenarios could not be drawn).
    pub scenario: Option<(usize, bool)>,
    pub evaluated: Evaluated,
    pub wall_s: f64,
}

/// Reads a worker's results file: the outcome and flight wall time of each expected
/// evaluation. Any mismatch (count, label, design, weights) is an error: the file belongs to
/// another batch.
pub fn read_results(
    text: &str,
    expected: &[Expected<'_>],
) -> Result<Vec<(usize, Evaluated, f64)>, String> {
    let flights: Vec<ExpectedFlight<'_>> = expected
        .iter()
        .map(|e| ExpectedFlight {
            evaluation: e.clone(),
            scenario: None,
        })
        .collect();
    Ok(read_flights(text, &flights)?
        .into_iter()
        .map(|f| (f.index, f.evaluated, f.wall_s))
        .collect())
}

/// [`read_results`] for flights that may be scenarios: also the scenario index and the set's
/// hash must be those asked for.
pub fn read_flights(
    text: &str,
    expected: &[ExpectedFlight<'_>],
) -> Result<Vec<FlownFlight>, String> {
    let output = EvaluationOutput::parse(text).map_err(|e| format!("not a results file: {e}"))?;
    let results = output.results;
    if results.len() != expected.len() {
        return Err(format!(
            "{} results for a batch of {}",
            results.len(),
            expected.len()
        ));
    }
    results
        .into_iter()
        .zip(expected)
        .map(|(r, flight)| {
            let e = &flight.evaluation;
            if r.label.as_deref() != Some(e.label.as_str()) {
                return Err(format!(
                    "result labelled {:?} where '{}' was expected",
                    r.label, e.label
                ));
            }
            if r.design_id != Some(e.candidate.design_id) {
                return Err(format!(
                    "{}: design {:?}, expected {}",
                    e.label, r.design_id, e.candidate.design_id
                ));
            }
            let expected_weights = weights_by_name(&e.candidate.weights);
            let weights_match = r.weights.len() == expected_weights.len()
                && expected_weights.iter().all(|(name, w)| {
                    r.weights
                        .get(name)
                        .is_some_and(|v| v.to_bits() == w.to_bits())
                });
            if !weights_match {
                return Err(format!("{}: weights differ from the candidate's", e.label));
            }
            let scenario = match (flight.scenario, &r.scenario) {
                (None, None) => None,
                (Some((index, hash)), Some(echo))
                    if echo.index == index && echo.set_sha256 == hash =>
                {
                    Some((index, echo.drawn))
                }
                (Some((index, hash)), echo) => {
                    return Err(format!(
                        "{}: scenario {:?}, expected scenario {index} of the set {hash}",
                        e.label,
                        echo.as_ref().map(|s| (s.index, &s.set_sha256))
                    ));
                }
                (None, Some(_)) => {
                    return Err(format!("{}: a scenario where none was asked", e.label));
                }
            };
            let evaluated = match (r.error, r.diagnostics) {
                (Some(why), _) => not_started(&why),
                (None, Some(d)) => flight_outcome(r.objectives, d.diagnostics, d.timings),
                (None, None) => {
                    return Err(format!("{}: neither diagnostics nor an error", e.label));
                }
            };
            let wall_s = evaluated
                .timings
                .map(|t| t.wall_s)
                .filter(|w| *w >= 0.0)
                .unwrap_or(0.0);
            Ok(FlownFlight {
                index: e.index,
                scenario,
                evaluated,
                wall_s,
            })
        })
        .collect()
}
