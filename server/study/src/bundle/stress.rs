//! The stress tests stored for a bundled evaluation (`docs/api.md`, "The hand-off bundle"):
//! for each, the scenario set's text under `stress/<name>-<first 12 hex of its SHA-256>.toml`
//! and the stored result under `stress/….json`, the `jetcodesign stress` command that flies it
//! again from inside the unpacked folder (the re-fly's design, weights, track and flight
//! options, with the set file and the draw), in `refly.json` and in a README section.

use std::fmt::Write;

use serde::Serialize;

use super::refly::{Refly, command_line};
use crate::error::StudyError;
use crate::persist::StudyStore;
use crate::records::StressResultRow;
use crate::scenarios::stored::{self, StressResult};
use crate::scenarios::{DEFAULT_ALPHA, ScenarioSet};

/// The folder of the stress members.
pub const STRESS_DIR: &str = "stress";

/// How to fly one stored stress test again (`refly.json`'s `stress`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StressRefly {
    /// The set's text and the stored result, relative to the bundle folder.
    pub set_file: String,
    pub result_file: String,
    pub program: String,
    pub args: Vec<String>,
    /// The same command for a POSIX shell, as the README shows it.
    pub command_line: String,
}

/// The stress members of a bundle and its README section (empty without stored stress tests).
#[derive(Debug, Default)]
pub struct StressMembers {
    pub files: Vec<(String, Vec<u8>)>,
    pub readme: String,
}

fn failed(evaluation: i64, reason: impl std::fmt::Display) -> StudyError {
    StudyError::Bundle {
        evaluation,
        reason: reason.to_string(),
    }
}

/// The `stress` command of a stored result: the re-fly's arguments (`fly` → `stress`, its
/// `--json` moved to the end), the network the scenarios flew when the re-fly names none,
/// the set file, the draw and α when it is not the default.
fn command(refly: &Refly, row: &StressResultRow, set_file: &str) -> StressRefly {
    let k = &row.stored.key;
    let mut args: Vec<String> = refly
        .args
        .iter()
        .filter(|a| *a != "--json")
        .cloned()
        .collect();
    if let Some(first) = args.first_mut() {
        *first = "stress".into();
    }
    if let Some(path) = &row.stored.jet_network_path
        && !args.iter().any(|a| a == "--jet-nn")
    {
        args.extend(["--jet-nn".to_string(), path.clone()]);
    }
    args.extend([
        "--scenarios".to_string(),
        set_file.to_string(),
        "--scenario-count".into(),
        k.scenario_count.to_string(),
        "--scenario-seed".into(),
        k.scenario_seed.to_string(),
    ]);
    if k.alpha != DEFAULT_ALPHA {
        args.extend(["--alpha".to_string(), k.alpha.to_string()]);
    }
    args.push("--json".into());
    let command_line = command_line(&refly.program, &args);
    StressRefly {
        set_file: set_file.to_string(),
        result_file: String::new(),
        program: refly.program.clone(),
        args,
        command_line,
    }
}

/// One line of numbers for the README: failures and the two objectives' mean and CVaR.
fn summary(r: &StressResult) -> String {
    let s = &r.statistics;
    let mut line = format!(
        "{} of {} scenarios failed (probability {})",
        s.failures.len(),
        s.scenarios,
        s.failure_probability
    );
    for o in &s.objectives {
        if let Some(m) = &o.summary {
            let _ = write!(
                line,
                "; {} mean {} {u}, CVaR {} {u}",
                o.name,
                m.mean,
                m.cvar,
                u = o.unit
            );
        }
    }
    line
}

/// The stress members of evaluation `evaluation` of study `study`, adding their commands to
/// `refly`. A stored set whose text no longer hashes to its recorded SHA-256 stops the bundle.
pub fn members(
    store: &dyn StudyStore,
    study: i64,
    evaluation: i64,
    refly: &mut Refly,
) -> Result<StressMembers, StudyError> {
    let rows = store.stress_results(study, evaluation)?;
    if rows.is_empty() {
        return Ok(StressMembers::default());
    }
    let mut out = StressMembers::default();
    let _ = writeln!(
        out.readme,
        "\n## Stress tests\n\n\
         The stress tests stored for this evaluation, each flown again by its command in this \
         folder. `stress --json` prints `statistics`, `nominal` and per scenario the outcome \
         (`feasible`, `mse_total_m2`, `energy_j`, `failure_reason`, `failed_at_s`, \
         `violation`) exactly as the stored result in `{STRESS_DIR}/` has them, bit for bit.\n"
    );
    for row in &rows {
        let k = &row.stored.key;
        let result = stored::result(row).map_err(|e| failed(evaluation, e))?;
        let set = ScenarioSet::parse(&row.stored.set_toml, &row.stored.set_name)
            .map_err(|e| failed(evaluation, format!("stored scenario set: {e}")))?;
        if set.hash() != k.set_sha256 {
            return Err(failed(
                evaluation,
                format!(
                    "stress result {}: the stored set '{}' hashes to {}, not its recorded {}",
                    row.id,
                    row.stored.set_name,
                    set.hash(),
                    k.set_sha256
                ),
            ));
        }
        let set_file = format!(
            "{STRESS_DIR}/{}",
            stored::set_file_name(&row.stored.set_name, &k.set_sha256)
        );
        let stem = set_file.trim_end_matches(".toml");
        let mut result_file = format!("{stem}-n{}-seed{}.json", k.scenario_count, k.scenario_seed);
        if out.files.iter().any(|(p, _)| *p == result_file) {
            // Another α or jet on the same draw.
            result_file = format!(
                "{stem}-n{}-seed{}-{}.json",
                k.scenario_count, k.scenario_seed, row.id
            );
        }
        if !out.files.iter().any(|(p, _)| *p == set_file) {
            out.files
                .push((set_file.clone(), row.stored.set_toml.clone().into_bytes()));
        }
        let mut text = serde_json::to_vec_pretty(
            &serde_json::from_str::<serde_json::Value>(&row.stored.result_json)
                .map_err(StudyError::json("stress result"))?,
        )
        .map_err(StudyError::json("stress result"))?;
        text.push(b'\n');
        out.files.push((result_file.clone(), text));
        let mut cmd = command(refly, row, &set_file);
        cmd.result_file = result_file.clone();
        let jet = match (&row.stored.jet_network_path, &k.jet_network_sha256) {
            (Some(path), Some(sha)) => format!("{} (network `{path}`, sha256 {sha})", k.jet_flown),
            _ => k.jet_flown.clone(),
        };
        let _ = writeln!(
            out.readme,
            "### {} × {} (seed {}), stored {}\n\n\
             Set '{}' (sha256 {}, `{set_file}`), α = {}, scenarios flown with the {jet} jet{}. \
             {}. Result: `{result_file}`.\n\n```sh\n{}\n```\n",
            row.stored.set_name,
            k.scenario_count,
            k.scenario_seed,
            row.created_at,
            row.stored.set_name,
            k.set_sha256,
            k.alpha,
            row.stored
                .jet_note
                .as_deref()
                .map(|n| format!(" ({n})"))
                .unwrap_or_default(),
            summary(&result),
            cmd.command_line
        );
        refly.stress.push(cmd);
    }
    Ok(out)
}
