//! The flight replay of an evaluation: its time series as JSON (`/replay`) and its meshcat
//! scene as framed MessagePack commands (`/scene`). The flight is flown on demand on a
//! blocking thread (its log is then kept in the database by `report::flight_log`); realised
//! robots, logs and encoded scenes of recent evaluations are kept in a small in-memory cache,
//! [`ReplayCache`], one per server in its [`AppState`].

use std::collections::{HashMap, VecDeque};
use std::path::{Path as FsPath, PathBuf};
use std::sync::{Arc, Mutex};

use axum::body::Bytes;
use axum::extract::{Path, RawQuery, State};
use axum::http::{StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use jc_flight::{FlightLog, Track};
use jc_model::robot::Robot;
use jc_store::{Store, StoreError, StoreOptions};
use jc_study::{StudyError, report, runner};
use serde::Serialize;

use crate::api::{parse_id, parse_query, stress};
use crate::error::{ApiError, blocking};
use crate::meshcat::commands::frame;
use crate::meshcat::scene::{self, SceneError};
use crate::state::AppState;

/// Replay routes.
pub fn router() -> axum::Router<Arc<AppState>> {
    axum::Router::new()
        .route("/api/studies/{id}/evaluations/{eid}/replay", get(replay))
        .route(
            "/api/studies/{id}/evaluations/{eid}/scene",
            get(scene_bytes),
        )
        .route(
            "/api/studies/{id}/evaluations/{eid}/stress",
            get(stress::show).post(stress::start),
        )
        .route(
            "/api/studies/{id}/evaluations/{eid}/stress-results",
            get(stress::list),
        )
}

/// How many evaluations' flights the cache keeps (oldest dropped first).
const CACHE_ENTRIES: usize = 8;

/// Encoded scenes kept per evaluation (one per prefix).
const SCENES_PER_ENTRY: usize = 4;

/// An evaluation's flight, ready to replay.
pub struct Flight {
    pub study_id: i64,
    pub evaluation_id: i64,
    pub design_id: u32,
    pub cluster: usize,
    /// The evaluation's design realised on the built-in model.
    pub robot: Robot,
    pub track: Track,
    pub log: FlightLog,
    /// The scenario of a stress test's draw flown instead of the nominal flight.
    pub scenario: Option<ScenarioOf>,
}

/// Which scenario a replay flies, and what came of it (the stress result's scenario K).
#[derive(Debug, Clone, Serialize)]
pub struct ScenarioOf {
    pub index: usize,
    pub set: String,
    pub count: usize,
    pub seed: u64,
    #[serde(flatten)]
    pub outcome: jc_study::scenarios::stress::FlightOutcome,
}

/// Identifies one evaluation's flight; the timestamps tell a re-created study (same ids after a
/// delete) from the cached one.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
struct Key {
    db: PathBuf,
    study: i64,
    evaluation: i64,
    study_created_at: String,
    evaluation_finished_at: String,
}

/// A cached evaluation: its flight once flown, and its encoded scenes by prefix. The flight
/// slot's lock also makes concurrent requests for one evaluation fly it once.
#[derive(Default)]
struct Entry {
    flight: Mutex<Option<Arc<Flight>>>,
    scenes: Mutex<HashMap<String, Bytes>>,
}

#[derive(Default)]
struct Cache {
    entries: HashMap<Key, Arc<Entry>>,
    order: VecDeque<Key>,
}

/// The flights and scenes of the last few replayed evaluations (oldest dropped first). One per
/// server, shared by its requests; safe to use from several blocking threads at once.
#[derive(Default)]
pub struct ReplayCache {
    cache: Mutex<Cache>,
}

impl ReplayCache {
    /// An empty cache.
    pub fn new() -> Self {
        Self::default()
    }

    /// The cache entry of `key`, created (and the oldest dropped) if missing.
    fn entry(&self, key: Key) -> Arc<Entry> {
        let mut cache = self.cache.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(e) = cache.entries.get(&key) {
            return e.clone();
        }
        while cache.order.len() >= CACHE_ENTRIES {
            if let Some(old) = cache.order.pop_front() {
                cache.entries.remove(&old);
            }
        }
        let e = Arc::new(Entry::default());
        cache.entries.insert(key.clone(), e.clone());
        cache.order.push_back(key);
        e
    }
}

/// The API error of a store failure, naming `field` when it is an unknown id.
pub(crate) fn naming(e: StoreError, field: &str) -> ApiError {
    let unknown = matches!(
        e,
        StoreError::UnknownStudy { .. } | StoreError::UnknownEvaluation { .. }
    );
    let api = ApiError::from(e);
    if unknown { api.field(field) } else { api }
}

/// Loads (flying it if needed) the flight of evaluation `eid` of study `id`. Blocking.
fn load_flight(
    cache: &ReplayCache,
    db: &FsPath,
    id: i64,
    eid: i64,
) -> Result<(Arc<Entry>, Arc<Flight>), ApiError> {
    let store = Store::open_writable(db, false, StoreOptions::default())?;
    let study = store.study(id).map_err(|e| naming(e, "id"))?;
    let row = store
        .evaluation(eid)
        .map_err(|e| naming(e, "evaluation_id"))?;
    if row.study_id != id {
        return Err(ApiError::not_found(format!(
            "study {id} has no evaluation {eid} (it belongs to study {})",
            row.study_id
        ))
        .field("evaluation_id"));
    }
    let entry = cache.entry(Key {
        db: db.to_path_buf(),
        study: id,
        evaluation: eid,
        study_created_at: study.created_at.clone(),
        evaluation_finished_at: row.finished_at.clone(),
    });
    let mut slot = entry.flight.lock().unwrap_or_else(|e| e.into_inner());
    if let Some(flight) = slot.as_ref() {
        return Ok((entry.clone(), flight.clone()));
    }
    let config = runner::study_config(&study)?;
    let reps = runner::representatives(&store, &study)?;
    let rep = reps.get(row.cluster).ok_or_else(|| {
        ApiError::internal(format!(
            "evaluation {eid} names cluster {} of {}",
            row.cluster,
            reps.len()
        ))
    })?;
    let (data, _flown) = report::flight_log(&store, id, eid).map_err(|e| match e {
        // A design the flight cannot even start with (e.g. no trim): nothing to replay.
        StudyError::Flight(_) => ApiError::new(
            StatusCode::UNPROCESSABLE_ENTITY,
            format!("evaluation {eid} has no flight to replay: {e}"),
        )
        .field("evaluation_id"),
        other => other.into(),
    })?;
    let log: FlightLog = serde_json::from_slice(&data).map_err(|e| {
        ApiError::internal(format!(
            "stored flight log of evaluation {eid} is unreadable: {e}"
        ))
    })?;
    // The same realisation the study's evaluator flew (`FlightEvaluator`), on the study's robot
    // rebuilt from its record (409 naming the file when one changed).
    let robot = jc_study::study_robot(&study)?
        .realise(&rep.params)
        .map_err(|e| ApiError::internal(format!("design {}: {e}", rep.design_id)))?;
    let flight = Arc::new(Flight {
        study_id: id,
        evaluation_id: eid,
        design_id: rep.design_id,
        cluster: row.cluster,
        robot,
        track: config.track,
        log,
        scenario: None,
    });
    *slot = Some(flight.clone());
    drop(slot);
    Ok((entry, flight))
}

/// A waypoint of the replay JSON.
#[derive(Serialize)]
struct WaypointView {
    time_s: f64,
    position_m: [f64; 3],
    hover: bool,
}

/// The reference path and waypoints of the replay JSON.
#[derive(Serialize)]
struct TrackView {
    name: String,
    waypoints: Vec<WaypointView>,
    /// `[t, x, y, z]` rows at the scene rate.
    reference: Vec<[f64; 4]>,
}

/// The replay JSON: the flight log's samples plus what a page needs to plot them.
#[derive(Serialize)]
struct ReplayView<'a> {
    study_id: i64,
    evaluation_id: i64,
    design_id: u32,
    cluster: usize,
    duration_s: f64,
    jets: &'a [String],
    joint_names: &'a [String],
    samples: &'a [jc_flight::LogSample],
    track: TrackView,
    /// The scenario flown, for a scenario's replay; absent for the evaluation's own flight.
    #[serde(skip_serializing_if = "Option::is_none")]
    scenario: Option<&'a ScenarioOf>,
}

fn replay_view(f: &Flight) -> ReplayView<'_> {
    let spec = f.track.spec();
    let (start, end) = (f.track.start_time_s(), f.track.end_time_s());
    let reference = scene::reference_points(&f.track);
    let n = reference.len().saturating_sub(1).max(1) as f64;
    let duration_s = match (f.log.samples.first(), f.log.samples.last()) {
        (Some(a), Some(b)) => b.time_s - a.time_s,
        _ => 0.0,
    };
    ReplayView {
        study_id: f.study_id,
        evaluation_id: f.evaluation_id,
        design_id: f.design_id,
        cluster: f.cluster,
        duration_s,
        jets: &f.robot.jets,
        joint_names: &f.log.joint_names,
        samples: &f.log.samples,
        scenario: f.scenario.as_ref(),
        track: TrackView {
            name: spec.name.clone(),
            waypoints: spec
                .waypoints
                .iter()
                .map(|w| WaypointView {
                    time_s: w.time_s,
                    position_m: w.position_m,
                    hover: w.hover,
                })
                .collect(),
            reference: reference
                .iter()
                .enumerate()
                .map(|(k, p)| [start + (end - start) * k as f64 / n, p[0], p[1], p[2]])
                .collect(),
        },
    }
}

/// The flight of evaluation `eid` of study `id` in database `db`, flown if needed (kept in
/// `cache`). Blocking.
pub fn flight(
    cache: &ReplayCache,
    db: &FsPath,
    id: i64,
    eid: i64,
) -> Result<Arc<Flight>, ApiError> {
    load_flight(cache, db, id, eid).map(|(_, f)| f)
}

/// The replay JSON of evaluation `eid` of study `id` (flying it if needed). Blocking.
pub fn replay_json(
    cache: &ReplayCache,
    db: &FsPath,
    id: i64,
    eid: i64,
) -> Result<Vec<u8>, ApiError> {
    let (_, flight) = load_flight(cache, db, id, eid)?;
    serde_json::to_vec(&replay_view(&flight))
        .map_err(|e| ApiError::internal(format!("replay of evaluation {eid}: {e}")))
}

/// The framed meshcat commands of the replay of evaluation `eid` under `prefix` (flying it
/// if needed; encoded once per prefix). Blocking.
pub fn scene_frames(
    cache: &ReplayCache,
    db: &FsPath,
    id: i64,
    eid: i64,
    prefix: &str,
) -> Result<Bytes, ApiError> {
    scene::validate_prefix(prefix)
        .map_err(|e| ApiError::bad_request(e.to_string()).field("prefix"))?;
    let (entry, flight) = load_flight(cache, db, id, eid)?;
    let mut scenes = entry.scenes.lock().unwrap_or_else(|e| e.into_inner());
    if let Some(bytes) = scenes.get(prefix) {
        return Ok(bytes.clone());
    }
    let (commands, _) = scene::replay_scene(&flight.robot, &flight.log, &flight.track, prefix)
        .map_err(|e| match e {
            SceneError::Log(_) => ApiError::new(
                StatusCode::UNPROCESSABLE_ENTITY,
                format!("evaluation {eid} has no flight to replay: {e}"),
            )
            .field("evaluation_id"),
            SceneError::Prefix { .. } => ApiError::bad_request(e.to_string()).field("prefix"),
            SceneError::Visual { .. } => ApiError::internal(e.to_string()),
        })?;
    let bytes = Bytes::from(frame(&commands));
    if scenes.len() >= SCENES_PER_ENTRY {
        scenes.clear(); // a page uses one or two prefixes; never let a client grow this
    }
    scenes.insert(prefix.to_owned(), bytes.clone());
    Ok(bytes)
}

/// The query keys naming a scenario of a stress test's draw, and `prefix` of the scene.
const SCENARIO_KEYS_AND_PREFIX: [&str; 5] = ["scenarios", "count", "seed", "scenario", "prefix"];

/// The scenario a replay query names (`scenario` K of the draw `scenarios`, `count`, `seed`),
/// or `None` for the evaluation's own flight; `extra` are the other keys the route takes.
fn scenario_query(
    raw: Option<&str>,
    extra: &[&str],
    state: &AppState,
) -> Result<Option<(stress::StressParams, usize)>, ApiError> {
    let mut allowed = vec!["scenarios", "count", "seed", "scenario"];
    allowed.extend_from_slice(extra);
    let pairs = parse_query(raw, &allowed)?;
    let Some((_, k)) = pairs.iter().rev().find(|(key, _)| key == "scenario") else {
        if let Some((key, _)) = pairs
            .iter()
            .find(|(key, _)| ["scenarios", "count", "seed"].contains(&key.as_str()))
        {
            return Err(ApiError::invalid(
                key.clone(),
                format!("{key} names a scenario draw, but no scenario (the index K) is given"),
            )
            .field("scenario"));
        }
        return Ok(None);
    };
    let k = k.parse::<usize>().map_err(|_| {
        ApiError::invalid(
            "scenario",
            format!("scenario '{k}' is not an index (0, 1, …)"),
        )
    })?;
    Ok(Some((stress::StressParams::from_query(&pairs, state)?, k)))
}

/// `GET /api/studies/{id}/evaluations/{eid}/replay`: the flight's time series; with
/// `scenario=K` (and `scenarios`, `count`, `seed`) scenario K of that stress test's draw.
async fn replay(
    State(state): State<Arc<AppState>>,
    Path((id, eid)): Path<(String, String)>,
    RawQuery(raw): RawQuery,
) -> Result<Response, ApiError> {
    let id = parse_id(&id, "id")?;
    let eid = parse_id(&eid, "evaluation_id")?;
    let scenario = scenario_query(raw.as_deref(), &[], &state)?;
    let body = blocking(move || match scenario {
        None => replay_json(&state.replays, &state.db_path, id, eid),
        Some((params, k)) => {
            let flight = stress::scenario_flight(&state, id, eid, &params, k)?;
            serde_json::to_vec(&replay_view(&flight))
                .map_err(|e| ApiError::internal(format!("replay of scenario {k}: {e}")))
        }
    })
    .await?;
    Ok(([(header::CONTENT_TYPE, "application/json")], body).into_response())
}

/// `GET /api/studies/{id}/evaluations/{eid}/scene?prefix=/replay`: the meshcat commands of
/// the replay, each framed as `[u32 little-endian length][msgpack]`.
async fn scene_bytes(
    State(state): State<Arc<AppState>>,
    Path((id, eid)): Path<(String, String)>,
    RawQuery(raw): RawQuery,
) -> Result<Response, ApiError> {
    let id = parse_id(&id, "id")?;
    let eid = parse_id(&eid, "evaluation_id")?;
    let pairs = parse_query(raw.as_deref(), &SCENARIO_KEYS_AND_PREFIX)?;
    let prefix = pairs
        .iter()
        .rev()
        .find(|(k, _)| k == "prefix")
        .map(|(_, v)| v.clone())
        .unwrap_or_else(|| scene::DEFAULT_PREFIX.to_owned());
    let scenario = scenario_query(raw.as_deref(), &["prefix"], &state)?;
    let body = blocking(move || match scenario {
        None => scene_frames(&state.replays, &state.db_path, id, eid, &prefix),
        Some((params, k)) => {
            scene::validate_prefix(&prefix)
                .map_err(|e| ApiError::bad_request(e.to_string()).field("prefix"))?;
            let flight = stress::scenario_flight(&state, id, eid, &params, k)?;
            let (commands, _) =
                scene::replay_scene(&flight.robot, &flight.log, &flight.track, &prefix)
                    .map_err(|e| ApiError::internal(e.to_string()))?;
            Ok(Bytes::from(frame(&commands)))
        }
    })
    .await?;
    Ok(([(header::CONTENT_TYPE, "application/octet-stream")], body).into_response())
}
