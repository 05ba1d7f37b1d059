//! The hand-off bundle of one stored evaluation: one `.tar` holding what a researcher takes to
//! CAD, a simulator or the lab (the design's URDF and MJCF with meshes, its weights as
//! multipliers and as the absolute MPC weights, the track, the flight options, the replay
//! log) and what re-flies it exactly: the study's robot record and variation spec, a design
//! file holding the one design, the weights in shortest round-trip form and the command line
//! (`README.md`, and `refly.json` as an argument list). The layout is in docs/api.md
//! ("The hand-off bundle").
//!
//! The re-fly is built from the study's own inputs, never from the exported URDF, whose joint
//! origins are rounded: `jetcodesign fly` with the recorded robot source, `--designs
//! designs.json --design ID`, `--weights` and the stored track, so its objectives are the
//! stored ones bit for bit. A robust study's evaluation adds its scenario set and stored
//! per-scenario outcomes, and one re-fly per scenario ([`robust`]); its top-level command then
//! flies the design in the ideal world.
//!
//! - [`refly`]: the command line and what it is expected to print.
//! - [`readme`]: the bundle's README.
//! - [`robust`]: a robust study's scenario set, its stored per-scenario outcomes and the
//!   per-scenario re-flies.
//! - [`stress`]: the evaluation's stored stress tests, with the command that flies each again.
//! - [`archive`]: the tar writer (fixed modes and times: the same evaluation gives the same bytes).

pub mod archive;
pub mod readme;
pub mod refly;
pub mod robust;
pub mod stress;

use std::collections::BTreeMap;
use std::path::Path;

use jc_design::io::{Format, read_designs, write_designs};
use jc_design::{Design, RobotRecord, Workbench};
use jc_flight::mpc::weights::Weights;
use jc_flight::{JetPlantKind, WeightMultipliers};
use serde::Serialize;

use crate::config::StudyConfig;
use crate::error::StudyError;
use crate::persist::StudyStore;
use crate::records::{EvaluationRow, StudyRow};
use crate::report::{EvaluationView, evaluation_views, flight_log};
use crate::runner::{representatives, study_config, study_robot};

pub use refly::{Expected, Refly};

/// The bundle of one evaluation, ready to write or send.
#[derive(Debug, Clone)]
pub struct Bundle {
    /// `study-{id}-evaluation-{eid}.tar`.
    pub file_name: String,
    /// The folder every member sits in: `study-{id}-evaluation-{eid}`.
    pub folder: String,
    /// Member paths inside `folder`, in archive order.
    pub members: Vec<String>,
    /// The tar archive.
    pub bytes: Vec<u8>,
    /// The command that re-flies the evaluation from inside the unpacked folder.
    pub refly: Refly,
    /// Whether the replay log was flown now (and stored) rather than read from the database.
    pub log_flown: bool,
}

/// The flight options of `options.json`: what the flight was flown with, the jet network named
/// by its path and SHA-256 (the user's file, never copied into the bundle).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BundleOptions {
    pub mpc_period_s: f64,
    /// The `--mpc-period-ms` that gives exactly `mpc_period_s`.
    pub mpc_period_ms: f64,
    pub qp: String,
    pub jet_plant: String,
    pub mpc_model: String,
    pub jet_nn: Option<JetNetwork>,
}

/// The jet network checkpoint a `lab-nn` flight reads.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct JetNetwork {
    pub path: String,
    pub sha256: String,
}

/// `weights.json`: the 8 multipliers by group name (the table `fly --weights-file` reads).
type WeightTable = BTreeMap<String, f64>;

/// `mpc-weights.json`: the multipliers and the absolute weights of the MPC's cost they give.
#[derive(Debug, Clone, PartialEq, Serialize)]
struct MpcWeights {
    multipliers: WeightTable,
    absolute: Weights,
}

/// What [`bundle`] reads from the database for one evaluation.
struct Stored {
    study: StudyRow,
    config: StudyConfig,
    row: EvaluationRow,
    view: EvaluationView,
    design: Design,
    robot_record_json: String,
    record: RobotRecord,
    bench: Workbench,
}

fn failed(evaluation: i64, reason: impl std::fmt::Display) -> StudyError {
    StudyError::Bundle {
        evaluation,
        reason: reason.to_string(),
    }
}

/// Reads evaluation `evaluation` of study `study` with everything the bundle needs.
fn read(store: &dyn StudyStore, study: i64, evaluation: i64) -> Result<Stored, StudyError> {
    let study_row = store.study(study)?;
    let row = store.evaluation(evaluation)?;
    if row.study_id != study {
        return Err(StudyError::Inconsistent {
            study,
            reason: format!("evaluation {evaluation} belongs to study {}", row.study_id),
        });
    }
    let config = study_config(&study_row)?;
    let reps = representatives(store, &study_row)?;
    let rep = reps
        .get(row.cluster)
        .filter(|r| r.design_id == row.design_id)
        .ok_or_else(|| StudyError::Inconsistent {
            study,
            reason: format!(
                "evaluation {evaluation} names cluster {} (design {}), not one of the {} representatives",
                row.cluster,
                row.design_id,
                reps.len()
            ),
        })?;
    let rows = store.evaluations(study)?;
    let view = evaluation_views(&rows)
        .into_iter()
        .find(|v| v.evaluation_id == evaluation)
        .ok_or_else(|| failed(evaluation, "not among its study's evaluations"))?;
    // The study's robot, every file checked against its record (an error names a changed one).
    let bench = study_robot(&study_row)?;
    // The record as the study stores it; a study from before robot records flies the built-in.
    let robot_record_json = match &study_row.robot_json {
        Some(json) => json.clone(),
        None => serde_json::to_string(bench.record()).map_err(StudyError::json("robot record"))?,
    };
    let record: RobotRecord = serde_json::from_str(&robot_record_json)
        .map_err(StudyError::json(format!("study {study} robot record")))?;
    Ok(Stored {
        design: Design {
            id: rep.design_id,
            params: rep.params,
        },
        study: study_row,
        config,
        row,
        view,
        robot_record_json,
        record,
        bench,
    })
}

/// The variation spec as the study's record hashes it: the built-in text, or the user's file
/// (its SHA-256 checked against the record).
fn variation_text(record: &RobotRecord, evaluation: i64) -> Result<Vec<u8>, StudyError> {
    let Some(path) = &record.source.variation else {
        return Ok(jc_model::variation::IRONCUB_MK3_TOML.as_bytes().to_vec());
    };
    let bytes = std::fs::read(path).map_err(|e| {
        failed(
            evaluation,
            format!("cannot read the variation spec {}: {e}", path.display()),
        )
    })?;
    let recorded = record.files.iter().find(|f| f.role == "variation");
    let now = jc_design::digest::sha256_hex(&bytes);
    if recorded.is_some_and(|f| f.sha256 != now) {
        return Err(failed(
            evaluation,
            format!(
                "the variation spec {} changed since the study was created",
                path.display()
            ),
        ));
    }
    Ok(bytes)
}

/// The flight options of the study, the network hashed.
fn options(config: &StudyConfig, evaluation: i64) -> Result<BundleOptions, StudyError> {
    let o = &config.flight_options;
    let jet_nn = match (&o.jet_nn, o.jet_plant) {
        (Some(path), JetPlantKind::LabNn) => {
            let bytes = std::fs::read(path).map_err(|e| {
                failed(
                    evaluation,
                    format!("cannot read the jet network {}: {e}", path.display()),
                )
            })?;
            Some(JetNetwork {
                path: path.display().to_string(),
                sha256: jc_design::digest::sha256_hex(&bytes),
            })
        }
        _ => None,
    };
    Ok(BundleOptions {
        mpc_period_s: config.mpc_period_s,
        mpc_period_ms: refly::period_ms(config.mpc_period_s).ok_or_else(|| {
            failed(
                evaluation,
                format!(
                    "MPC period {} s has no --mpc-period-ms that gives it exactly",
                    config.mpc_period_s
                ),
            )
        })?,
        qp: config.qp_backend.to_string(),
        jet_plant: o.jet_plant.to_string(),
        mpc_model: o.mpc_model.to_string(),
        jet_nn,
    })
}

/// The design file holding exactly `design`, checked to read back to the same parameters.
fn design_file(design: &Design, dir: &Path, evaluation: i64) -> Result<Vec<u8>, StudyError> {
    let path = dir.join(refly::DESIGNS_FILE);
    write_designs(&path, std::slice::from_ref(design), Format::Json)?;
    let back = read_designs(&path)?;
    let same = back.len() == 1
        && back[0].id == design.id
        && back[0]
            .params
            .values()
            .iter()
            .zip(design.params.values())
            .all(|(a, b)| a.to_bits() == b.to_bits());
    if !same {
        return Err(failed(
            evaluation,
            format!(
                "design {} does not read back from its design file",
                design.id
            ),
        ));
    }
    std::fs::read(&path).map_err(|e| failed(evaluation, format!("{}: {e}", path.display())))
}

/// The URDF and MJCF of the design with their shared meshes, as (path under `model/`, bytes).
fn model_files(
    s: &Stored,
    dir: &Path,
    evaluation: i64,
) -> Result<Vec<(String, Vec<u8>)>, StudyError> {
    let robot = s.bench.realise(&s.design.params)?;
    let out = dir.join("model");
    jc_model::export::write_urdf_and_mjcf(&robot, &out)?;
    archive::files_under(&out)
        .map_err(|e| failed(evaluation, format!("cannot read the model export: {e}")))
        .map(|files| {
            files
                .into_iter()
                .map(|(rel, bytes)| (format!("model/{rel}"), bytes))
                .collect()
        })
}

fn pretty(value: &impl Serialize, what: &str) -> Result<Vec<u8>, StudyError> {
    let mut text = serde_json::to_vec_pretty(value).map_err(StudyError::json(what))?;
    text.push(b'\n');
    Ok(text)
}

/// The bundle of evaluation `evaluation` of study `study`. The replay log is the stored one,
/// or flown now and stored (as `report::flight_log` does); an evaluation whose flight could not
/// start has none, and its README says so. Infeasible and pruned evaluations bundle too, and so
/// do a robust study's (an error names its scenario set file if that changed since).
pub fn bundle(store: &dyn StudyStore, study: i64, evaluation: i64) -> Result<Bundle, StudyError> {
    let s = read(store, study, evaluation)?;
    let folder = format!("study-{study}-evaluation-{evaluation}");
    let weights = WeightMultipliers(s.row.weights);
    let options = options(&s.config, evaluation)?;
    let mut refly = Refly::new(&s.record.source, &s.design, &weights, &options, &s.row);
    // A robust evaluation's objectives are a statistic over its scenarios: the bundle adds the
    // set, the stored outcomes and one re-fly per scenario.
    let robust = match &s.config.robust {
        Some(r) => Some(robust::members(study, r, &s.config, &s.row, &refly)?),
        None => None,
    };
    refly.robust = robust.as_ref().map(|r| r.refly.clone());
    let stress = stress::members(store, study, evaluation, &mut refly)?;
    let (log, log_flown, no_log) = match flight_log(store, study, evaluation) {
        Ok((data, fresh)) => (Some(data), fresh, None),
        // A flight that cannot even start (no trim for the design) has no log to give.
        Err(StudyError::Flight(e)) => (None, false, Some(e.to_string())),
        Err(e) => return Err(e),
    };
    let tmp = tempfile::tempdir()
        .map_err(|e| failed(evaluation, format!("cannot create a temporary folder: {e}")))?;
    let mut files: Vec<(String, Vec<u8>)> = vec![
        (refly::REFLY_FILE.into(), pretty(&refly, "refly.json")?),
        ("evaluation.json".into(), pretty(&s.view, "evaluation")?),
        (
            refly::DESIGNS_FILE.into(),
            design_file(&s.design, tmp.path(), evaluation)?,
        ),
        (
            refly::WEIGHTS_FILE.into(),
            pretty(&weights.by_name(), "weights")?,
        ),
        (
            "mpc-weights.json".into(),
            pretty(
                &MpcWeights {
                    multipliers: weights.by_name(),
                    absolute: Weights::from_multipliers(&weights),
                },
                "MPC weights",
            )?,
        ),
        (refly::TRACK_FILE.into(), pretty(&s.config.track, "track")?),
        ("options.json".into(), pretty(&options, "flight options")?),
        (
            "robot-record.json".into(),
            s.robot_record_json.clone().into_bytes(),
        ),
        (
            "variation.toml".into(),
            variation_text(&s.record, evaluation)?,
        ),
    ];
    if let Some(r) = &robust {
        files.push((robust::SCENARIOS_FILE.into(), r.set_text.clone()));
        files.push((robust::ROBUST_FILE.into(), pretty(&r.file, "robust.json")?));
    }
    if let Some(log) = log {
        files.push(("log.json".into(), log));
    }
    files.extend(model_files(&s, tmp.path(), evaluation)?);
    files.extend(stress.files);
    let mut readme = readme::text(&readme::Facts {
        study: &s.study,
        config: &s.config,
        view: &s.view,
        design: &s.design,
        record: &s.record,
        options: &options,
        refly: &refly,
        no_log: no_log.as_deref(),
        members: &files.iter().map(|(p, _)| p.as_str()).collect::<Vec<_>>(),
        robust: robust.as_ref(),
    });
    readme.push_str(&stress.readme);
    files.insert(0, ("README.md".into(), readme.into_bytes()));
    let bytes = archive::tar(&folder, &files)
        .map_err(|e| failed(evaluation, format!("cannot write the archive: {e}")))?;
    Ok(Bundle {
        file_name: format!("{folder}.tar"),
        folder,
        members: files.into_iter().map(|(p, _)| p).collect(),
        bytes,
        refly,
        log_flown,
    })
}
