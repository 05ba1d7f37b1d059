//! The stress test of a stored evaluation (`docs/api.md`, `docs/scenarios.md`): its (design,
//! weights) flown nominally and on every scenario of a draw of one of the server's scenario
//! sets, on a thread of its own so the study manager's workers keep their cores. A finished
//! test is written to the study database (`stress_results`, the record `jetcodesign stress
//! --study` writes too), and asking for one answers from there, so results survive a restart;
//! memory keeps only the progress of running tests (and a result the database refused). One
//! scenario of a draw can be flown again with its log for the replay view
//! ([`scenario_flight`]); [`list`] gives an evaluation's stored tests.

use std::collections::{HashMap, VecDeque};
use std::path::{Path as FsPath, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

use axum::Json;
use axum::extract::{Path, RawQuery, State};
use axum::http::StatusCode;
use jc_flight::{FlightOptions, FlightSettings, Perturbation, QpBackend, fly_with};
use jc_model::robot::Robot;
use jc_store::{Store, StoreOptions, StressKey, StressResultRow};
use jc_study::report::{self, LOG_RATE_HZ};
use jc_study::scenarios::stored::{self, FlownNetwork};
pub use jc_study::scenarios::stored::{ScenarioView, SetView, StressResult};
use jc_study::scenarios::stress::{
    FlightOutcome, JetResolution, ObjectiveStatistics, Worst, run_parallel, scenario_options,
    statistics,
};
use jc_study::scenarios::{DEFAULT_ALPHA, draw};
use serde::Serialize;
use serde_json::{Map, Value};

use crate::api::replay::{Flight, naming};
use crate::api::{JsonObject, parse_id, parse_query};
use crate::error::{ApiError, blocking};
use crate::state::AppState;

/// The most scenarios one stress test over the API may fly (the CLI allows more).
pub const MAX_API_SCENARIOS: usize = 256;

/// The defaults of `scenarios`, `count` and `seed`.
pub const DEFAULT_SET: &str = "lab";
pub const DEFAULT_COUNT: usize = 8;
pub const DEFAULT_SEED: u64 = 1;

/// Threads one stress test flies on: one, so a stress never takes a running study's cores.
const STRESS_THREADS: usize = 1;

/// Stress tests kept in memory (running, or done but refused by the database; oldest dropped
/// first), and scenario flights kept for replays.
const CACHE_ENTRIES: usize = 32;
const FLIGHT_ENTRIES: usize = 4;

/// Which stress test: a set of this server by name, a count and a seed.
#[derive(Debug, Clone, PartialEq)]
pub struct StressParams {
    pub set: String,
    pub count: usize,
    pub seed: u64,
}

fn set_name(name: &str, state: &AppState) -> Result<String, ApiError> {
    if name.contains('/') || name.contains('\\') || name.ends_with(".toml") {
        return Err(ApiError::invalid(
            "scenarios",
            format!(
                "scenarios '{name}' looks like a path: name one of this server's scenario sets ({}; start it with serve --scenarios NAME=FILE)",
                state.scenario_sets.names().join(", ")
            ),
        ));
    }
    if state.scenario_sets.get(name).is_none() {
        return Err(ApiError::invalid(
            "scenarios",
            format!(
                "no scenario set '{name}' on this server (it offers {})",
                state.scenario_sets.names().join(", ")
            ),
        ));
    }
    Ok(name.to_string())
}

fn check_count(count: i128) -> Result<usize, ApiError> {
    if count < 1 || count > MAX_API_SCENARIOS as i128 {
        return Err(ApiError::invalid(
            "count",
            format!("count {count} must be 1 to {MAX_API_SCENARIOS}"),
        ));
    }
    Ok(count as usize)
}

impl StressParams {
    /// From a JSON body (`POST …/stress`); absent keys take their defaults.
    fn from_body(body: &Map<String, Value>, state: &AppState) -> Result<Self, ApiError> {
        for key in body.keys() {
            if !["scenarios", "count", "seed"].contains(&key.as_str()) {
                return Err(ApiError::invalid(
                    key.clone(),
                    format!("unknown key '{key}' (expected scenarios, count, seed)"),
                ));
            }
        }
        let set = match body.get("scenarios") {
            None | Some(Value::Null) => DEFAULT_SET.to_string(),
            Some(Value::String(s)) => set_name(s, state)?,
            Some(v) => {
                return Err(ApiError::invalid(
                    "scenarios",
                    format!("scenarios must be a set name, not {v}"),
                ));
            }
        };
        let count = match body.get("count") {
            None | Some(Value::Null) => DEFAULT_COUNT,
            Some(v) => match v.as_i64() {
                Some(n) => check_count(n as i128)?,
                None => {
                    return Err(ApiError::invalid(
                        "count",
                        format!("count must be an integer, not {v}"),
                    ));
                }
            },
        };
        let seed = match body.get("seed") {
            None | Some(Value::Null) => DEFAULT_SEED,
            Some(v) => v.as_u64().ok_or_else(|| {
                ApiError::invalid("seed", format!("seed must be an integer ≥ 0, not {v}"))
            })?,
        };
        Ok(Self { set, count, seed })
    }

    /// From query pairs (`GET …/stress`, the scenario replay); absent keys take their defaults.
    pub fn from_query(pairs: &[(String, String)], state: &AppState) -> Result<Self, ApiError> {
        let get = |k: &str| pairs.iter().rev().find(|(key, _)| key == k).map(|(_, v)| v);
        let set = match get("scenarios") {
            None => DEFAULT_SET.to_string(),
            Some(s) => set_name(s, state)?,
        };
        let count = match get("count") {
            None => DEFAULT_COUNT,
            Some(s) => check_count(s.parse::<i128>().map_err(|_| {
                ApiError::invalid("count", format!("count '{s}' is not an integer"))
            })?)?,
        };
        let seed = match get("seed") {
            None => DEFAULT_SEED,
            Some(s) => s.parse::<u64>().map_err(|_| {
                ApiError::invalid("seed", format!("seed '{s}' is not an integer ≥ 0"))
            })?,
        };
        Ok(Self { set, count, seed })
    }
}

/// Identifies a stress test; the study's creation time tells a re-created study apart.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
struct Key {
    db: PathBuf,
    study: i64,
    evaluation: i64,
    study_created_at: String,
    set_hash: String,
    count: usize,
    seed: u64,
    /// The `lab-nn` network the scenarios fly (SHA-256), if any.
    network: Option<String>,
}

/// A stress test running, or done and not in the database.
struct Job {
    done: AtomicUsize,
    total: usize,
    result: Mutex<Option<Result<Done, String>>>,
}

/// A finished stress test and whether the database took it.
#[derive(Clone)]
struct Done {
    result: Arc<StressResult>,
    stored: bool,
}

#[derive(Default)]
struct Jobs {
    jobs: HashMap<Key, Arc<Job>>,
    order: VecDeque<Key>,
    flights: VecDeque<((Key, usize), Arc<Flight>)>,
}

/// The stress tests of one server (shared with the threads flying them, which drop their
/// job once its result is in the database).
#[derive(Default)]
pub struct StressCache {
    jobs: Arc<Mutex<Jobs>>,
}

/// What `GET …/stress` answers.
#[derive(Serialize)]
pub struct StressState {
    /// `running` or `done`.
    pub state: &'static str,
    /// Flights finished (the nominal one and the scenarios) and to fly.
    pub done: usize,
    pub total: usize,
    pub result: Option<StressResult>,
    /// Whether the result is the one stored in the study database (false while running, and
    /// for a result the database refused).
    pub stored: bool,
}

/// What a stress flies: a stored evaluation, its set and its draw.
struct Subject {
    key: Key,
    design_id: u32,
    robot: Robot,
    settings: FlightSettings,
    backend: QpBackend,
    /// The name this server offers the set by.
    set_name: String,
    /// Its TOML text, stored with the result.
    set_text: String,
    options: FlightOptions,
    jet: JetResolution,
    network: Option<FlownNetwork>,
    perturbations: Vec<Perturbation>,
}

/// The network a `lab-nn` set flies on this server: its first `--jet-nn` network, else the
/// study's own (as `jetcodesign stress` takes the study's when no `--jet-nn` is given).
fn network(state: &AppState, study_options: &FlightOptions) -> Option<PathBuf> {
    let names = state.jet_networks.names();
    names
        .first()
        .and_then(|n| state.jet_networks.get(n))
        .map(FsPath::to_path_buf)
        .or_else(|| study_options.jet_nn.clone())
}

/// Loads evaluation `eid` of study `id` and draws `params` on its robot. Blocking.
fn subject(
    state: &AppState,
    id: i64,
    eid: i64,
    params: &StressParams,
) -> Result<Subject, ApiError> {
    let store = Store::open_writable(&state.db_path, false, StoreOptions::default())?;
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
    let flight = report::stored_flight(&store, id, eid)?;
    let (set, hash) = state.scenario_sets.get(&params.set).ok_or_else(|| {
        ApiError::invalid("scenarios", format!("no scenario set '{}'", params.set))
    })?;
    let perturbations = draw(set, params.count, params.seed, &flight.robot)
        .map_err(|e| ApiError::invalid("scenarios", e.to_string()))?;
    let net = network(state, &flight.settings.options);
    let (options, jet) = scenario_options(set, &flight.settings.options, net.as_deref());
    let flown = stored::flown_network(&options).map_err(ApiError::internal)?;
    Ok(Subject {
        key: Key {
            db: state.db_path.clone(),
            study: id,
            evaluation: eid,
            study_created_at: study.created_at.clone(),
            set_hash: hash.to_string(),
            count: params.count,
            seed: params.seed,
            network: flown.as_ref().map(|n| n.sha256.clone()),
        },
        design_id: flight.design_id,
        robot: flight.robot,
        settings: flight.settings,
        backend: flight.backend,
        set_name: params.set.clone(),
        set_text: state
            .scenario_sets
            .text(&params.set)
            .unwrap_or_default()
            .to_string(),
        options,
        jet,
        network: flown,
        perturbations,
    })
}

impl Subject {
    /// What its result is stored under in the study database.
    fn stored_key(&self) -> StressKey {
        stored::key(
            self.key.study,
            self.key.evaluation,
            &self.set_view(),
            DEFAULT_ALPHA,
            &self.jet,
            self.network.as_ref(),
        )
    }

    fn set_view(&self) -> SetView {
        SetView {
            name: self.set_name.clone(),
            sha256: self.key.set_hash.clone(),
            count: self.key.count,
            seed: self.key.seed,
        }
    }

    /// Writes `result` to the study database.
    fn store(&self, result: &StressResult) -> Result<(), String> {
        let record = stored::record(result, &self.set_text, self.network.as_ref())?;
        let store = Store::open_writable(&self.key.db, false, StoreOptions::default())
            .map_err(|e| e.to_string())?;
        store
            .insert_stress_result(&record)
            .map(|_| ())
            .map_err(|e| e.to_string())
    }

    /// The settings of job `job`: 0 the nominal flight, `i + 1` scenario `i`.
    fn settings_of(&self, job: usize) -> FlightSettings {
        match job {
            0 => self.settings.clone(),
            i => FlightSettings {
                options: self.options.clone(),
                perturbation: self.perturbations[i - 1].clone(),
                ..self.settings.clone()
            },
        }
    }

    /// Flies every job and computes the statistics (as `jetcodesign stress` does).
    fn run(&self, done: &AtomicUsize) -> Result<StressResult, String> {
        let jobs = self.perturbations.len() + 1;
        let progress = |n: usize| done.store(n, Ordering::Relaxed);
        let flown = run_parallel(jobs, Some(STRESS_THREADS), &progress, |job| {
            FlightOutcome::of(&fly_with(&self.robot, &self.settings_of(job), self.backend))
        })
        .map_err(|e| e.to_string())?;
        let nominal = flown[0].clone();
        let outcomes = flown[1..].to_vec();
        let stats = statistics(&nominal, &outcomes, DEFAULT_ALPHA).map_err(|e| e.to_string())?;
        Ok(StressResult {
            study_id: self.key.study,
            evaluation_id: self.key.evaluation,
            design_id: self.design_id,
            set: self.set_view(),
            jet: self.jet.clone(),
            nominal_options: self.settings.options.clone(),
            scenario_options: self.options.clone(),
            alpha: DEFAULT_ALPHA,
            nominal,
            statistics: stats,
            scenarios: outcomes
                .into_iter()
                .enumerate()
                .map(|(index, outcome)| ScenarioView { index, outcome })
                .collect(),
        })
    }
}

impl StressCache {
    fn job(&self, key: &Key) -> Option<Arc<Job>> {
        let jobs = self.jobs.lock().unwrap_or_else(|e| e.into_inner());
        jobs.jobs.get(key).cloned()
    }

    /// Starts the stress of `subject` on a thread of its own unless it is cached or running.
    fn start(&self, subject: Subject) -> Arc<Job> {
        let mut jobs = self.jobs.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(job) = jobs.jobs.get(&subject.key) {
            // A failed run (e.g. a thread that could not start) is retried.
            let failed = matches!(
                *job.result.lock().unwrap_or_else(|e| e.into_inner()),
                Some(Err(_))
            );
            if !failed {
                return job.clone();
            }
        }
        while jobs.order.len() >= CACHE_ENTRIES {
            if let Some(old) = jobs.order.pop_front() {
                jobs.jobs.remove(&old);
            }
        }
        let job = Arc::new(Job {
            done: AtomicUsize::new(0),
            total: subject.perturbations.len() + 1,
            result: Mutex::new(None),
        });
        jobs.order.retain(|k| k != &subject.key);
        jobs.order.push_back(subject.key.clone());
        jobs.jobs.insert(subject.key.clone(), job.clone());
        let running = job.clone();
        let all = Arc::clone(&self.jobs);
        let spawned = std::thread::Builder::new()
            .name("stress".into())
            .spawn(move || {
                let out = subject.run(&running.done);
                let stored = match &out {
                    Ok(result) => match subject.store(result) {
                        Ok(()) => true,
                        Err(e) => {
                            eprintln!(
                                "stress test of evaluation {} not stored (kept in memory): {e}",
                                subject.key.evaluation
                            );
                            false
                        }
                    },
                    Err(_) => false,
                };
                if stored {
                    // In the database now, answered from there: the job leaves memory.
                    let mut jobs = all.lock().unwrap_or_else(|e| e.into_inner());
                    if jobs
                        .jobs
                        .get(&subject.key)
                        .is_some_and(|j| Arc::ptr_eq(j, &running))
                    {
                        jobs.jobs.remove(&subject.key);
                        jobs.order.retain(|k| k != &subject.key);
                    }
                }
                // For a request that found the job before it left.
                *running.result.lock().unwrap_or_else(|e| e.into_inner()) =
                    Some(out.map(|r| Done {
                        result: Arc::new(r),
                        stored,
                    }));
            });
        if let Err(e) = spawned {
            *job.result.lock().unwrap_or_else(|e| e.into_inner()) =
                Some(Err(format!("cannot start the stress thread: {e}")));
        }
        job
    }
}

fn view(job: &Job) -> Result<StressState, ApiError> {
    let result = job.result.lock().unwrap_or_else(|e| e.into_inner()).clone();
    match result {
        None => Ok(StressState {
            state: "running",
            done: job.done.load(Ordering::Relaxed),
            total: job.total,
            result: None,
            stored: false,
        }),
        Some(Ok(d)) => Ok(StressState {
            state: "done",
            done: job.total,
            total: job.total,
            result: Some((*d.result).clone()),
            stored: d.stored,
        }),
        Some(Err(e)) => Err(ApiError::internal(format!("the stress test failed: {e}"))),
    }
}

/// The answer of a stored result.
fn stored_view(row: &StressResultRow) -> Result<StressState, ApiError> {
    let result = stored::result(row).map_err(ApiError::internal)?;
    let total = result.set.count + 1;
    Ok(StressState {
        state: "done",
        done: total,
        total,
        result: Some(result),
        stored: true,
    })
}

/// The test of `subject` as it stands: running (or kept) in memory, else stored, else `None`.
/// Memory is asked first: a job leaves it only once its result is in the database, so a test
/// is never missed between the two.
fn find(state: &AppState, subject: &Subject) -> Result<Option<StressState>, ApiError> {
    if let Some(job) = state.stress.job(&subject.key) {
        return view(&job).map(Some);
    }
    let store = Store::open_writable(&state.db_path, false, StoreOptions::default())?;
    match store.stress_result(&subject.stored_key())? {
        Some(row) => stored_view(&row).map(Some),
        None => Ok(None),
    }
}

/// `POST /api/studies/{id}/evaluations/{eid}/stress`: starts (or finds, in memory or in the
/// database) the stress test; 202 while it runs, 200 once done.
pub async fn start(
    State(state): State<Arc<AppState>>,
    Path((id, eid)): Path<(String, String)>,
    JsonObject(body): JsonObject,
) -> Result<(StatusCode, Json<StressState>), ApiError> {
    let id = parse_id(&id, "id")?;
    let eid = parse_id(&eid, "evaluation_id")?;
    let params = StressParams::from_body(&body, &state)?;
    let view = blocking(move || {
        let subject = subject(&state, id, eid, &params)?;
        match find(&state, &subject)? {
            Some(found) => Ok(found),
            None => view(&state.stress.start(subject)),
        }
    })
    .await?;
    let status = if view.state == "done" {
        StatusCode::OK
    } else {
        StatusCode::ACCEPTED
    };
    Ok((status, Json(view)))
}

/// `GET /api/studies/{id}/evaluations/{eid}/stress?scenarios=&count=&seed=`: progress and
/// result; 404 naming `scenarios` when no such stress was started.
pub async fn show(
    State(state): State<Arc<AppState>>,
    Path((id, eid)): Path<(String, String)>,
    RawQuery(raw): RawQuery,
) -> Result<Json<StressState>, ApiError> {
    let id = parse_id(&id, "id")?;
    let eid = parse_id(&eid, "evaluation_id")?;
    let pairs = parse_query(raw.as_deref(), &["scenarios", "count", "seed"])?;
    let params = StressParams::from_query(&pairs, &state)?;
    let view = blocking(move || {
        let subject = subject(&state, id, eid, &params)?;
        find(&state, &subject)?.ok_or_else(|| {
            ApiError::not_found(format!(
                "no stress test of evaluation {eid} on {} × {} (seed {}) was started (POST it)",
                params.set, params.count, params.seed
            ))
            .field("scenarios")
        })
    })
    .await?;
    Ok(Json(view))
}

/// The flight of scenario `k` of `params`' draw on evaluation `eid`, with its log, for the
/// replay view (kept for the last few). Blocking.
pub fn scenario_flight(
    state: &AppState,
    id: i64,
    eid: i64,
    params: &StressParams,
    k: usize,
) -> Result<Arc<Flight>, ApiError> {
    let subject = subject(state, id, eid, params)?;
    if k >= params.count {
        return Err(ApiError::invalid(
            "scenario",
            format!(
                "scenario {k} is not in a draw of {} (indices 0 to {})",
                params.count,
                params.count - 1
            ),
        ));
    }
    let cache_key = (subject.key.clone(), k);
    {
        let jobs = state.stress.jobs.lock().unwrap_or_else(|e| e.into_inner());
        if let Some((_, f)) = jobs.flights.iter().find(|(key, _)| key == &cache_key) {
            return Ok(f.clone());
        }
    }
    let settings = FlightSettings {
        log_rate_hz: Some(LOG_RATE_HZ),
        ..subject.settings_of(k + 1)
    };
    let flown = fly_with(&subject.robot, &settings, subject.backend);
    let outcome = FlightOutcome::of(&flown);
    let result = flown.map_err(|e| {
        ApiError::new(
            StatusCode::UNPROCESSABLE_ENTITY,
            format!("scenario {k} has no flight to replay: {e}"),
        )
        .field("scenario")
    })?;
    let store = Store::open_writable(&state.db_path, false, StoreOptions::default())?;
    let cluster = store.evaluation(eid)?.cluster;
    let flight = Arc::new(Flight {
        study_id: id,
        evaluation_id: eid,
        design_id: subject.design_id,
        cluster,
        robot: subject.robot.clone(),
        track: subject.settings.track.clone(),
        log: result.log.unwrap_or_default(),
        scenario: Some(crate::api::replay::ScenarioOf {
            index: k,
            set: params.set.clone(),
            count: params.count,
            seed: params.seed,
            outcome,
        }),
    });
    let mut jobs = state.stress.jobs.lock().unwrap_or_else(|e| e.into_inner());
    if jobs.flights.len() >= FLIGHT_ENTRIES {
        jobs.flights.pop_front();
    }
    jobs.flights.push_back((cache_key, flight.clone()));
    Ok(flight)
}

/// A stored stress test as [`list`] gives it.
#[derive(Debug, Serialize)]
pub struct StoredStress {
    pub id: i64,
    pub set: SetView,
    pub alpha: f64,
    pub jet: JetResolution,
    /// UTC, ISO 8601.
    pub created_at: String,
    pub summary: StressSummary,
}

/// The statistics of a stored stress test without its failures' list.
#[derive(Debug, Serialize)]
pub struct StressSummary {
    pub scenarios: usize,
    pub flown: usize,
    pub failure_probability: f64,
    pub objectives: Vec<ObjectiveStatistics>,
    pub worst: Worst,
}

/// `GET /api/studies/{id}/evaluations/{eid}/stress-results`: the evaluation's stored stress
/// tests, oldest first (those `jetcodesign stress --study` stored too); the full result of one
/// is the `GET …/stress` of its set, count and seed.
pub async fn list(
    State(state): State<Arc<AppState>>,
    Path((id, eid)): Path<(String, String)>,
) -> Result<Json<Vec<StoredStress>>, ApiError> {
    let id = parse_id(&id, "id")?;
    let eid = parse_id(&eid, "evaluation_id")?;
    let list = blocking(move || {
        let store = Store::open_writable(&state.db_path, false, StoreOptions::default())?;
        store.study(id).map_err(|e| naming(e, "id"))?;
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
        store
            .stress_results(id, eid)?
            .iter()
            .map(|row| {
                let r = stored::result(row).map_err(ApiError::internal)?;
                let s = r.statistics;
                Ok(StoredStress {
                    id: row.id,
                    set: r.set,
                    alpha: r.alpha,
                    jet: r.jet,
                    created_at: row.created_at.clone(),
                    summary: StressSummary {
                        scenarios: s.scenarios,
                        flown: s.flown,
                        failure_probability: s.failure_probability,
                        objectives: s.objectives,
                        worst: s.worst,
                    },
                })
            })
            .collect::<Result<Vec<_>, ApiError>>()
    })
    .await?;
    Ok(Json(list))
}
