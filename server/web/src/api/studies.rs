//! Studies: list, create, show, stop, resume, delete, and their notes.

use std::sync::Arc;

use axum::Json;
use axum::extract::{Path, State};
use axum::http::{StatusCode, header};
use axum::response::{IntoResponse, Response};
use jc_flight::{BUILTIN_TRACKS, QpBackend};
use jc_store::{Store, StoreOptions, StudyRow, StudyState};
use jc_study::note::check_note;
use jc_study::{Overrides, Preset, StallRule, StudyConfig, StudyMode, create_study, summary};
use serde::Serialize;
use serde_json::{Map, Value};

use crate::api::executors::{EXECUTOR_KEYS, parse_executor};
use crate::api::flight_options::{FlightOptionsView, parse_flight_options};
use crate::api::{JsonObject, parse_id};
use crate::error::{ApiError, blocking};
use crate::manager::{Managed, Manager};
use crate::scenario_sets::ScenarioSets;
use crate::state::AppState;
use jc_study::scenarios::BUILTIN_SETS;

/// Most designs a study may sample: the DoE is held in memory while a study is created
/// (the paper samples 5,000).
pub const MAX_DESIGN_COUNT: usize = 100_000;
/// Largest population a study may have (the paper's largest is 100).
pub const MAX_POPULATION: usize = 1_000;
/// Most generations a study may have (the paper runs 60).
pub const MAX_GENERATIONS: usize = 1_000;
/// Longest study name.
pub const MAX_NAME_CHARS: usize = 200;

/// The keys `POST /api/studies` accepts.
pub const CREATE_KEYS: [&str; 23] = [
    "preset",
    "mode",
    "robot",
    "k",
    "population",
    "generations",
    "design_count",
    "track",
    "seed",
    "design_seed",
    "mpc_period_ms",
    "name",
    "qp",
    "pruning",
    "jet_plant",
    "jet_nn",
    "mpc_model",
    "stop_when_stalled",
    "robust",
    "scenarios",
    "scenario_count",
    "scenario_seed",
    "max_failure",
];

/// One study in the list: the study's own [`summary::StudyItem`] (the fields `study list
/// --json` prints too) and what only this server knows.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StudyItem {
    #[serde(flatten)]
    pub study: summary::StudyItem,
    /// Seconds to finish at this run's pace (running studies only).
    pub eta_s: Option<f64>,
    /// 0 = next to start (queued studies only).
    pub queue_position: Option<usize>,
    /// Why this server did not resume the study on start-up (its robot's files changed or
    /// vanished); its state is the one the previous server left.
    pub held: Option<String>,
}

/// One study in full: [`summary::StudyDetail`] (as `study show --json`) and what only this
/// server knows.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StudyDetail {
    #[serde(flatten)]
    pub study: summary::StudyDetail,
    /// As in [`StudyItem`].
    pub eta_s: Option<f64>,
    pub queue_position: Option<usize>,
    pub held: Option<String>,
    /// The plant jet and MPC model the study flies with (also in `config.flight_options`),
    /// with the name this server gives its network.
    pub flight_options: FlightOptionsView,
}

/// The robot a new study names (`builtin` when not given): one the server was started with.
pub(crate) fn parse_robot(
    state: &AppState,
    body: &Map<String, Value>,
) -> Result<Arc<jc_design::Workbench>, ApiError> {
    let name = match body.get("robot") {
        None | Some(Value::Null) => crate::robots::BUILTIN,
        Some(Value::String(s)) => s.as_str(),
        Some(v) => {
            return Err(ApiError::invalid(
                "robot",
                format!("robot must be a robot's name, not {v}"),
            ));
        }
    };
    state.robots.get(name).ok_or_else(|| {
        ApiError::invalid(
            "robot",
            format!(
                "no robot '{name}' on this server (it offers {}; start it with serve --model NAME=URDF for more)",
                state.robots.names().join(", ")
            ),
        )
    })
}

/// Opens the database read-only for a request.
pub fn read_store(state: &AppState) -> Result<Store, ApiError> {
    Ok(Store::open_read_only(&state.db_path)?)
}

/// The list item of a stored study, with the manager's view of it (a stop asked of the
/// manager counts as requested before the database flag is seen).
pub fn study_item(
    store: &Store,
    study: &StudyRow,
    managed: &Managed,
) -> Result<StudyItem, ApiError> {
    let mut item = summary::study_item(store, study)?;
    item.stop_requested |= managed.stop_requested;
    Ok(StudyItem {
        study: item,
        eta_s: managed.eta_s,
        queue_position: managed.queue_position,
        held: managed.held.clone(),
    })
}

/// `GET /api/studies`: every study, oldest first.
pub async fn list(State(state): State<Arc<AppState>>) -> Result<Json<Vec<StudyItem>>, ApiError> {
    blocking(move || {
        let store = read_store(&state)?;
        let items = store
            .studies()?
            .iter()
            .map(|s| study_item(&store, s, &state.manager.managed(s.id)))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Json(items))
    })
    .await
}

/// `GET /api/studies/{id}`.
pub async fn detail(
    State(state): State<Arc<AppState>>,
    Path(id): Path<String>,
) -> Result<Json<StudyDetail>, ApiError> {
    let id = parse_id(&id, "id")?;
    blocking(move || {
        let store = read_store(&state)?;
        let managed = state.manager.managed(id);
        let mut study = summary::study_detail(&store, id)?;
        study.item.stop_requested |= managed.stop_requested;
        let flight_options =
            FlightOptionsView::new(&study.config.flight_options, &state.jet_networks);
        Ok(Json(StudyDetail {
            study,
            eta_s: managed.eta_s,
            queue_position: managed.queue_position,
            held: managed.held.clone(),
            flight_options,
        }))
    })
    .await
}

/// The overrides of a `POST /api/studies` body, each key checked for its type and range; a
/// robust study's `scenarios` names one of the built-in sets.
pub fn parse_create(body: &Map<String, Value>) -> Result<(Preset, Overrides), ApiError> {
    parse_create_offering(body, None)
}

/// [`parse_create`] on a server offering `sets` (`serve --scenarios`) to robust studies
/// (`None`: the built-in sets, read only when a robust study names one).
pub fn parse_create_offering(
    body: &Map<String, Value>,
    sets: Option<&ScenarioSets>,
) -> Result<(Preset, Overrides), ApiError> {
    if let Some(key) = body
        .keys()
        .find(|k| !CREATE_KEYS.contains(&k.as_str()) && !EXECUTOR_KEYS.contains(&k.as_str()))
    {
        return Err(ApiError::bad_request(format!(
            "unknown key '{key}' (expected {}, {})",
            CREATE_KEYS.join(", "),
            EXECUTOR_KEYS.join(", ")
        ))
        .field(key.clone()));
    }
    // JSON null means "not given", like a missing key.
    let get = |key: &str| body.get(key).filter(|v| !v.is_null());
    let preset = match get("preset") {
        None => {
            return Err(ApiError::invalid(
                "preset",
                format!("preset is required ({})", Preset::NAMES.join(", ")),
            ));
        }
        Some(Value::String(s)) => s
            .parse::<Preset>()
            .map_err(|e| ApiError::invalid("preset", e.to_string()))?,
        Some(_) => {
            return Err(ApiError::invalid(
                "preset",
                format!("preset must be a string ({})", Preset::NAMES.join(", ")),
            ));
        }
    };
    let count = |key: &'static str, max: usize| -> Result<Option<usize>, ApiError> {
        let Some(v) = get(key) else { return Ok(None) };
        let n = v.as_u64().ok_or_else(|| {
            ApiError::invalid(
                key,
                format!("{key} must be a non-negative integer, not {v}"),
            )
        })?;
        if n > max as u64 {
            return Err(ApiError::invalid(
                key,
                format!("{key} = {n}: at most {max}"),
            ));
        }
        Ok(Some(n as usize))
    };
    let string = |key: &'static str| -> Result<Option<String>, ApiError> {
        match get(key) {
            None => Ok(None),
            Some(Value::String(s)) => Ok(Some(s.clone())),
            Some(v) => Err(ApiError::invalid(
                key,
                format!("{key} must be a string, not {v}"),
            )),
        }
    };
    let track = string("track")?;
    if let Some(t) = &track
        && !BUILTIN_TRACKS.contains(&t.as_str())
    {
        // Track files are a command-line feature: the server never reads paths sent to it.
        return Err(ApiError::invalid(
            "track",
            format!(
                "unknown track '{t}' (expected {})",
                BUILTIN_TRACKS.join(" or ")
            ),
        ));
    }
    let name = string("name")?.map(|n| n.trim().to_string());
    if let Some(n) = &name {
        if n.is_empty() {
            return Err(ApiError::invalid("name", "name must not be empty"));
        }
        if n.chars().count() > MAX_NAME_CHARS {
            return Err(ApiError::invalid(
                "name",
                format!("name is longer than {MAX_NAME_CHARS} characters"),
            ));
        }
    }
    let seed_of = |key: &'static str| -> Result<Option<u64>, ApiError> {
        match get(key) {
            None => Ok(None),
            Some(v) => Ok(Some(v.as_u64().ok_or_else(|| {
                ApiError::invalid(
                    key,
                    format!("{key} must be a non-negative integer, not {v}"),
                )
            })?)),
        }
    };
    let seed = seed_of("seed")?;
    let design_seed = seed_of("design_seed")?;
    let mpc_period_s = match get("mpc_period_ms") {
        None => None,
        Some(v) => {
            let ms = v
                .as_f64()
                .filter(|ms| ms.is_finite() && *ms > 0.0)
                .ok_or_else(|| {
                    ApiError::invalid(
                        "mpc_period_ms",
                        format!("mpc_period_ms must be a positive number, not {v}"),
                    )
                })?;
            Some(ms / 1000.0)
        }
    };
    let qp_backend = match string("qp")? {
        None => None,
        Some(q) => Some(
            q.parse::<QpBackend>()
                .map_err(|e| ApiError::invalid("qp", format!("qp: {e}")))?,
        ),
    };
    let pruning = match get("pruning") {
        None => None,
        Some(Value::Bool(b)) => Some(*b),
        Some(v) => {
            return Err(ApiError::invalid(
                "pruning",
                format!("pruning must be true or false, not {v}"),
            ));
        }
    };
    let mode = match get("mode") {
        None => None,
        Some(Value::String(m)) => Some(
            m.parse::<StudyMode>()
                .map_err(|e| ApiError::invalid("mode", e.to_string()))?,
        ),
        Some(v) => {
            return Err(ApiError::invalid(
                "mode",
                format!("mode must be a string, not {v}"),
            ));
        }
    };
    // A steady-state study flies every child in full unless pruning was asked for (refused).
    let pruning = match (pruning, mode) {
        (None, Some(StudyMode::SteadyState)) => Some(false),
        (p, _) => p,
    };
    let max_failure = match get("max_failure") {
        None => None,
        Some(v) => Some(v.as_f64().ok_or_else(|| {
            ApiError::invalid(
                "max_failure",
                format!("max_failure must be a number, not {v}"),
            )
        })?),
    };
    let scenario_count = match get("scenario_count") {
        None => None,
        Some(v) => Some(v.as_u64().ok_or_else(|| {
            ApiError::invalid(
                "scenario_count",
                format!("scenario_count must be a positive integer, not {v}"),
            )
        })? as usize),
    };
    // Sets by name only: the server never reads a path it is sent.
    let offered_set = |name: &str| match sets {
        Some(sets) => sets.get(name).map(|(set, _)| set.clone()),
        None => jc_study::scenarios::ScenarioSet::builtin(name).and_then(Result::ok),
    };
    let robust = jc_study::robust::request(
        string("scenarios")?.as_deref(),
        scenario_count,
        seed_of("scenario_seed")?,
        string("robust")?.as_deref(),
        max_failure,
        jc_study::robust::SetSource::Offered {
            offered: sets.map_or_else(|| BUILTIN_SETS.to_vec(), ScenarioSets::names),
            get: &offered_set,
        },
    )?;
    let overrides = Overrides {
        robust,
        mode,
        stop_when_stalled: parse_stall_rule(get("stop_when_stalled"))?,
        pruning,
        name,
        k: count("k", MAX_DESIGN_COUNT)?,
        population: count("population", MAX_POPULATION)?,
        generations: count("generations", MAX_GENERATIONS)?,
        design_count: count("design_count", MAX_DESIGN_COUNT)?,
        track,
        seed,
        design_seed,
        mpc_period_s,
        qp_backend,
        // Read with the server's networks by `create` (`parse_flight_options`).
        flight_options: None,
    };
    Ok((preset, overrides))
}

/// The `stop_when_stalled` key: `{"generations": G, "tolerance": TOL}` or the command line's
/// `"G:TOL"`; every rejection names the key.
fn parse_stall_rule(value: Option<&Value>) -> Result<Option<StallRule>, ApiError> {
    const KEY: &str = "stop_when_stalled";
    let bad = |message: String| ApiError::invalid(KEY, message);
    let rule = match value {
        None => return Ok(None),
        Some(Value::String(text)) => StallRule::parse(text),
        Some(Value::Object(map)) => {
            if let Some(k) = map
                .keys()
                .find(|k| *k != "generations" && *k != "tolerance")
            {
                return Err(bad(format!(
                    "{KEY} has an unknown key '{k}' (expected generations, tolerance)"
                )));
            }
            let generations = map
                .get("generations")
                .and_then(Value::as_u64)
                .ok_or_else(|| {
                    bad(format!(
                        "{KEY}.generations must be a whole number >= 1, not {}",
                        map.get("generations").unwrap_or(&Value::Null)
                    ))
                })?;
            let tolerance = map
                .get("tolerance")
                .and_then(Value::as_f64)
                .ok_or_else(|| {
                    bad(format!(
                        "{KEY}.tolerance must be a number >= 0, not {}",
                        map.get("tolerance").unwrap_or(&Value::Null)
                    ))
                })?;
            StallRule::new(
                usize::try_from(generations).unwrap_or(usize::MAX),
                tolerance,
            )
        }
        Some(v) => {
            return Err(bad(format!(
                "{KEY} must be {{\"generations\": G, \"tolerance\": TOL}} or \"G:TOL\", not {v}"
            )));
        }
    };
    rule.map(Some).map_err(|e| bad(e.to_string()))
}

/// `POST /api/studies`: validates, samples and clusters the designs (on a blocking thread:
/// ~1–2 s for 5,000), records the study and queues it. 201 `{"id", "state"}`.
pub async fn create(
    State(state): State<Arc<AppState>>,
    JsonObject(body): JsonObject,
) -> Result<Response, ApiError> {
    let (preset, mut overrides) = parse_create_offering(&body, Some(&state.scenario_sets))?;
    overrides.flight_options = parse_flight_options(&state.jet_networks, &body)?;
    let executor = parse_executor(&body)?;
    let robot = parse_robot(&state, &body)?;
    overrides.pruning = Some(executor.pruning(overrides.pruning)?);
    let id = blocking(move || {
        let config = StudyConfig::from_preset(preset, &overrides)?;
        let mut store = Store::open_writable(&state.db_path, false, StoreOptions::default())?;
        let id = create_study(&mut store, &config, &robot)?;
        executor.save(&store, id)?;
        state.manager.enqueue(id)?;
        Ok(id)
    })
    .await?;
    Ok((
        StatusCode::CREATED,
        [(header::LOCATION, format!("/api/studies/{id}"))],
        Json(serde_json::json!({ "id": id, "state": StudyState::Queued })),
    )
        .into_response())
}

fn state_reply(event: crate::manager::StateEvent) -> Response {
    (StatusCode::ACCEPTED, Json(event)).into_response()
}

/// `POST /api/studies/{id}/stop`: 202 with the state right after the request (a running
/// study stays `running` with `stop_requested` until its running evaluations finish).
pub async fn stop(
    State(state): State<Arc<AppState>>,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    let id = parse_id(&id, "id")?;
    let manager: Arc<Manager> = Arc::clone(&state.manager);
    Ok(state_reply(blocking(move || Ok(manager.stop(id)?)).await?))
}

/// `POST /api/studies/{id}/resume`: 202, the study is queued again.
pub async fn resume(
    State(state): State<Arc<AppState>>,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    let id = parse_id(&id, "id")?;
    let manager: Arc<Manager> = Arc::clone(&state.manager);
    Ok(state_reply(
        blocking(move || Ok(manager.resume(id)?)).await?,
    ))
}

/// `DELETE /api/studies/{id}`: 204; a running study is stopped first.
pub async fn delete(
    State(state): State<Arc<AppState>>,
    Path(id): Path<String>,
) -> Result<StatusCode, ApiError> {
    let id = parse_id(&id, "id")?;
    let manager: Arc<Manager> = Arc::clone(&state.manager);
    blocking(move || Ok(manager.delete(id)?)).await?;
    Ok(StatusCode::NO_CONTENT)
}

/// `PUT /api/studies/{id}/note` with `{"note": "..."}`: replaces the study's note (plain text,
/// at most [`jc_study::note::MAX_NOTE_CHARS`] characters; `""` clears it). 200 with
/// `{"id", "note"}`.
pub async fn set_note(
    State(state): State<Arc<AppState>>,
    Path(id): Path<String>,
    JsonObject(body): JsonObject,
) -> Result<Json<Value>, ApiError> {
    let id = parse_id(&id, "id")?;
    if let Some(key) = body.keys().find(|k| *k != "note") {
        return Err(
            ApiError::bad_request(format!("unknown key '{key}' (expected note)"))
                .field(key.clone()),
        );
    }
    let note = match body.get("note") {
        Some(Value::String(s)) => s.clone(),
        None => return Err(ApiError::invalid("note", "note is required (a string)")),
        Some(v) => {
            return Err(ApiError::invalid(
                "note",
                format!("note must be a string, not {v}"),
            ));
        }
    };
    check_note(&note)?;
    blocking(move || {
        let store = Store::open_writable(&state.db_path, false, StoreOptions::default())?;
        store.set_note(id, &note)?;
        Ok(Json(serde_json::json!({ "id": id, "note": note })))
    })
    .await
}
