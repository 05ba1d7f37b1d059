//! A stress test's result as it is answered and stored (`docs/scenarios.md`): what
//! `jetcodesign stress --json` prints without its timing and the scenarios' perturbations, the
//! key it is stored under, and the record of the study database (`stress_results`). The CLI's
//! `stress --study` and the dashboard's stress test write the same record, so either answers
//! the other's, and a hand-off bundle carries it (`bundle::stress`).

use jc_flight::{FlightOptions, JetPlantKind};
use serde::{Deserialize, Serialize};

use super::stress::{FlightOutcome, JetResolution, StressStatistics};
use crate::records::{NewStressResult, StressKey, StressResultRow};

/// The set of a stress result (`name` is the name the result was asked by).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SetView {
    pub name: String,
    pub sha256: String,
    pub count: usize,
    pub seed: u64,
}

/// One scenario's outcome in a stress result.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScenarioView {
    pub index: usize,
    #[serde(flatten)]
    pub outcome: FlightOutcome,
}

/// A stress result of a stored evaluation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StressResult {
    pub study_id: i64,
    pub evaluation_id: i64,
    pub design_id: u32,
    pub set: SetView,
    pub jet: JetResolution,
    pub nominal_options: FlightOptions,
    pub scenario_options: FlightOptions,
    pub alpha: f64,
    pub nominal: FlightOutcome,
    pub statistics: StressStatistics,
    pub scenarios: Vec<ScenarioView>,
}

/// The `lab-nn` network the scenarios fly, by path and SHA-256 (none for the polynomial jet).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FlownNetwork {
    pub path: String,
    pub sha256: String,
}

/// The network of `scenario_options` (what `scenario_options` resolved), read and hashed.
pub fn flown_network(scenario_options: &FlightOptions) -> Result<Option<FlownNetwork>, String> {
    match (&scenario_options.jet_plant, &scenario_options.jet_nn) {
        (JetPlantKind::LabNn, Some(path)) => {
            let bytes = std::fs::read(path)
                .map_err(|e| format!("cannot read the jet network {}: {e}", path.display()))?;
            Ok(Some(FlownNetwork {
                path: path.display().to_string(),
                sha256: jc_design::digest::sha256_hex(&bytes),
            }))
        }
        _ => Ok(None),
    }
}

/// What a stress test of evaluation `evaluation` of study `study` is stored under.
pub fn key(
    study: i64,
    evaluation: i64,
    set: &SetView,
    alpha: f64,
    jet: &JetResolution,
    network: Option<&FlownNetwork>,
) -> StressKey {
    StressKey {
        study_id: study,
        evaluation_id: evaluation,
        set_sha256: set.sha256.clone(),
        scenario_count: set.count,
        scenario_seed: set.seed,
        alpha,
        jet_flown: jet.flown.to_string(),
        jet_network_sha256: network.map(|n| n.sha256.clone()),
    }
}

/// The record of `result`, flown on `set_toml` (the set's text) with `network`.
pub fn record(
    result: &StressResult,
    set_toml: &str,
    network: Option<&FlownNetwork>,
) -> Result<NewStressResult, String> {
    let result_json =
        serde_json::to_string(result).map_err(|e| format!("stress result as JSON: {e}"))?;
    Ok(NewStressResult {
        key: key(
            result.study_id,
            result.evaluation_id,
            &result.set,
            result.alpha,
            &result.jet,
            network,
        ),
        set_name: result.set.name.clone(),
        set_toml: set_toml.to_string(),
        jet_asked: result.jet.asked.to_string(),
        jet_network_path: network.map(|n| n.path.clone()),
        jet_note: result.jet.note.clone(),
        result_json,
    })
}

/// The result a stored row holds.
pub fn result(row: &StressResultRow) -> Result<StressResult, String> {
    serde_json::from_str(&row.stored.result_json).map_err(|e| {
        format!(
            "stress result {} of evaluation {}: {e}",
            row.id, row.stored.key.evaluation_id
        )
    })
}

/// A file name for a set's text: its name (letters, digits, `-`, `_`, `.` kept, anything
/// else `_`) and the first 12 hex digits of its SHA-256, e.g. `lab-3f2a…9c.toml`.
pub fn set_file_name(name: &str, sha256: &str) -> String {
    let clean: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "-_.".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect();
    let clean = clean.trim_start_matches('.');
    let clean = if clean.is_empty() { "set" } else { clean };
    format!("{clean}-{}.toml", &sha256[..sha256.len().min(12)])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn set_file_names_are_plain_and_carry_the_hash_prefix() {
        let sha = "0123456789abcdef0123";
        assert_eq!(set_file_name("lab", sha), "lab-0123456789ab.toml");
        assert_eq!(set_file_name("../a b", sha), "_a_b-0123456789ab.toml");
        assert_eq!(set_file_name("..", sha), "set-0123456789ab.toml");
    }
}
