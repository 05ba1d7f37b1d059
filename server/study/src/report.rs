//! Reading studies back: fronts, summaries, the export of every evaluation, flight logs.

use std::collections::BTreeMap;
use std::io::Write;

use jc_flight::WEIGHT_NAMES;
use jc_optimize::pareto::non_dominated;
use serde::Serialize;

use crate::config::StudyConfig;
use crate::error::StudyError;
use crate::evaluator::{Candidate, FlightEvaluator};
use crate::persist::StudyStore;
use crate::pruning::PrunedBound;
use crate::records::EvaluationRow;
use crate::runner::study_config;

/// Rate of the replay logs recorded on demand (Hz).
pub const LOG_RATE_HZ: f64 = 50.0;

/// Positions (into `rows`) of the study's front: its feasible, non-dominated evaluations,
/// by increasing MSE_total then E.
pub fn front(rows: &[EvaluationRow]) -> Vec<usize> {
    let feasible: Vec<usize> = (0..rows.len())
        .filter(|&i| rows[i].feasible && rows[i].objectives.is_some())
        .collect();
    let points: Vec<Vec<f64>> = feasible
        .iter()
        .map(|&i| rows[i].objectives.map(|o| o.to_vec()).unwrap_or_default())
        .collect();
    let mut out: Vec<usize> = non_dominated(&points)
        .into_iter()
        .map(|k| feasible[k])
        .collect();
    out.sort_by(|&a, &b| {
        let (oa, ob) = (
            rows[a].objectives.unwrap_or_default(),
            rows[b].objectives.unwrap_or_default(),
        );
        oa[0]
            .total_cmp(&ob[0])
            .then(oa[1].total_cmp(&ob[1]))
            .then(a.cmp(&b))
    });
    out
}

/// One evaluation as exported and shown.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EvaluationView {
    pub evaluation_id: i64,
    pub generation: u64,
    pub index: usize,
    pub design_id: u32,
    pub cluster: usize,
    /// Weight multipliers by group name (w_x … w_uth).
    pub weights: BTreeMap<String, f64>,
    pub mse_total_m2: Option<f64>,
    pub energy_j: Option<f64>,
    pub feasible: bool,
    pub violation: f64,
    pub failure_reason: Option<String>,
    pub on_front: bool,
    pub wall_s: f64,
    pub finished_at: String,
    pub diagnostics: serde_json::Value,
    /// Lower bounds and flown time of a flight stopped because it could not survive
    /// selection (no objectives then; never on a front).
    pub pruned: Option<PrunedBound>,
    /// A robust evaluation's scenarios by index; absent for a single flight.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub scenarios: Vec<crate::robust::ScenarioRecord>,
    /// A robust evaluation's per-objective min and max over the scenarios that flew and its
    /// failure count (what the dashboard's whiskers draw); absent for a single flight.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub scenario_range: Option<crate::robust::ScenarioRange>,
}

/// Every evaluation of a study as views, flagged with front membership.
pub fn evaluation_views(rows: &[EvaluationRow]) -> Vec<EvaluationView> {
    let on_front: std::collections::HashSet<usize> = front(rows).into_iter().collect();
    rows.iter()
        .enumerate()
        .map(|(i, r)| {
            let diagnostics: serde_json::Value =
                serde_json::from_str(&r.diagnostics_json).unwrap_or(serde_json::Value::Null);
            let failure_reason = diagnostics
                .get("failure_reason")
                .and_then(|v| v.as_str())
                .map(str::to_string);
            EvaluationView {
                evaluation_id: r.id,
                generation: r.generation,
                index: r.index,
                design_id: r.design_id,
                cluster: r.cluster,
                weights: WEIGHT_NAMES
                    .iter()
                    .zip(r.weights)
                    .map(|(n, w)| (n.to_string(), w))
                    .collect(),
                mse_total_m2: r.objectives.map(|o| o[0]),
                energy_j: r.objectives.map(|o| o[1]),
                feasible: r.feasible,
                violation: r.violation,
                failure_reason,
                on_front: on_front.contains(&i),
                wall_s: r.wall_s,
                finished_at: r.finished_at.clone(),
                diagnostics,
                pruned: r.pruned,
                scenarios: r.scenarios.clone(),
                scenario_range: crate::robust::ScenarioRange::of(&r.scenarios),
            }
        })
        .collect()
}

/// What exact pruning did in a study.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PruningSummary {
    /// Whether the study prunes.
    pub enabled: bool,
    /// Evaluations stopped early.
    pub pruned: usize,
    /// Simulated flight time they did not fly (s): the evaluation's duration (the track's,
    /// times N in a robust study) minus each one's flown time.
    pub flight_time_saved_s: f64,
    /// Simulated flight time the study would fly without pruning (s), for the fraction saved;
    /// single flights that failed early count with what they flew, a robust evaluation that
    /// was not pruned with all of its N scenarios' time (their flown time is not stored).
    pub flight_time_s: f64,
}

impl PruningSummary {
    /// The pruning record of a study's evaluations.
    pub fn of(config: &StudyConfig, rows: &[EvaluationRow]) -> Self {
        let track_s = config.track.end_time_s();
        // A robust evaluation flies the track once per scenario; its flown time is the sum.
        let robust_s = config
            .robust
            .as_ref()
            .map(|r| track_s * r.scenario_count as f64);
        let evaluation_s = robust_s.unwrap_or(track_s);
        let pruned: Vec<&PrunedBound> = rows.iter().filter_map(|r| r.pruned.as_ref()).collect();
        // Folded from +0.0: `Sum` of no f64 is −0.0, which would print as "-0.0 s saved".
        let saved = pruned
            .iter()
            .map(|p| (evaluation_s - p.flown_s).max(0.0))
            .fold(0.0, |a, b| a + b);
        let flown = rows
            .iter()
            .map(|r| flown_s(r).or(robust_s).unwrap_or(0.0))
            .fold(0.0, |a, b| a + b);
        Self {
            enabled: config.pruning,
            pruned: pruned.len(),
            flight_time_saved_s: saved,
            flight_time_s: flown + saved,
        }
    }
}

/// The simulated time an evaluation flew (s): a pruned one's, or the flight diagnostics'
/// `flown_s`; `None` when neither is recorded.
pub fn flown_s(row: &EvaluationRow) -> Option<f64> {
    if let Some(p) = &row.pruned {
        return Some(p.flown_s);
    }
    let diagnostics: serde_json::Value = serde_json::from_str(&row.diagnostics_json).ok()?;
    diagnostics.get("flight")?.get("flown_s")?.as_f64()
}

/// Header of the CSV export.
pub fn csv_header() -> String {
    let mut cols = vec![
        "evaluation_id",
        "generation",
        "index",
        "design_id",
        "cluster",
    ];
    cols.extend(WEIGHT_NAMES);
    cols.extend([
        "mse_total_m2",
        "energy_j",
        "feasible",
        "violation",
        "on_front",
        "wall_s",
        "finished_at",
        "failure_reason",
        "pruned",
        "mse_total_lower_bound_m2",
        "energy_lower_bound_j",
        "pruned_flown_s",
    ]);
    cols.join(",")
}

/// The columns a robust study's export adds, per scenario i of `count`:
/// `scenario_<i>_feasible`, `_mse_total_m2`, `_energy_j`, `_violation`, `_failure_reason`.
pub fn scenario_csv_header(count: usize) -> String {
    (0..count)
        .flat_map(|i| {
            [
                "feasible",
                "mse_total_m2",
                "energy_j",
                "violation",
                "failure_reason",
            ]
            .map(|c| format!("scenario_{i}_{c}"))
        })
        .collect::<Vec<_>>()
        .join(",")
}

/// Writes every evaluation as CSV (numbers in Rust's shortest round-trip form; empty = none).
/// A robust study's rows carry its scenarios' columns after the others
/// ([`scenario_csv_header`]); other studies' exports have no such columns.
pub fn write_csv(views: &[EvaluationView], out: &mut dyn Write) -> std::io::Result<()> {
    let scenarios = views.iter().map(|v| v.scenarios.len()).max().unwrap_or(0);
    if scenarios > 0 {
        writeln!(out, "{},{}", csv_header(), scenario_csv_header(scenarios))?;
    } else {
        writeln!(out, "{}", csv_header())?;
    }
    let opt = |v: Option<f64>| v.map(|x| x.to_string()).unwrap_or_default();
    for v in views {
        let mut fields = vec![
            v.evaluation_id.to_string(),
            v.generation.to_string(),
            v.index.to_string(),
            v.design_id.to_string(),
            v.cluster.to_string(),
        ];
        fields.extend(WEIGHT_NAMES.iter().map(|n| v.weights[*n].to_string()));
        fields.extend([
            opt(v.mse_total_m2),
            opt(v.energy_j),
            v.feasible.to_string(),
            v.violation.to_string(),
            v.on_front.to_string(),
            v.wall_s.to_string(),
            v.finished_at.clone(),
            csv_quote(v.failure_reason.as_deref().unwrap_or("")),
            v.pruned.is_some().to_string(),
            opt(v.pruned.map(|p| p.mse_total_m2)),
            opt(v.pruned.map(|p| p.energy_j)),
            opt(v.pruned.map(|p| p.flown_s)),
        ]);
        for i in 0..scenarios {
            match v.scenarios.get(i) {
                Some(s) => fields.extend([
                    s.feasible.to_string(),
                    opt(s.objectives.map(|o| o[0])),
                    opt(s.objectives.map(|o| o[1])),
                    s.violation.to_string(),
                    csv_quote(s.failure_reason.as_deref().unwrap_or("")),
                ]),
                None => fields.extend(std::iter::repeat_n(String::new(), 5)),
            }
        }
        writeln!(out, "{}", fields.join(","))?;
    }
    Ok(())
}

/// Quotes a CSV field when it holds a separator, quote or line break (RFC 4180).
fn csv_quote(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// A stored evaluation's flight as its study flies it: the realised design, the flight
/// settings (no replay log, the nominal plant) and the QP backend.
pub struct StoredFlight {
    pub design_id: u32,
    pub robot: jc_model::Robot,
    pub settings: jc_flight::FlightSettings,
    pub backend: jc_flight::QpBackend,
    /// The study's track as it was given (`gates`, `short` or a file name).
    pub track_source: String,
}

/// The flight of evaluation `evaluation` of study `study`.
pub fn stored_flight(
    store: &dyn StudyStore,
    study: i64,
    evaluation: i64,
) -> Result<StoredFlight, StudyError> {
    let row = store.evaluation(evaluation)?;
    if row.study_id != study {
        return Err(StudyError::Inconsistent {
            study,
            reason: format!("evaluation {evaluation} belongs to study {}", row.study_id),
        });
    }
    let study_row = store.study(study)?;
    let config = study_config(&study_row)?;
    let reps = crate::runner::representatives(store, &study_row)?;
    let rep = reps
        .get(row.cluster)
        .ok_or_else(|| StudyError::Inconsistent {
            study,
            reason: format!(
                "evaluation {evaluation} names cluster {} of {}",
                row.cluster,
                reps.len()
            ),
        })?;
    let candidate = Candidate {
        cluster: row.cluster,
        design_id: rep.design_id,
        params: rep.params,
        weights: jc_flight::WeightMultipliers(row.weights),
    };
    let bench = crate::runner::study_robot(&study_row)?;
    let evaluator = FlightEvaluator::new(&config, &bench)?;
    Ok(StoredFlight {
        design_id: rep.design_id,
        robot: bench.realise(&candidate.params)?,
        settings: evaluator.settings(&candidate, None),
        backend: config.qp_backend,
        track_source: config.track_source.clone(),
    })
}

/// The replay log of an evaluation (JSON): the stored one, or flown again (flights are
/// deterministic, so it is the evaluated flight) and stored. Returns (log, freshly flown).
pub fn flight_log(
    store: &dyn StudyStore,
    study: i64,
    evaluation: i64,
) -> Result<(Vec<u8>, bool), StudyError> {
    let row = store.evaluation(evaluation)?;
    if row.study_id != study {
        return Err(StudyError::Inconsistent {
            study,
            reason: format!("evaluation {evaluation} belongs to study {}", row.study_id),
        });
    }
    if let Some((_, data)) = store.flight_log(evaluation)? {
        return Ok((data, false));
    }
    let flight = stored_flight(store, study, evaluation)?;
    let settings = jc_flight::FlightSettings {
        log_rate_hz: Some(LOG_RATE_HZ),
        ..flight.settings
    };
    let result = jc_flight::fly_with(&flight.robot, &settings, flight.backend)?;
    let log = result.log.unwrap_or_default();
    let data = serde_json::to_vec(&log).map_err(StudyError::json("flight log"))?;
    store.put_flight_log(evaluation, "json", &data)?;
    Ok((data, true))
}
