//! Flight evaluations: one flight with a chosen QP backend ([`fly_with`]), and batches of
//! (design, weights, track, settings) requests flown on a thread pool ([`evaluate_batch`]) — the
//! entry point the CLI, the study runner and batch (Slurm) workers share.
//!
//! # Batch file (JSON)
//!
//! An array of requests, or an object `{"requests": [...]}`. Each request:
//!
//! ```json
//! {
//!   "label": "rep-17/default",
//!   "design": "nominal",
//!   "weights": {"w_x": 2.0, "w_uth": 0.5},
//!   "track": "gates",
//!   "settings": {"mpc_period_ms": 5.0, "qp": "fast", "duration_s": null}
//! }
//! ```
//!
//! - `label` (optional): echoed in the result.
//! - `design`: `"nominal"`, `{"id": 17, "params": {…}}` or the 8 parameters themselves
//!   (`{"jet_angle_deg": 2, "jet_offset_mm": 5, …}`, all eight, on the design grid).
//! - `weights` (optional): multipliers of the lab's weight groups by name (`w_x`, `w_l`, `w_phi`,
//!   `w_omega`, `w_ex`, `w_ephi`, `w_ds`, `w_uth`); missing groups are 1.
//! - `track`: a built-in name (`gates`, `short`), a track file path (TOML or JSON; relative to
//!   the batch file's folder), `{"file": "…"}`, or a track spec inline (`{"name": …,
//!   "waypoints": […]}`, the track file format).
//! - `settings` (optional): `mpc_period_ms` (5; must divide 100 ms), `qp` (`fast` or
//!   `clarabel`), `duration_s` (default: the track's end).
//!
//! # Results (JSON)
//!
//! `{"results": [...]}` in input order, one [`EvaluationResult`] per request. Everything but the
//! timing fields of the diagnostics (`wall_s`, `realtime_factor`, `physics_s`,
//! `linearisation_s`, `qp_s`, `max_solve_s`, `mean_solve_s`) is identical whatever the number of
//! threads. A flight that cannot start (e.g. no trim for the design) has `error` set.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use serde_json::Value;

use jc_model::variation::{Variation, VariationSpec};
use jc_model::{DesignParams, Robot};

use crate::flight::{FlightError, FlightResult, FlightSettings, TimedDiagnostics, fly};
use crate::mpc::weights::{WEIGHT_NAMES, WeightMultipliers};
use crate::objectives::Objectives;
use crate::qp::{ClarabelQp, ClarabelQpSettings};
use crate::qp_fast::{FastQp, FastQpSettings};
use crate::trajectory::{BUILTIN_TRACKS, Track, TrackSpec};

/// Which QP solver the MPC uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum QpBackend {
    /// The structure-exploiting exact solver (qp_fast): same answers, far faster.
    #[default]
    Fast,
    /// clarabel's interior-point solver on the sparse formulation (the reference backend).
    Clarabel,
}

impl QpBackend {
    /// The name used on the command line and in JSON.
    pub fn name(self) -> &'static str {
        match self {
            Self::Fast => "fast",
            Self::Clarabel => "clarabel",
        }
    }
}

impl std::fmt::Display for QpBackend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for QpBackend {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "fast" => Ok(Self::Fast),
            "clarabel" => Ok(Self::Clarabel),
            other => Err(format!(
                "unknown QP backend '{other}' (expected: fast, clarabel)"
            )),
        }
    }
}

/// Flies `robot` with the MPC solved by `backend`.
pub fn fly_with(
    robot: &Robot,
    settings: &FlightSettings,
    backend: QpBackend,
) -> Result<FlightResult, FlightError> {
    match backend {
        QpBackend::Fast => fly(robot, settings, FastQp::new(FastQpSettings::default())),
        QpBackend::Clarabel => fly(
            robot,
            settings,
            ClarabelQp::new(ClarabelQpSettings::default()),
        ),
    }
}

/// Which design a request flies.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum DesignSpec {
    /// `"nominal"`.
    Named(String),
    /// A design with its id (echoed in the result).
    Identified { id: u32, params: DesignParams },
    /// The 8 parameters.
    Params(DesignParams),
}

/// Which track a request flies.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum TrackSource {
    /// A built-in name or a track file path.
    Name(String),
    /// A track file path.
    File { file: PathBuf },
    /// A track spec inline.
    Inline(TrackSpec),
}

/// Controller and simulation settings of a request.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EvaluationSettings {
    pub mpc_period_ms: f64,
    pub qp: QpBackend,
    /// Flight duration (s); `None` flies the whole track.
    pub duration_s: Option<f64>,
}

impl Default for EvaluationSettings {
    fn default() -> Self {
        Self {
            mpc_period_ms: 5.0,
            qp: QpBackend::Fast,
            duration_s: None,
        }
    }
}

/// One request of a batch, as written in the batch file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvaluationRequest {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub label: Option<String>,
    pub design: DesignSpec,
    #[serde(default)]
    pub weights: BTreeMap<String, f64>,
    pub track: TrackSource,
    #[serde(default)]
    pub settings: EvaluationSettings,
}

/// A validated request, ready to fly.
#[derive(Debug, Clone)]
pub struct PreparedEvaluation {
    pub label: Option<String>,
    pub design_id: Option<u32>,
    pub params: DesignParams,
    pub weights: WeightMultipliers,
    pub track: Track,
    pub settings: EvaluationSettings,
}

/// The outcome of one request.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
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
    pub diagnostics: Option<TimedDiagnostics>,
    /// Why the flight could not start.
    pub error: Option<String>,
}

/// The results file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvaluationOutput {
    pub results: Vec<EvaluationResult>,
}

/// A batch that cannot be run.
#[derive(Debug, thiserror::Error)]
pub enum EvaluateError {
    /// The file is not JSON of the expected shape.
    #[error("batch {origin}: {message}")]
    Batch { origin: String, message: String },
    /// One request is invalid.
    #[error("batch {origin}: request {index}{}: {field}: {message}", label_note(.label))]
    Request {
        origin: String,
        index: usize,
        label: Option<String>,
        field: &'static str,
        message: String,
    },
    /// The base robot or variation spec cannot realise designs.
    #[error("batch: {0}")]
    Model(#[from] jc_model::ModelError),
    /// The thread pool could not be built.
    #[error("batch: thread pool: {0}")]
    Threads(String),
}

fn label_note(label: &Option<String>) -> String {
    label
        .as_ref()
        .map(|l| format!(" ('{l}')"))
        .unwrap_or_default()
}

/// Parses and validates a batch file's text; `origin` names it in errors and `base_dir` is where
/// relative track files are found.
pub fn parse_batch(
    text: &str,
    origin: &str,
    base_dir: &Path,
) -> Result<Vec<PreparedEvaluation>, EvaluateError> {
    let batch_err = |message: String| EvaluateError::Batch {
        origin: origin.to_string(),
        message,
    };
    let value: Value =
        serde_json::from_str(text).map_err(|e| batch_err(format!("not valid JSON: {e}")))?;
    let entries = match value {
        Value::Array(a) => a,
        Value::Object(mut o) => match o.remove("requests") {
            Some(Value::Array(a)) if o.is_empty() => a,
            _ => {
                return Err(batch_err(
                    "expected an array of requests or {\"requests\": [...]}".into(),
                ));
            }
        },
        _ => {
            return Err(batch_err(
                "expected an array of requests or {\"requests\": [...]}".into(),
            ));
        }
    };
    entries
        .into_iter()
        .enumerate()
        .map(|(index, entry)| prepare(entry, index, origin, base_dir))
        .collect()
}

/// Validates one request, naming the field at fault.
fn prepare(
    entry: Value,
    index: usize,
    origin: &str,
    base_dir: &Path,
) -> Result<PreparedEvaluation, EvaluateError> {
    let Value::Object(mut fields) = entry else {
        return Err(EvaluateError::Request {
            origin: origin.to_string(),
            index,
            label: None,
            field: "request",
            message: "must be a JSON object".into(),
        });
    };
    let label = match fields.remove("label") {
        None | Some(Value::Null) => None,
        Some(Value::String(s)) => Some(s),
        Some(other) => Some(other.to_string()),
    };
    let err = |field: &'static str, message: String| EvaluateError::Request {
        origin: origin.to_string(),
        index,
        label: label.clone(),
        field,
        message,
    };
    let known = ["design", "weights", "track", "settings"];
    if let Some(k) = fields.keys().find(|k| !known.contains(&k.as_str())) {
        return Err(err(
            "request",
            format!("unknown field '{k}' (expected label, design, weights, track, settings)"),
        ));
    }
    let design = fields
        .remove("design")
        .ok_or_else(|| err("design", "missing".into()))?;
    let (design_id, params) = design_of(design).map_err(|m| err("design", m))?;
    let weights = match fields.remove("weights") {
        None | Some(Value::Null) => WeightMultipliers::default(),
        Some(v) => {
            let map: BTreeMap<String, f64> = serde_json::from_value(v)
                .map_err(|e| err("weights", format!("expected an object of numbers: {e}")))?;
            weights_of(&map).map_err(|m| err("weights", m))?
        }
    };
    let track = fields
        .remove("track")
        .ok_or_else(|| err("track", "missing".into()))?;
    let track = track_of(track, base_dir).map_err(|m| err("track", m))?;
    let settings: EvaluationSettings = match fields.remove("settings") {
        None | Some(Value::Null) => EvaluationSettings::default(),
        Some(v) => serde_json::from_value(v).map_err(|e| err("settings", e.to_string()))?,
    };
    crate::mpc::grid::Grid::new(settings.mpc_period_ms / 1000.0)
        .map_err(|e| err("settings", format!("mpc_period_ms: {e}")))?;
    if let Some(d) = settings.duration_s
        && !(d.is_finite() && d > 0.0)
    {
        return Err(err(
            "settings",
            format!("duration_s = {d} must be a positive number of seconds"),
        ));
    }
    Ok(PreparedEvaluation {
        label,
        design_id,
        params,
        weights,
        track,
        settings,
    })
}

fn design_of(v: Value) -> Result<(Option<u32>, DesignParams), String> {
    let (id, params) = match v {
        Value::String(s) if s == "nominal" => (None, DesignParams::nominal()),
        Value::String(s) => {
            return Err(format!(
                "'{s}' is not a design: use \"nominal\", {{\"id\": …, \"params\": {{…}}}} or the 8 parameters"
            ));
        }
        Value::Object(mut o) if o.contains_key("params") => {
            let id = match o.remove("id") {
                None | Some(Value::Null) => None,
                Some(v) => Some(
                    serde_json::from_value::<u32>(v)
                        .map_err(|e| format!("id: expected a non-negative integer: {e}"))?,
                ),
            };
            if let Some(k) = o.keys().find(|k| *k != "params") {
                return Err(format!("unknown field '{k}' (expected id, params)"));
            }
            let params = serde_json::from_value(o.remove("params").expect("checked above"))
                .map_err(|e| format!("params: {e}"))?;
            (id, params)
        }
        other => (
            None,
            serde_json::from_value(other).map_err(|e| format!("parameters: {e}"))?,
        ),
    };
    params.levels().map_err(|e| e.to_string())?;
    Ok((id, params))
}

fn weights_of(map: &BTreeMap<String, f64>) -> Result<WeightMultipliers, String> {
    let mut out = WeightMultipliers::default();
    for (name, &value) in map {
        let k = WEIGHT_NAMES.iter().position(|n| n == name).ok_or_else(|| {
            format!(
                "unknown weight '{name}' (expected one of {})",
                WEIGHT_NAMES.join(", ")
            )
        })?;
        out.0[k] = value;
    }
    out.validate().map_err(|e| e.to_string())?;
    Ok(out)
}

fn track_of(v: Value, base_dir: &Path) -> Result<Track, String> {
    let source: TrackSource = serde_json::from_value(v).map_err(|e| {
        format!("expected a built-in name, a file path, {{\"file\": …}} or a track spec: {e}")
    })?;
    let load = |path: &Path| {
        let path = if path.is_relative() {
            base_dir.join(path)
        } else {
            path.to_path_buf()
        };
        Track::load(&path).map_err(|e| e.to_string())
    };
    match source {
        TrackSource::Name(name) if BUILTIN_TRACKS.contains(&name.as_str()) => {
            Track::builtin(&name).map_err(|e| e.to_string())
        }
        TrackSource::Name(name) => load(Path::new(&name)).map_err(|e| {
            format!(
                "'{name}' is neither a built-in track ({}) nor a readable track file: {e}",
                BUILTIN_TRACKS.join(", ")
            )
        }),
        TrackSource::File { file } => load(&file),
        TrackSource::Inline(spec) => {
            Track::from_spec(spec, "inline track").map_err(|e| e.to_string())
        }
    }
}

/// Flies every request on a pool of `threads` threads (None: one per core), results in input
/// order and independent of the thread count. Designs are realised from `base` by `spec`.
pub fn evaluate_batch(
    base: &Robot,
    spec: &VariationSpec,
    requests: &[PreparedEvaluation],
    threads: Option<usize>,
) -> Result<Vec<EvaluationResult>, EvaluateError> {
    let variation = Variation::new(base, spec)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(0))
        .build()
        .map_err(|e| EvaluateError::Threads(e.to_string()))?;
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
        weights: WEIGHT_NAMES
            .iter()
            .zip(request.weights.0)
            .map(|(n, v)| (n.to_string(), v))
            .collect(),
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
            result.objectives = flight.objectives;
            result.diagnostics = Some(flight.timed_diagnostics());
        }
        Err(e) => result.error = Some(e.to_string()),
    }
    result
}
