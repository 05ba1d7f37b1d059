//! The members of a robust study's evaluation (docs/optimization.md, "Robust objectives"):
//! `scenarios.toml`, the study's scenario set as the study hashed it; `robust.json`, the robust
//! settings with the stored outcome of every scenario; the per-scenario re-flies of
//! `refly.json`; and the README's account of how the stored objectives follow from the
//! scenarios. A scenario's re-fly is the nominal command plus `--scenarios scenarios.toml
//! --scenario-count N --scenario-seed S --scenario K`: `fly` draws the same scenarios from the
//! same set, count and seed as the study did (common random numbers), so each prints its
//! stored outcome bit for bit, and the statistic of them is the stored objectives.

use std::fmt::Write;

use serde::Serialize;

use super::refly::{Expected, Refly, command_line};
use crate::config::StudyConfig;
use crate::error::StudyError;
use crate::records::EvaluationRow;
use crate::robust::{RobustSettings, ScenarioRecord, Statistic};
use crate::scenarios::ScenarioSet;
use crate::scenarios::stress::{JetResolution, scenario_options};

/// The scenario set, byte for byte as the study read it.
pub const SCENARIOS_FILE: &str = "scenarios.toml";
/// The robust settings and the stored per-scenario outcomes.
pub const ROBUST_FILE: &str = "robust.json";

/// `robust.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RobustFile {
    /// What the study was given: a built-in set's name or the path of a set file.
    pub scenarios: String,
    /// The bundle's copy of that set ([`SCENARIOS_FILE`]).
    pub file: String,
    /// The set's name (its `name` key).
    pub set: String,
    /// SHA-256 of the set's canonical form, as the study stores it and `fly --scenario`
    /// prints it (`set_hash`).
    pub set_sha256: String,
    pub scenario_count: usize,
    pub scenario_seed: u64,
    pub statistic: Statistic,
    pub max_failure: f64,
    /// The plant jet the set asks for and the one the scenarios flew.
    pub jet: JetResolution,
    /// The stored outcome of every scenario, in scenario order.
    pub outcomes: Vec<ScenarioRecord>,
    /// The evaluation as stored: the statistic of the scenarios that flew, or infeasible.
    pub feasible: bool,
    pub objectives: Option<[f64; 2]>,
    pub violation: f64,
    pub failure_reason: Option<String>,
}

/// The per-scenario re-flies of `refly.json` (its `robust` key).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RobustRefly {
    /// What the top-level command is.
    pub nominal: String,
    pub statistic: Statistic,
    pub max_failure: f64,
    /// One re-fly per stored scenario, in scenario order.
    pub scenarios: Vec<ScenarioRefly>,
}

/// The re-fly of one scenario, run inside the unpacked folder.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScenarioRefly {
    pub scenario: usize,
    pub args: Vec<String>,
    pub command_line: String,
    /// The scenario's stored outcome; `fly --json` prints the same `feasible`,
    /// `mse_total_m2` and `energy_j`.
    pub expected: Expected,
}

/// Everything the bundle of a robust evaluation adds.
#[derive(Debug, Clone)]
pub struct Robust {
    pub file: RobustFile,
    pub set_text: Vec<u8>,
    pub refly: RobustRefly,
}

/// What `refly.json` says of its top-level command in a robust bundle.
const NOMINAL: &str = "the top-level command flies the design once in the ideal world (no \
    scenario): the study neither flew nor stored that flight, so it does not print `expected`; \
    `expected` is the statistic of the scenarios' outcomes below";

fn changed(study: i64, file: &str, reason: String) -> StudyError {
    StudyError::ScenarioSet {
        study,
        file: file.to_string(),
        reason,
    }
}

/// The set's text as the study hashed it: a built-in set's own text, or the user's file read
/// again, checked to hash to the study's stored set hash.
fn set_text(study: i64, r: &RobustSettings) -> Result<Vec<u8>, StudyError> {
    let (bytes, file) = match ScenarioSet::builtin_text(&r.scenarios) {
        Some((text, file)) => (text.as_bytes().to_vec(), file.to_string()),
        None => {
            let bytes = std::fs::read(&r.scenarios).map_err(|e| {
                changed(
                    study,
                    &r.scenarios,
                    format!("cannot read it again for the bundle: {e}"),
                )
            })?;
            (bytes, r.scenarios.clone())
        }
    };
    let text = std::str::from_utf8(&bytes)
        .map_err(|e| changed(study, &file, format!("is no longer UTF-8 text: {e}")))?;
    let set = ScenarioSet::parse(text, &file).map_err(|e| {
        changed(
            study,
            &file,
            format!("changed since the study was created and no longer reads: {e}"),
        )
    })?;
    let now = set.hash();
    if now != r.set_sha256 {
        return Err(changed(
            study,
            &file,
            format!(
                "changed since the study was created (its set now hashes to {now}, the \
                 study's to {})",
                r.set_sha256
            ),
        ));
    }
    Ok(bytes)
}

/// The scenario flags `fly` takes after the nominal ones.
fn scenario_args(r: &RobustSettings, k: usize) -> [String; 8] {
    [
        "--scenarios".into(),
        SCENARIOS_FILE.into(),
        "--scenario-count".into(),
        r.scenario_count.to_string(),
        "--scenario-seed".into(),
        r.scenario_seed.to_string(),
        "--scenario".into(),
        k.to_string(),
    ]
}

/// The robust members of evaluation `row` of robust study `study`, whose nominal re-fly is
/// `nominal`.
pub fn members(
    study: i64,
    r: &RobustSettings,
    config: &StudyConfig,
    row: &EvaluationRow,
    nominal: &Refly,
) -> Result<Robust, StudyError> {
    // An evaluation whose design could not be realised stores no scenarios; any other stores
    // all N of them.
    let indices_ok = row
        .scenarios
        .iter()
        .enumerate()
        .all(|(i, s)| s.scenario == i);
    if !(row.scenarios.is_empty() || row.scenarios.len() == r.scenario_count && indices_ok) {
        return Err(StudyError::Inconsistent {
            study,
            reason: format!(
                "evaluation {} stores {} scenarios, not the {} of its study in order",
                row.id,
                row.scenarios.len(),
                r.scenario_count
            ),
        });
    }
    let set_text = set_text(study, r)?;
    let network = config.flight_options.jet_nn.as_deref();
    let (_, jet) = scenario_options(&r.set, &config.flight_options, network);
    // The nominal arguments end with `--json`; the scenario flags go before it.
    let head = match nominal.args.split_last() {
        Some((last, head)) if last == "--json" => head,
        _ => nominal.args.as_slice(),
    };
    let scenarios = row
        .scenarios
        .iter()
        .map(|s| {
            let mut args = head.to_vec();
            args.extend(scenario_args(r, s.scenario));
            args.push("--json".into());
            ScenarioRefly {
                scenario: s.scenario,
                command_line: command_line(&nominal.program, &args),
                args,
                expected: Expected::new(
                    s.feasible,
                    s.objectives,
                    s.violation,
                    s.failure_reason.clone(),
                    None,
                ),
            }
        })
        .collect();
    Ok(Robust {
        file: RobustFile {
            scenarios: r.scenarios.clone(),
            file: SCENARIOS_FILE.into(),
            set: r.set.name.clone(),
            set_sha256: r.set_sha256.clone(),
            scenario_count: r.scenario_count,
            scenario_seed: r.scenario_seed,
            statistic: r.statistic,
            max_failure: r.max_failure,
            jet,
            outcomes: row.scenarios.clone(),
            feasible: row.feasible,
            objectives: row.objectives,
            violation: row.violation,
            failure_reason: nominal.expected.failure_reason.clone(),
        },
        set_text,
        refly: RobustRefly {
            nominal: NOMINAL.into(),
            statistic: r.statistic,
            max_failure: r.max_failure,
            scenarios,
        },
    })
}

/// What a member of a robust bundle holds, for the README's file table (`None`: as in any
/// bundle).
pub fn describe(member: &str) -> Option<&'static str> {
    match member {
        super::refly::REFLY_FILE => Some(
            "the nominal re-fly as an argument list, the per-scenario re-flies (`robust.scenarios`) \
             with each scenario's stored outcome, and the stored objectives (with their IEEE-754 \
             bits)",
        ),
        "log.json" => Some(
            "the replay log (50 Hz) of the nominal flight (no scenario), as the dashboard's replay \
             plays it",
        ),
        SCENARIOS_FILE => Some(
            "the study's scenario set, byte for byte as the study read and hashed it \
             (`--scenarios scenarios.toml`)",
        ),
        ROBUST_FILE => Some(
            "the robust settings (set and its sha256, N, scenario seed, statistic, max_failure, \
             plant jet), every scenario's stored outcome in scenario order, the stored objectives \
             and violation",
        ),
        _ => None,
    }
}

/// How `statistic` reduces the n values of the scenarios that flew.
fn rule(statistic: Statistic) -> String {
    match statistic {
        Statistic::Mean => {
            "their mean: the sum of the n values in scenario order, divided by n".into()
        }
        Statistic::Worst => "the worst: the largest of the n values".into(),
        Statistic::Cvar(a) => format!(
            "their CVaR at α = {a}: the mean of the ⌈{a}·n⌉ largest of the n values (summed \
             largest first)"
        ),
    }
}

/// What the evaluation is, for the README's opening paragraph.
pub fn status(r: &Robust, on_front: bool) -> String {
    let f = &r.file;
    let flown = f.outcomes.iter().filter(|s| s.objectives.is_some()).count();
    let over = format!(
        "{} of {} scenarios of the set '{}' flew the whole track",
        flown, f.scenario_count, f.set
    );
    if !f.feasible {
        return format!(
            "A robust evaluation, infeasible: {} (violation {}); {over}. The study stores no \
             objectives; each scenario's re-fly prints that scenario's stored outcome.",
            f.failure_reason.as_deref().unwrap_or("no reason recorded"),
            f.violation
        );
    }
    let front = if on_front {
        "on the study's Pareto front"
    } else {
        "not on the study's Pareto front"
    };
    format!(
        "A feasible robust evaluation, {front}: {over}, and its objectives are the {} over them.",
        f.statistic
    )
}

fn cell(v: Option<f64>) -> String {
    v.map(|v| v.to_string()).unwrap_or_else(|| "–".into())
}

/// The README's sections on the robust objectives and the re-flies (the nominal one labelled).
pub fn readme(r: &Robust, nominal: &Refly) -> String {
    let f = &r.file;
    let mut s = String::new();
    let _ = writeln!(s, "## Robust objectives\n");
    let _ = writeln!(
        s,
        "This evaluation belongs to a robust study: its design flew {} scenarios of the scenario \
         set '{}' (`{SCENARIOS_FILE}`, the study was given `{}`; sha256 of the set's canonical \
         form {}), drawn with scenario seed {}; every evaluation of the study flew the same \
         scenarios. The scenarios flew the {} jet (the set asks for {}){}.\n",
        f.scenario_count,
        f.set,
        f.scenarios,
        f.set_sha256,
        f.scenario_seed,
        f.jet.flown,
        f.jet.asked,
        f.jet
            .note
            .as_deref()
            .map(|n| format!(": {n}"))
            .unwrap_or_default()
    );
    let _ = writeln!(
        s,
        "Its stored objectives are not those of one flight. Each objective is, over the n \
         scenarios that flew the whole track, {}. With f the fraction of the {} scenarios that \
         failed and max_failure P = {}: when f ≤ P and at least one scenario flew, the \
         objectives are that statistic and the violation is 0; otherwise the evaluation is \
         infeasible, stores no objectives, and its violation is max(f − P, 0) + (the sum of the \
         failed scenarios' violations) / {}. `{ROBUST_FILE}` holds these settings, every \
         scenario's stored outcome and the stored objectives and violation.\n",
        rule(f.statistic),
        f.scenario_count,
        f.max_failure,
        f.scenario_count
    );
    let _ = writeln!(
        s,
        "| scenario | feasible | MSE_total [m²] | E [J] | violation | failure |\n|---|---|---|---|---|---|"
    );
    for o in &f.outcomes {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} |",
            o.scenario,
            o.feasible,
            cell(o.objectives.map(|o| o[0])),
            cell(o.objectives.map(|o| o[1])),
            o.violation,
            o.failure_reason.as_deref().unwrap_or("")
        );
    }
    if f.outcomes.is_empty() {
        let _ = writeln!(
            s,
            "| – | – | – | – | – | the design could not be flown: no scenario was stored |"
        );
    }
    let _ = writeln!(s);
    let _ = writeln!(s, "## Re-fly\n");
    let _ = writeln!(
        s,
        "In this folder (the one holding this README), with `jetcodesign` on the PATH, each \
         scenario re-flies alone:\n"
    );
    for sc in &r.refly.scenarios {
        let _ = writeln!(
            s,
            "Scenario {}:\n\n```sh\n{}\n```\n",
            sc.scenario, sc.command_line
        );
    }
    let _ = writeln!(
        s,
        "`fly --json` prints that scenario's `feasible`, `mse_total_m2` and `energy_j` (and, \
         under `scenario`, the set's sha256 as `set_hash`): they are its stored outcome in the \
         table above, bit for bit. The statistic of the printed values, computed as above, is \
         the stored objectives bit for bit. `{}` holds these commands as argument lists under \
         `robust.scenarios`, each with its expected values.\n",
        super::refly::REFLY_FILE
    );
    let _ = writeln!(s, "### Nominal re-fly (the ideal world)\n");
    let _ = writeln!(s, "```sh\n{}\n```\n", nominal.command_line);
    let _ = writeln!(
        s,
        "This command flies the design once on the nominal plant, without any scenario. The study neither \
         flew nor stored this flight: it prints the ideal world's objectives, not the stored \
         ones. `log.json` is its replay log. It is `{}`'s top-level command.\n",
        super::refly::REFLY_FILE
    );
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenarios::set::LAB_TOML;

    fn settings(source: &str) -> RobustSettings {
        let set = ScenarioSet::load(source).unwrap();
        RobustSettings::new(source, set, 3, 7, Statistic::Cvar(0.5), Some(0.25)).unwrap()
    }

    #[test]
    fn the_set_is_copied_as_hashed_and_a_changed_file_is_named() {
        assert_eq!(set_text(1, &settings("lab")).unwrap(), LAB_TOML.as_bytes());
        // A user's file: its bytes exactly, comments and all (the hash is of the content).
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("my set.toml");
        let text = format!("# the lab's set, annotated\n{LAB_TOML}");
        std::fs::write(&path, &text).unwrap();
        let source = path.display().to_string();
        let r = settings(&source);
        assert_eq!(set_text(1, &r).unwrap(), text.as_bytes());
        // The same content laid out otherwise still hashes the same.
        std::fs::write(&path, format!("{LAB_TOML}\n# moved\n")).unwrap();
        assert!(set_text(1, &r).is_ok());
        // A changed range: named, with the study's hash.
        let changed = LAB_TOML.replacen("\nmax = 0.03\n", "\nmax = 0.0123\n", 1);
        assert_ne!(changed, LAB_TOML);
        std::fs::write(&path, changed).unwrap();
        let e = set_text(1, &r).unwrap_err().to_string();
        assert!(
            e.starts_with(&format!("study 1: scenario set {source}: changed since")),
            "{e}"
        );
        assert!(e.contains(&r.set_sha256), "{e}");
        std::fs::remove_file(&path).unwrap();
        let e = set_text(1, &r).unwrap_err().to_string();
        assert!(
            e.contains(&format!("scenario set {source}: cannot read it again")),
            "{e}"
        );
    }

    #[test]
    fn each_scenario_flies_the_nominal_command_with_its_index() {
        let r = settings("lab");
        let head: Vec<String> = ["fly", "--track", "track.json"].map(String::from).to_vec();
        let mut args = head.clone();
        args.extend(scenario_args(&r, 2));
        assert_eq!(
            command_line("jetcodesign", &args),
            "jetcodesign fly --track track.json --scenarios scenarios.toml --scenario-count 3 \
             --scenario-seed 7 --scenario 2"
        );
        assert!(rule(Statistic::Cvar(0.5)).contains("the ⌈0.5·n⌉ largest"));
        assert!(rule(Statistic::Mean).contains("in scenario order, divided by n"));
        assert!(rule(Statistic::Worst).contains("the largest"));
    }
}
