//! The batch-worker protocol: batches of (design, weights, track, settings) requests flown on a
//! thread pool by `jetcodesign evaluate --batch FILE --out FILE [--threads N]` — the worker the
//! Slurm executor's array tasks run, also usable by hand.
//!
//! - [`request`]: the batch file, typed, and its validation ([`parse_batch`]).
//! - [`result`]: flying the requests ([`evaluate_batch`]) and the results file.
//! - [`worker_args`] / [`worker_command_line`]: the worker's command line, the one place it is
//!   spelled (the Slurm executor's task script is built from it; `--robot-record` names the
//!   robot of a study on a user's URDF).
//!
//! # Batch file (JSON)
//!
//! An array of requests, or an object `{"requests": [...]}`. Each request:
//!
//! ```json
//! {
//!   "label": "rep-17/default",
//!   "design": "nominal",
//!   "weights": {"w_x": 2.0, "w_uth": 0.5},
//!   "track": "gates",
//!   "settings": {"mpc_period_ms": 5.0, "qp": "fast", "duration_s": null}
//! }
//! ```
//!
//! - `label` (optional): echoed in the result.
//! - `design`: `"nominal"`, `{"id": 17, "params": {…}}` or the 8 parameters themselves
//!   (`{"jet_angle_deg": 2, "jet_offset_mm": 5, …}`, all eight, on the design grid).
//! - `weights` (optional): multipliers of the lab's weight groups by name (`w_x`, `w_l`, `w_phi`,
//!   `w_omega`, `w_ex`, `w_ephi`, `w_ds`, `w_uth`); missing groups are 1.
//! - `track`: a built-in name (`gates`, `short`), a track file path (TOML or JSON; relative to
//!   the batch file's folder), `{"file": "…"}`, or a track spec inline (`{"name": …,
//!   "waypoints": […]}`, the track file format).
//! - `settings` (optional): `mpc_period_ms` (5; must divide 100 ms), `qp` (`fast` or
//!   `clarabel`), `duration_s` (default: the track's end), `jet_plant` (`polynomial` or
//!   `lab-nn`), `jet_nn` (the lab's network checkpoint for `lab-nn`; relative to the batch
//!   file's folder), `mpc_model` (`attitude` or `lab`); see [`jc_flight::FlightOptions`].
//! - `scenario` (optional): fly one scenario of a robust study's draw instead of the nominal
//!   flight, `{"set": {…}, "set_sha256": "…", "count": N, "seed": S, "index": K}` — the scenario
//!   set whole (the JSON form a study stores), its content hash, the draw's size and seed, and
//!   which scenario ([`scenario`]). A set that hashes otherwise on the worker is refused
//!   (`scenario.set_sha256`), so a worker of another version never flies other scenarios than
//!   the study's; a worker without scenarios refuses the unknown field, as any request it cannot
//!   fly exactly.
//!
//! Unknown fields are refused. A malformed request is an error naming its position, label and
//! the field at fault (`request 3 ('rep-2'): settings.qp: unknown variant …`); nothing is flown.
//!
//! # Results file (JSON)
//!
//! `{"results": [...]}` in input order, one [`EvaluationResult`] per request: `index`, `label`,
//! `design_id`, `params`, `weights` (all 8), `track` (its name), `settings`, `objectives`
//! (`mse_m2`, `mse_total_m2`, `energy_j`, `samples`; null when the flight did not start or took
//! no sample), `diagnostics` (one flat object: the deterministic fields of
//! `jc_flight::Diagnostics` and the timings of `jc_flight::Timings`; null when
//! the flight did not start) and `error` (why the flight could not start, e.g. no trim for the
//! design), and for a scenario request `scenario` (`index`, `set_sha256`, and `drawn`: false when
//! the design or the draw failed, so that `error` is the whole evaluation's). Everything but the timing fields (`Timings::FIELDS`) is identical whatever the number
//! of threads or the machine. A non-finite number is written as `null` and read back as NaN.

pub mod request;
pub mod result;
pub mod scenario;

use std::path::Path;

pub use request::{
    BatchFile, DesignSpec, EvaluationRequest, EvaluationSettings, IdentifiedDesign,
    PreparedEvaluation, TrackSource, parse_batch, weights_by_name,
};
pub use result::{EvaluationOutput, EvaluationResult, evaluate_batch, evaluate_one};
pub use scenario::{ScenarioEcho, ScenarioRequest};

/// A batch that cannot be run.
#[derive(Debug, thiserror::Error)]
pub enum ProtocolError {
    /// The file is not JSON of the expected shape.
    #[error("batch {origin}: {message}")]
    Batch { origin: String, message: String },
    /// One request is invalid.
    #[error("batch {origin}: request {index}{}: {field}: {message}", label_note(.label))]
    Request {
        origin: String,
        index: usize,
        label: Option<String>,
        /// The field at fault, as a path (`design`, `settings.mpc_period_ms`).
        field: String,
        message: String,
    },
    /// The base robot or variation spec cannot realise designs (the cause is in the message,
    /// not returned by `source()`).
    #[error("batch: {0}")]
    Model(jc_model::ModelError),
    /// The thread pool could not be built.
    #[error("batch: thread pool: {0}")]
    Threads(String),
}

impl From<jc_model::ModelError> for ProtocolError {
    fn from(e: jc_model::ModelError) -> Self {
        Self::Model(e)
    }
}

fn label_note(label: &Option<String>) -> String {
    label
        .as_ref()
        .map(|l| format!(" ('{l}')"))
        .unwrap_or_default()
}

/// The shell variable holding a Slurm array task's index.
pub const ARRAY_TASK_ID: &str = "$SLURM_ARRAY_TASK_ID";

/// The files a worker reads and writes.
#[derive(Debug, Clone, Copy)]
pub struct WorkerFiles<'a> {
    pub batch: &'a str,
    pub out: &'a str,
    /// The study's robot record (`--robot-record`), for a study on another robot than the
    /// built-in one.
    pub robot_record: Option<&'a Path>,
}

/// The worker's arguments after the binary:
/// `evaluate --batch BATCH --out OUT --threads N [--robot-record FILE]`.
pub fn worker_args(files: &WorkerFiles<'_>, threads: usize) -> Vec<String> {
    let mut args: Vec<String> = [
        "evaluate",
        "--batch",
        files.batch,
        "--out",
        files.out,
        "--threads",
        &threads.to_string(),
    ]
    .map(String::from)
    .to_vec();
    if let Some(record) = files.robot_record {
        args.push("--robot-record".into());
        args.push(record.display().to_string());
    }
    args
}

/// The worker's command line for `sh`, `exec`ing `worker` with [`worker_args`]: every word
/// quoted, except that [`ARRAY_TASK_ID`] inside a word is left for the shell to expand.
pub fn worker_command_line(worker: &Path, files: &WorkerFiles<'_>, threads: usize) -> String {
    let mut words = vec!["exec".to_string(), sh_word(&worker.display().to_string())];
    words.extend(worker_args(files, threads).iter().map(|a| sh_word(a)));
    words.join(" ")
}

/// One shell word: quoted pieces around each unquoted `"$SLURM_ARRAY_TASK_ID"`.
fn sh_word(s: &str) -> String {
    s.split(ARRAY_TASK_ID)
        .map(|piece| {
            if piece.is_empty() {
                String::new()
            } else {
                sh_quote(piece)
            }
        })
        .collect::<Vec<_>>()
        .join(&format!("\"{ARRAY_TASK_ID}\""))
}

/// `'…'` for sh.
fn sh_quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', r"'\''"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shell_quoting_survives_quotes() {
        assert_eq!(sh_quote("/a b/it's"), r"'/a b/it'\''s'");
    }

    #[test]
    fn the_command_line_quotes_paths_and_leaves_the_task_id_to_the_shell() {
        let files = WorkerFiles {
            batch: "/w d/chunk-$SLURM_ARRAY_TASK_ID.json",
            out: "/w d/chunk-$SLURM_ARRAY_TASK_ID.out.json",
            robot_record: None,
        };
        let line = worker_command_line(Path::new("/opt/jc it's/jetcodesign"), &files, 3);
        assert_eq!(
            line,
            r#"exec '/opt/jc it'\''s/jetcodesign' 'evaluate' '--batch' '/w d/chunk-'"$SLURM_ARRAY_TASK_ID"'.json' '--out' '/w d/chunk-'"$SLURM_ARRAY_TASK_ID"'.out.json' '--threads' '3'"#
        );
        let files = WorkerFiles {
            batch: "b.json",
            out: "o.json",
            robot_record: Some(Path::new("/s/robot.json")),
        };
        assert_eq!(
            worker_args(&files, 2),
            [
                "evaluate",
                "--batch",
                "b.json",
                "--out",
                "o.json",
                "--threads",
                "2",
                "--robot-record",
                "/s/robot.json"
            ]
        );
    }
}
