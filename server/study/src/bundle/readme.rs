//! The bundle's README: what the evaluation is, its stored objectives, the exact command that
//! re-flies it and what each file holds.

use std::fmt::Write;

use jc_design::{Design, RobotRecord};
use jc_flight::WeightMultipliers;
use jc_flight::mpc::weights::Weights;

use super::BundleOptions;
use super::refly::{DESIGNS_FILE, REFLY_FILE, Refly, TRACK_FILE, WEIGHTS_FILE};
use super::robust::Robust;
use crate::config::StudyConfig;
use crate::records::StudyRow;
use crate::report::EvaluationView;

/// What the README tells.
pub struct Facts<'a> {
    pub study: &'a StudyRow,
    pub config: &'a StudyConfig,
    pub view: &'a EvaluationView,
    pub design: &'a Design,
    pub record: &'a RobotRecord,
    pub options: &'a BundleOptions,
    pub refly: &'a Refly,
    /// Why there is no replay log (the flight could not start), if so.
    pub no_log: Option<&'a str>,
    /// The other members, to describe.
    pub members: &'a [&'a str],
    /// A robust study's evaluation: its scenario members and re-flies.
    pub robust: Option<&'a Robust>,
}

/// Each weight group's field in the MPC's absolute weights ([`Weights`]).
const ABSOLUTE_FIELDS: [&str; 8] = [
    "com_position",
    "linear_momentum",
    "rpy",
    "angular_momentum",
    "com_error",
    "rpy_error",
    "joint_delta",
    "throttle_rate",
];

fn describe(member: &str) -> String {
    match member {
        REFLY_FILE => "the re-fly command as an argument list, with the stored objectives (and their IEEE-754 bits)".into(),
        DESIGNS_FILE => "a design file holding exactly this design (`--designs designs.json --design ID`)".into(),
        WEIGHTS_FILE => "the 8 weight multipliers by group (`fly --weights-file` reads it)".into(),
        "mpc-weights.json" => "the multipliers and the absolute weights of the MPC cost they give".into(),
        TRACK_FILE => "the track as the study stores it (the spec `--track` reads)".into(),
        "options.json" => "MPC period, QP backend, plant jet and MPC model; the jet network by path and SHA-256".into(),
        "evaluation.json" => "the stored evaluation: weights, objectives, feasibility, diagnostics".into(),
        "robot-record.json" => "the study's robot record as stored: source paths and a SHA-256 per file".into(),
        "variation.toml" => "the variation spec the record names, as hashed there".into(),
        "log.json" => "the replay log (50 Hz) of this flight, as the dashboard's replay plays it".into(),
        "model/robot.urdf" => "the design's robot as URDF (meshes in model/meshes/), for CAD and simulators".into(),
        "model/robot.xml" => "the design's robot as MJCF (MuJoCo), sharing the meshes".into(),
        m if m.starts_with("stress/") && m.ends_with(".toml") => "a scenario set a stored stress test flew, its text as stored (see Stress tests)".into(),
        m if m.starts_with("stress/") => "a stored stress test: statistics and per-scenario outcomes, as the API returns them (see Stress tests)".into(),
        _ => String::new(),
    }
}

fn status(f: &Facts<'_>) -> String {
    let v = f.view;
    if let Some(reason) = f.no_log {
        return format!(
            "The flight could not start ({reason}): the study stores no objectives, the bundle has \
             no replay log, and the re-fly stops with the same error."
        );
    }
    if let Some(r) = f.robust {
        return super::robust::status(r, v.on_front);
    }
    if let Some(p) = &v.pruned {
        return format!(
            "A flight stopped early by exact pruning after {} s of the {} s track: it could not \
             survive selection, so the study stores no objectives, only lower bounds (MSE_total \
             ≥ {} m², E ≥ {} J). The re-fly flies the whole track and prints the full flight's \
             objectives, which the study never stored.",
            p.flown_s,
            f.config.track.end_time_s(),
            p.mse_total_m2,
            p.energy_j
        );
    }
    if !v.feasible {
        return format!(
            "An infeasible flight: {} (violation {}). The study stores no objectives; the re-fly \
             prints `\"feasible\": false` with the same reason.",
            v.failure_reason.as_deref().unwrap_or("no reason recorded"),
            v.violation
        );
    }
    if v.on_front {
        "A feasible flight on the study's Pareto front.".into()
    } else {
        "A feasible flight, not on the study's Pareto front.".into()
    }
}

/// What a re-fly command is made of (and what it does not fly).
fn built_from(subject: &str, design: &Design) -> String {
    format!(
        "{subject} is built from the study's own inputs: the robot its record names \
         (`robot-record.json`), the design file `{DESIGNS_FILE}` holding exactly design {}, the \
         weights in shortest round-trip form, the stored track (`{TRACK_FILE}`) and the flight \
         options (`options.json`). It does not fly `model/robot.urdf`: that export rounds joint \
         origins, so a flight of it need not match to the bit.",
        design.id
    )
}

/// The README text.
pub fn text(f: &Facts<'_>) -> String {
    let v = f.view;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# Study {} '{}', evaluation {}\n",
        f.study.id, f.study.name, v.evaluation_id
    );
    let _ = writeln!(
        s,
        "Design {} (representative of cluster {}; generation {}, individual {}) of the robot \
         {} (robot sha256 {}), flown on the track '{}' with the MPC weights below. {}\n",
        f.design.id,
        v.cluster,
        v.generation,
        v.index,
        f.record.source.describe(),
        f.record.sha256,
        f.config.track.name(),
        status(f)
    );
    let _ = writeln!(s, "## Stored objectives\n");
    match (v.mse_total_m2, v.energy_j) {
        (Some(mse), Some(e)) => {
            let _ = writeln!(
                s,
                "| MSE_total [m²] | E [J] |\n|---|---|\n| {mse} | {e} |\n"
            );
            let _ = writeln!(
                s,
                "Shortest round-trip form: these decimal texts read back to the stored doubles \
                 exactly.\n"
            );
            if let Some(r) = f.robust {
                let _ = writeln!(
                    s,
                    "They are the {} of each objective over the scenarios that flew (see \
                     \"Robust objectives\").\n",
                    r.file.statistic
                );
            }
        }
        _ => {
            let _ = writeln!(s, "None (see above).\n");
        }
    }
    match f.robust {
        Some(r) => {
            s.push_str(&super::robust::readme(r, f.refly));
            let _ = writeln!(s, "{}\n", built_from("Every command here", f.design));
        }
        None => {
            let _ = writeln!(s, "## Re-fly\n");
            let _ = writeln!(
                s,
                "In this folder (the one holding this README), with `jetcodesign` on the PATH:\n\n\
                 ```sh\n{}\n```\n",
                f.refly.command_line
            );
            let _ = writeln!(
                s,
                "`fly --json` prints `feasible`, `mse_total_m2` and `energy_j`; for a feasible \
                 flight they are the stored objectives above, bit for bit. `{REFLY_FILE}` holds \
                 the same command as an argument list and the stored values. {}\n",
                built_from("The command", f.design)
            );
        }
    }
    if let Some(nn) = &f.options.jet_nn {
        let _ = writeln!(
            s,
            "The jet network is the user's checkpoint, named here and not copied: `{}` \
             (sha256 {}). The command reads it from that path.\n",
            nn.path, nn.sha256
        );
    }
    let _ = writeln!(s, "## Weights\n");
    let _ = writeln!(
        s,
        "| group | multiplier | absolute MPC weight (`mpc-weights.json`) |\n|---|---|---|"
    );
    let weights = WeightMultipliers::from_named(v.weights.iter().map(|(k, w)| (k.as_str(), *w)))
        .unwrap_or_default();
    let absolute = serde_json::to_value(Weights::from_multipliers(&weights)).unwrap_or_default();
    for (name, field) in jc_flight::WEIGHT_NAMES.iter().zip(ABSOLUTE_FIELDS) {
        let _ = writeln!(
            s,
            "| {name} | {} | {field} = {} |",
            v.weights.get(*name).copied().unwrap_or(f64::NAN),
            absolute
                .get(field)
                .map(|x| x.to_string())
                .unwrap_or_default()
        );
    }
    let _ = writeln!(
        s,
        "\nThe weights the study does not tune are fixed: initial_throttle = {}, \
         posture_regularisation = {}.\n",
        absolute["initial_throttle"], absolute["posture_regularisation"]
    );
    let _ = writeln!(s, "## Files\n\n| file | what it holds |\n|---|---|");
    let _ = writeln!(s, "| README.md | this text |");
    let meshes = f
        .members
        .iter()
        .filter(|m| m.starts_with("model/meshes/"))
        .count();
    for m in f.members.iter().filter(|m| !m.starts_with("model/meshes/")) {
        // A robust bundle says what its own members hold, and what the shared ones mean there.
        let what = f
            .robust
            .and_then(|_| super::robust::describe(m))
            .map_or_else(|| describe(m), String::from);
        let _ = writeln!(s, "| {m} | {what} |");
    }
    if meshes > 0 {
        let _ = writeln!(
            s,
            "| model/meshes/*.stl | the {meshes} visual meshes (binary STL) of both model files |"
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Overrides, Preset};
    use crate::pruning::PrunedBound;
    use crate::records::{EvaluationRow, StudyState};

    /// The README of a made-up evaluation of a `short` study on the built-in robot.
    fn readme(row: EvaluationRow, on_front: bool, no_log: Option<&str>) -> String {
        let config = StudyConfig::from_preset(
            Preset::Paper50,
            &Overrides {
                track: Some("short".into()),
                ..Overrides::default()
            },
        )
        .unwrap();
        let study = StudyRow {
            id: 4,
            name: "tiny".into(),
            preset: "paper-50".into(),
            config_json: String::new(),
            seed: 1,
            state: StudyState::Finished,
            stop_requested: false,
            clustering_id: 1,
            population_size: 4,
            generations: 1,
            reference_point: None,
            runner_pid: None,
            error: None,
            created_at: String::new(),
            updated_at: String::new(),
            robot_json: None,
            finish_reason: None,
            note: String::new(),
        };
        let mut view = crate::report::evaluation_views(std::slice::from_ref(&row)).remove(0);
        view.on_front = on_front;
        let design = Design {
            id: 17,
            params: jc_model::DesignParams::nominal(),
        };
        let options = BundleOptions {
            mpc_period_s: 0.005,
            mpc_period_ms: 5.0,
            qp: "fast".into(),
            jet_plant: "lab-nn".into(),
            mpc_model: "attitude".into(),
            jet_nn: Some(super::super::JetNetwork {
                path: "/nets/model_7.pth".into(),
                sha256: "ab12".into(),
            }),
        };
        let record = jc_design::Workbench::builtin().record().clone();
        let refly = Refly::new(
            &record.source,
            &design,
            &WeightMultipliers(row.weights),
            &options,
            &row,
        );
        text(&Facts {
            study: &study,
            config: &config,
            view: &view,
            design: &design,
            record: &record,
            options: &options,
            refly: &refly,
            no_log,
            members: &["refly.json", "model/meshes/a_0.stl", "model/meshes/b_0.stl"],
            robust: None,
        })
    }

    fn row(
        objectives: Option<[f64; 2]>,
        pruned: Option<PrunedBound>,
        reason: &str,
    ) -> EvaluationRow {
        EvaluationRow {
            id: 9,
            study_id: 4,
            generation: 1,
            index: 2,
            genes_json: "[]".into(),
            design_id: 17,
            cluster: 0,
            weights: [0.1, 2.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.5],
            objectives,
            feasible: objectives.is_some(),
            violation: if objectives.is_some() { 0.0 } else { 0.25 },
            diagnostics_json: if reason.is_empty() {
                "{}".into()
            } else {
                format!("{{\"failure_reason\": \"{reason}\"}}")
            },
            wall_s: 1.0,
            finished_at: String::new(),
            pruned,
            scenarios: Vec::new(),
        }
    }

    #[test]
    fn each_kind_of_evaluation_says_what_it_is() {
        let front = readme(row(Some([0.1 + 0.2, 695.0]), None, ""), true, None);
        assert!(
            front.contains("A feasible flight on the study's Pareto front."),
            "{front}"
        );
        assert!(front.contains("| 0.30000000000000004 | 695 |"), "{front}");
        assert!(
            front.contains(
                "--weights w_x=0.1,w_l=2,w_phi=1,w_omega=1,w_ex=1,w_ephi=1,w_ds=1,w_uth=0.5"
            ),
            "{front}"
        );
        assert!(
            front.contains("--jet-plant lab-nn --jet-nn /nets/model_7.pth"),
            "{front}"
        );
        assert!(
            front.contains("`/nets/model_7.pth` (sha256 ab12)"),
            "{front}"
        );
        // The lab's W_x (500, 500, 5000) times 0.1 (docs/flight.md).
        assert!(
            front.contains("| w_x | 0.1 | com_position = [50.0,50.0,500.0] |"),
            "{front}"
        );
        assert!(
            front.contains("| model/meshes/*.stl | the 2 visual meshes"),
            "{front}"
        );
        let off = readme(row(Some([1.0, 2.0]), None, ""), false, None);
        assert!(off.contains("A feasible flight, not on the study's Pareto front."));
        let bad = readme(row(None, None, "CoM error 2.51 m above 2.5 m"), false, None);
        assert!(
            bad.contains("An infeasible flight: CoM error 2.51 m above 2.5 m (violation 0.25)."),
            "{bad}"
        );
        let bound = PrunedBound {
            mse_total_m2: 0.01,
            energy_j: 300.0,
            flown_s: 7.5,
        };
        let pruned = readme(row(None, Some(bound), "pruned"), false, None);
        assert!(
            pruned.contains("stopped early by exact pruning after 7.5 s of the 15 s track"),
            "{pruned}"
        );
        assert!(
            pruned.contains("(MSE_total ≥ 0.01 m², E ≥ 300 J)"),
            "{pruned}"
        );
        let stuck = readme(
            row(None, None, "no trim"),
            false,
            Some("no trim for design 17"),
        );
        assert!(
            stuck.contains("The flight could not start (no trim for design 17)"),
            "{stuck}"
        );
    }
}
