//! The command that re-flies a bundled evaluation, and what it must print.

use jc_design::{Design, ModelSource, RobotSource};
use jc_flight::{WEIGHT_NAMES, WeightMultipliers};
use serde::Serialize;

use super::BundleOptions;
use super::stress::StressRefly;
use crate::pruning::PrunedBound;
use crate::records::EvaluationRow;

/// The machine-readable re-fly file of a bundle.
pub const REFLY_FILE: &str = "refly.json";
/// The design file holding the bundled design.
pub const DESIGNS_FILE: &str = "designs.json";
/// The weight multipliers by name (`fly --weights-file` reads it).
pub const WEIGHTS_FILE: &str = "weights.json";
/// The stored track spec.
pub const TRACK_FILE: &str = "track.json";

/// `refly.json`: the program and its arguments, run inside the unpacked bundle folder (the
/// design, weights and track files are named relative to it), and what the study stored.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Refly {
    pub program: String,
    pub args: Vec<String>,
    /// The same command for a POSIX shell, as the README shows it.
    pub command_line: String,
    /// `fly --json` prints `feasible`, `mse_total_m2` and `energy_j`; a re-fly of a nominal
    /// study's evaluation gives these.
    pub expected: Expected,
    /// A robust study's evaluation: the command above flies its design in the ideal world, and
    /// these are the per-scenario re-flies whose statistic `expected` is.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub robust: Option<super::robust::RobustRefly>,
    /// The `stress` command of each stress test stored for the evaluation (`bundle::stress`).
    pub stress: Vec<StressRefly>,
}

/// What the study stored for the evaluation. Numbers are in shortest round-trip form, and
/// their IEEE-754 bit patterns (hex) are given too, for readers whose JSON parser rounds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Expected {
    pub feasible: bool,
    pub mse_total_m2: Option<f64>,
    pub energy_j: Option<f64>,
    pub mse_total_m2_bits: Option<String>,
    pub energy_j_bits: Option<String>,
    pub violation: f64,
    pub failure_reason: Option<String>,
    /// Set for a flight stopped by exact pruning: its lower bounds and flown time. The re-fly
    /// flies the whole track, so it gives the full flight's objectives (no smaller than these).
    pub pruned: Option<PrunedBound>,
}

fn bits(v: f64) -> String {
    format!("{:#018x}", v.to_bits())
}

impl Expected {
    /// Stored values in shortest round-trip form, with their bit patterns.
    pub fn new(
        feasible: bool,
        objectives: Option<[f64; 2]>,
        violation: f64,
        failure_reason: Option<String>,
        pruned: Option<PrunedBound>,
    ) -> Self {
        Self {
            feasible,
            mse_total_m2: objectives.map(|o| o[0]),
            energy_j: objectives.map(|o| o[1]),
            mse_total_m2_bits: objectives.map(|o| bits(o[0])),
            energy_j_bits: objectives.map(|o| bits(o[1])),
            violation,
            failure_reason,
            pruned,
        }
    }
}

/// `program args…` for a POSIX shell.
pub fn command_line(program: &str, args: &[String]) -> String {
    std::iter::once(program)
        .chain(args.iter().map(String::as_str))
        .map(sh_word)
        .collect::<Vec<_>>()
        .join(" ")
}

/// The `--mpc-period-ms` value whose `/ 1000` (what `fly` does) is exactly `period_s`.
pub fn period_ms(period_s: f64) -> Option<f64> {
    let guess = period_s * 1000.0;
    [guess, guess.next_up(), guess.next_down()]
        .into_iter()
        .find(|ms| ms.is_finite() && ms / 1000.0 == period_s)
}

/// The `--weights` value: every group, each in Rust's shortest round-trip form.
pub fn weights_arg(weights: &WeightMultipliers) -> String {
    WEIGHT_NAMES
        .iter()
        .zip(weights.0)
        .map(|(n, w)| format!("{n}={w}"))
        .collect::<Vec<_>>()
        .join(",")
}

/// The robot flags of a recorded source (`--model`, `--package-root`, `--variation`).
fn robot_args(source: &RobotSource) -> Vec<String> {
    let mut args = vec!["--model".to_string()];
    match &source.model {
        ModelSource::Builtin => args.push("builtin".into()),
        ModelSource::Urdf { path, package_root } => {
            args.push(path.display().to_string());
            if let Some(root) = package_root {
                args.push("--package-root".into());
                args.push(root.display().to_string());
            }
        }
    }
    if let Some(v) = &source.variation {
        args.push("--variation".into());
        args.push(v.display().to_string());
    }
    args
}

/// A word for a POSIX shell: bare when it is plainly safe, else single-quoted.
pub(super) fn sh_word(s: &str) -> String {
    let plain = !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "_-./=,:+@%".contains(c));
    if plain {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', r"'\''"))
    }
}

impl Refly {
    /// The re-fly of `row` flown with `design` on the study's recorded robot `source`.
    pub fn new(
        source: &RobotSource,
        design: &Design,
        weights: &WeightMultipliers,
        options: &BundleOptions,
        row: &EvaluationRow,
    ) -> Self {
        let mut args = vec!["fly".to_string()];
        args.extend(robot_args(source));
        args.extend(
            [
                "--designs",
                DESIGNS_FILE,
                "--design",
                &design.id.to_string(),
                "--weights",
                &weights_arg(weights),
                "--track",
                TRACK_FILE,
                "--mpc-period-ms",
                &options.mpc_period_ms.to_string(),
                "--qp",
                &options.qp,
                "--jet-plant",
                &options.jet_plant,
            ]
            .map(String::from),
        );
        if let Some(nn) = &options.jet_nn {
            args.push("--jet-nn".into());
            args.push(nn.path.clone());
        }
        args.extend(["--mpc-model", &options.mpc_model, "--json"].map(String::from));
        let program = "jetcodesign".to_string();
        let command_line = command_line(&program, &args);
        let failure_reason = serde_json::from_str::<serde_json::Value>(&row.diagnostics_json)
            .ok()
            .and_then(|d| d.get("failure_reason")?.as_str().map(str::to_string));
        Self {
            program,
            args,
            command_line,
            expected: Expected::new(
                row.feasible,
                row.objectives,
                row.violation,
                failure_reason,
                row.pruned,
            ),
            robust: None,
            stress: Vec::new(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn periods_round_trip_through_milliseconds() {
        for s in [0.005, 0.01, 0.02, 0.025, 0.1, 0.004, 0.002] {
            let ms = period_ms(s).unwrap();
            assert_eq!((ms / 1000.0).to_bits(), s.to_bits(), "{s}");
        }
        assert_eq!(period_ms(0.005), Some(5.0));
    }

    #[test]
    fn weights_are_written_exactly_and_words_quoted() {
        let w = WeightMultipliers([0.1, 1.0 / 3.0, 2.0, 1e-7, 123456.789, 1.0, 0.5, 7.25]);
        let text = weights_arg(&w);
        assert_eq!(WeightMultipliers::parse(&text).unwrap(), w);
        assert!(
            text.starts_with("w_x=0.1,w_l=0.3333333333333333,"),
            "{text}"
        );
        assert_eq!(sh_word("track.json"), "track.json");
        assert_eq!(sh_word("/a b/it's.urdf"), r"'/a b/it'\''s.urdf'");
        assert_eq!(sh_word(""), "''");
    }
}
