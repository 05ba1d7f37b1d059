//! The requests of a batch file, typed, and their validation into [`PreparedEvaluation`]s.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use jc_flight::{
    BUILTIN_TRACKS, FlightOptions, Grid, JetPlantKind, MpcModel, QpBackend, Track, TrackSpec,
    WEIGHT_NAMES, WeightMultipliers,
};
use jc_model::DesignParams;
use serde::{Deserialize, Serialize};
use serde_json::value::RawValue;

use super::ProtocolError;
use super::scenario::ScenarioRequest;

/// Which design a request flies.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum DesignSpec {
    /// `"nominal"`.
    Named(String),
    /// A design with its id (echoed in the result).
    Identified(IdentifiedDesign),
    /// The 8 parameters.
    Params(DesignParams),
}

/// `{"id": …, "params": {…}}`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IdentifiedDesign {
    #[serde(default)]
    pub id: Option<u32>,
    pub params: DesignParams,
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
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EvaluationSettings {
    pub mpc_period_ms: f64,
    pub qp: QpBackend,
    /// Flight duration (s); `None` flies the whole track.
    pub duration_s: Option<f64>,
    pub jet_plant: JetPlantKind,
    /// The jet network checkpoint of `lab-nn` (made absolute against the batch file's folder).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub jet_nn: Option<PathBuf>,
    pub mpc_model: MpcModel,
}

impl EvaluationSettings {
    /// The flight's model options.
    pub fn flight_options(&self) -> FlightOptions {
        FlightOptions {
            jet_plant: self.jet_plant,
            jet_nn: self.jet_nn.clone(),
            mpc_model: self.mpc_model,
        }
    }
}

impl Default for EvaluationSettings {
    fn default() -> Self {
        Self {
            mpc_period_ms: 5.0,
            qp: QpBackend::Fast,
            duration_s: None,
            jet_plant: JetPlantKind::default(),
            jet_nn: None,
            mpc_model: MpcModel::default(),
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
    /// One scenario of a robust study's draw instead of the nominal flight.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scenario: Option<ScenarioRequest>,
}

/// The batch file: the requests, bare or under `"requests"`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BatchFile {
    pub requests: Vec<EvaluationRequest>,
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
    /// Checked ([`ScenarioRequest::check`]).
    pub scenario: Option<ScenarioRequest>,
}

/// What serde says about the untagged forms, which names no alternative.
const DESIGN_FORMS: &str = "expected \"nominal\", {\"id\": …, \"params\": {…}} or the 8 parameters";
const TRACK_FORMS: &str = "expected a built-in name, a file path, {\"file\": …} or a track spec";

/// Parses and validates a batch file's text; `origin` names it in errors and `base_dir` is where
/// relative track files are found.
pub fn parse_batch(
    text: &str,
    origin: &str,
    base_dir: &Path,
) -> Result<Vec<PreparedEvaluation>, ProtocolError> {
    let batch_err = |message: String| ProtocolError::Batch {
        origin: origin.to_string(),
        message,
    };
    const SHAPE: &str = "expected an array of requests or {\"requests\": [...]}";
    // Each entry is kept as raw text first, so that an error names its request.
    let entries: Vec<Box<RawValue>> = match text.trim_start().as_bytes().first() {
        Some(b'[') => serde_json::from_str(text),
        Some(b'{') => {
            #[derive(Deserialize)]
            #[serde(deny_unknown_fields)]
            struct Wrapped {
                requests: Vec<Box<RawValue>>,
            }
            serde_json::from_str::<Wrapped>(text).map(|w| w.requests)
        }
        _ => return Err(batch_err(format!("not valid JSON ({SHAPE})"))),
    }
    .map_err(|e| batch_err(format!("{SHAPE}: {e}")))?;
    entries
        .iter()
        .enumerate()
        .map(|(index, entry)| {
            let request =
                typed_request(entry.get()).map_err(|(field, message)| ProtocolError::Request {
                    origin: origin.to_string(),
                    index,
                    label: label_of(entry.get()),
                    field,
                    message,
                })?;
            prepare(request, base_dir).map_err(|(field, message)| ProtocolError::Request {
                origin: origin.to_string(),
                index,
                label: label_of(entry.get()),
                field: field.to_string(),
                message,
            })
        })
        .collect()
}

/// Reads one request; on error, the path of the field at fault (`settings.qp`) and why.
fn typed_request(text: &str) -> Result<EvaluationRequest, (String, String)> {
    let mut de = serde_json::Deserializer::from_str(text);
    serde_path_to_error::deserialize(&mut de).map_err(|e| {
        let field = e.path().to_string();
        // The position serde_json adds is within the request's own text: left out.
        let mut message = e.inner().to_string();
        if let Some(at) = message.rfind(" at line ") {
            message.truncate(at);
        }
        let top = field.split(['.', '[']).next().unwrap_or("");
        if message.starts_with("data did not match any variant") {
            message = match top {
                "design" => DESIGN_FORMS.to_string(),
                "track" => TRACK_FORMS.to_string(),
                _ => message,
            };
        }
        // serde names the request itself `.`; say so.
        let field = if field == "." {
            "request".to_string()
        } else {
            field
        };
        (field, message)
    })
}

/// The label of a request that failed to read, when it has a readable one.
fn label_of(text: &str) -> Option<String> {
    #[derive(Deserialize)]
    struct Labelled {
        label: Option<String>,
    }
    serde_json::from_str::<Labelled>(text).ok()?.label
}

/// Checks what serde cannot: the design on the grid, weight names and values, the track, the
/// MPC period and duration. Errors name the field.
fn prepare(
    request: EvaluationRequest,
    base_dir: &Path,
) -> Result<PreparedEvaluation, (&'static str, String)> {
    let (design_id, params) = design_of(request.design).map_err(|m| ("design", m))?;
    let weights = weights_of(&request.weights).map_err(|m| ("weights", m))?;
    let track = track_of(request.track, base_dir).map_err(|m| ("track", m))?;
    let mut settings = request.settings;
    if let Some(p) = settings.jet_nn.as_mut()
        && p.is_relative()
    {
        *p = base_dir.join(&*p);
    }
    // Read the network now, so a bad checkpoint fails the batch before any flight.
    settings
        .flight_options()
        .load_network()
        .map_err(|e| ("settings", e.to_string()))?;
    Grid::new(settings.mpc_period_ms / 1000.0)
        .map_err(|e| ("settings", format!("mpc_period_ms: {e}")))?;
    if let Some(d) = settings.duration_s
        && !(d.is_finite() && d > 0.0)
    {
        return Err((
            "settings",
            format!("duration_s = {d} must be a positive number of seconds"),
        ));
    }
    if let Some(scenario) = &request.scenario {
        scenario.check()?;
    }
    Ok(PreparedEvaluation {
        label: request.label,
        design_id,
        params,
        weights,
        track,
        settings,
        scenario: request.scenario,
    })
}

fn design_of(design: DesignSpec) -> Result<(Option<u32>, DesignParams), String> {
    let (id, params) = match design {
        DesignSpec::Named(s) if s == "nominal" => (None, DesignParams::nominal()),
        DesignSpec::Named(s) => return Err(format!("'{s}' is not a design: {DESIGN_FORMS}")),
        DesignSpec::Identified(d) => (d.id, d.params),
        DesignSpec::Params(p) => (None, p),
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

fn track_of(source: TrackSource, base_dir: &Path) -> Result<Track, String> {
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

/// The weights of a request by group name, all eight.
pub fn weights_by_name(weights: &WeightMultipliers) -> BTreeMap<String, f64> {
    WEIGHT_NAMES
        .iter()
        .zip(weights.0)
        .map(|(n, w)| (n.to_string(), w))
        .collect()
}
