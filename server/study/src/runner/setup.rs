//! A study's set-up: creating it (designs sampled and clustered, robot recorded) and reading
//! back what it was created with.

use jc_design::{RobotRecord, Workbench};

use crate::config::{StudyConfig, base_model_of};
use crate::designs::{Representative, prepare};
use crate::error::StudyError;
use crate::persist::StudyRecords;
use crate::records::{NewStudy, StudyRow};

/// The `preset` column of a design survey's study row.
pub const SURVEY_PRESET: &str = "survey";

/// Samples and clusters the designs of `config` on `robot` and records a `queued` study with
/// the robot's record; returns its id.
pub fn create_study(
    store: &mut dyn StudyRecords,
    config: &StudyConfig,
    robot: &Workbench,
) -> Result<i64, StudyError> {
    // The stored configuration names the robot it co-designs (the built-in's is unchanged).
    let config = &StudyConfig {
        base_model: base_model_of(robot),
        ..config.clone()
    };
    config.validate()?;
    let basis = prepare(config, robot)?;
    let config_json = serde_json::to_string(config).map_err(StudyError::json("study config"))?;
    let study = NewStudy {
        name: config.name.clone(),
        // A survey has no preset; its list entry says what it is.
        preset: if config.is_survey() {
            SURVEY_PRESET.into()
        } else {
            config.preset.name().into()
        },
        config_json,
        seed: config.seed,
        population_size: config.nsga2.population_size,
        generations: config.nsga2.generations,
        robot_json: serde_json::to_string(robot.record())
            .map_err(StudyError::json("robot record"))?,
    };
    Ok(store.create_study(&basis.design_set, &basis.clustering, &study)?)
}

/// The robot a study co-designs, rebuilt from its record: every file is checked against the
/// recorded SHA-256, and a changed or missing one is an error naming it (nothing is written).
/// Studies created before robots were recorded co-design the built-in iRonCub-Mk3.
pub fn study_robot(study: &StudyRow) -> Result<Workbench, StudyError> {
    let Some(json) = &study.robot_json else {
        return Ok(Workbench::builtin());
    };
    let record: RobotRecord = serde_json::from_str(json)
        .map_err(StudyError::json(format!("study {} robot record", study.id)))?;
    Workbench::from_record(&record).map_err(|cause| StudyError::Robot {
        study: study.id,
        cause,
    })
}

/// Which robot a study co-designs, for people: `builtin` or the URDF path (and the variation
/// spec when not the built-in), with the record's hash. Reads the record only (no file).
pub fn robot_label(study: &StudyRow) -> String {
    let Some(json) = &study.robot_json else {
        return "builtin (recorded before robot records)".into();
    };
    match serde_json::from_str::<RobotRecord>(json) {
        Ok(r) => format!(
            "{} (sha256 {})",
            r.source.describe(),
            &r.sha256[..12.min(r.sha256.len())]
        ),
        Err(e) => format!("unreadable robot record: {e}"),
    }
}

/// The configuration a study was created with.
pub fn study_config(study: &StudyRow) -> Result<StudyConfig, StudyError> {
    let config: StudyConfig = serde_json::from_str(&study.config_json).map_err(
        StudyError::json(format!("study {} configuration", study.id)),
    )?;
    config.validate()?;
    Ok(config)
}

/// The representatives a study searches.
pub fn representatives(
    store: &dyn StudyRecords,
    study: &StudyRow,
) -> Result<Vec<Representative>, StudyError> {
    let row = store.clustering(study.clustering_id)?;
    let reps: Vec<Representative> = serde_json::from_str(&row.representatives_json).map_err(
        StudyError::json(format!("clustering {} representatives", row.id)),
    )?;
    if reps.iter().enumerate().any(|(i, r)| r.cluster != i) {
        return Err(StudyError::Inconsistent {
            study: study.id,
            reason: format!("clustering {} representatives are not indexed 0..K", row.id),
        });
    }
    Ok(reps)
}
