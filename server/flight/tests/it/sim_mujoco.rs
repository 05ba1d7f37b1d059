//! Cross-check of the plant against MuJoCo (python package `mujoco`): the MJCF that `model
//! export` writes for the nominal design, started in the same state as `sim` (trim pose, home
//! posture, at rest) and driven by the same fixed controls, must end in the same place.
//! The helper is `mujoco_sim.py` beside this file; a missing package fails the test.

use std::collections::BTreeMap;
use std::path::Path;

use jc_flight::sim::{SimResult, SimSettings, SimState, simulate};
use jc_model::export::mjcf::write_mjcf;
use jc_model::{DesignParams, Robot};
use jc_testkit::Python;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use serde_json::{Value, json};

fn nominal() -> Robot {
    jc_design::Workbench::builtin()
        .realise(&DesignParams::nominal())
        .unwrap()
}

fn mujoco(
    xml: &Path,
    dir: &Path,
    ours: &SimResult,
    robot: &Robot,
    integrator: &str,
    timestep_s: f64,
) -> Value {
    let mut ctrl: BTreeMap<String, f64> = ours
        .joint_targets_rad
        .iter()
        .map(|(j, &q)| (format!("{j}_motor"), q))
        .collect();
    for (jet, &t) in robot.jets.iter().zip(&ours.thrusts_n) {
        ctrl.insert(jet.clone(), t);
    }
    let run = json!({
        "base_position_m": ours.initial.base_position_m,
        "base_quat_wxyz": ours.initial.base_quat_wxyz,
        "joint_positions_rad": ours.initial.joint_positions_rad,
        "ctrl": ctrl,
        "duration_s": ours.final_state.time_s - ours.initial.time_s,
        "integrator": integrator,
        "timestep": timestep_s,
    });
    let run_file = dir.join(format!("run_{integrator}.json"));
    std::fs::write(&run_file, run.to_string()).unwrap();
    Python::new(
        concat!(env!("CARGO_MANIFEST_DIR"), "/tests/mujoco_sim.py"),
        "mujoco",
    )
    .arg(xml)
    .arg(&run_file)
    .json()
}

fn quat(q: &[f64; 4]) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3]))
}

/// Differences of a MuJoCo end state from ours: base position (m), base orientation (rad),
/// largest joint-angle difference (rad) and its joint.
struct Diff {
    position_m: f64,
    angle_rad: f64,
    joint_rad: f64,
    joint: String,
}

fn diff(ours: &SimState, mj: &Value) -> Diff {
    let p = Vector3::from_iterator((0..3).map(|k| mj["base_position_m"][k].as_f64().unwrap()));
    let position_m = (p - Vector3::from(ours.base_position_m)).norm();
    let q = [0, 1, 2, 3].map(|k| mj["base_quat_wxyz"][k].as_f64().unwrap());
    let angle_rad = quat(&ours.base_quat_wxyz).angle_to(&quat(&q));
    let (mut joint_rad, mut joint) = (0.0, String::new());
    let theirs = mj["joint_positions_rad"].as_object().unwrap();
    assert_eq!(theirs.len(), ours.joint_positions_rad.len());
    for (name, &a) in &ours.joint_positions_rad {
        let b = theirs[name].as_f64().unwrap();
        if (a - b).abs() > joint_rad {
            joint_rad = (a - b).abs();
            joint = name.clone();
        }
    }
    Diff {
        position_m,
        angle_rad,
        joint_rad,
        joint,
    }
}

#[test]
fn plant_matches_mujoco_on_the_exported_mjcf() {
    let robot = nominal();
    let tmp = tempfile::tempdir().unwrap();
    let xml = write_mjcf(&robot, &tmp.path().join("mjcf")).unwrap();
    let hold = simulate(
        &robot,
        &SimSettings {
            duration_s: 1.0,
            ..Default::default()
        },
    )
    .unwrap();
    // +10 % thrust on the left arm jet and a 0.3 rad step on the left shoulder pitch (home
    // −19°, so the target −0.03 rad stays inside [−175°, 20°]).
    let mut thrusts = hold.thrusts_n;
    thrusts[0] *= 1.1;
    let shoulder = "l_shoulder_pitch";
    let home = robot.home_posture[shoulder];
    let kicked = simulate(
        &robot,
        &SimSettings {
            duration_s: 1.0,
            thrusts_n: Some(thrusts),
            joint_targets_rad: BTreeMap::from([(shoulder.to_string(), home + 0.3)]),
            log_rate_hz: None,
        },
    )
    .unwrap();
    // The kick must move the robot far more than the tolerances, or the check proves nothing.
    let moved = diff(
        &hold.final_state,
        &json!({
            "base_position_m": kicked.final_state.base_position_m,
            "base_quat_wxyz": kicked.final_state.base_quat_wxyz,
            "joint_positions_rad": kicked.final_state.joint_positions_rad,
        }),
    );
    eprintln!(
        "kick vs hold: base {:.4} m, {:.3}°, joint {:.4} rad ({})",
        moved.position_m,
        moved.angle_rad.to_degrees(),
        moved.joint_rad,
        moved.joint
    );
    assert!(moved.position_m > 0.05 && moved.angle_rad.to_degrees() > 5.0);
    assert!(moved.joint_rad > 0.25);

    // Required: base position within 5 mm, orientation within 0.5°, joints within 0.5°, against
    // MuJoCo at the same 1 ms step, with its default Euler integrator (the lab's) and with
    // implicitfast (implicit servo damping, closer to our linearly implicit servos). Measured
    // (kick): Euler 3.2 mm, 0.11°, 0.045° (torso_pitch); implicitfast 3.1 mm, 0.11°, 0.045°;
    // hold: 0.16 mm, 0.004°, 0.003°. Nearly all of the kick's difference comes from the
    // shoulder step (thrust alone: 0.2 mm, 0.014°): the servo transient (ω ≈ 200 rad/s) is
    // resolved coarsely at 1 ms and each scheme does it its own way. No joint limit may become
    // active, since MuJoCo's constraints have no counterpart in the plant.
    for (label, ours) in [("hold", &hold), ("kick", &kicked)] {
        for integrator in ["euler", "implicitfast"] {
            let mj = mujoco(&xml, tmp.path(), ours, &robot, integrator, 1e-3);
            assert_eq!(mj["steps"], 1000);
            assert_eq!(
                mj["limit_active_steps"], 0,
                "{label}: a joint limit was hit"
            );
            let d = diff(&ours.final_state, &mj);
            eprintln!(
                "{label} / MuJoCo {integrator} 1 ms: base {:.3} mm, {:.4}°, joint {:.4}° ({})",
                d.position_m * 1e3,
                d.angle_rad.to_degrees(),
                d.joint_rad.to_degrees(),
                d.joint,
            );
            assert!(d.position_m < 5e-3, "{label}/{integrator}: base position");
            assert!(
                d.angle_rad.to_degrees() < 0.5,
                "{label}/{integrator}: base orientation"
            );
            assert!(
                d.joint_rad.to_degrees() < 0.5,
                "{label}/{integrator}: joint {}",
                d.joint
            );
        }
    }
    // Against a converged reference (RK4 at 0.1 ms; implicitfast at 0.1 ms agrees with it to
    // 0.04°) the difference is our 1 ms discretisation error, mostly shared with MuJoCo's own
    // 1 ms schemes: measured 3.5 mm, 0.47°, 0.041° on the kick, a 147° tumble. 5 mm and 1°
    // bound a first-order scheme on it; a wrong force or inertia would give centimetres.
    let mj = mujoco(&xml, tmp.path(), &kicked, &robot, "rk4", 1e-4);
    assert_eq!(mj["steps"], 10000);
    let d = diff(&kicked.final_state, &mj);
    eprintln!(
        "kick / MuJoCo rk4 0.1 ms: base {:.3} mm, {:.4}°, joint {:.4}° ({})",
        d.position_m * 1e3,
        d.angle_rad.to_degrees(),
        d.joint_rad.to_degrees(),
        d.joint,
    );
    assert!(d.position_m < 5e-3 && d.angle_rad.to_degrees() < 1.0);
    assert!(d.joint_rad.to_degrees() < 0.5, "joint {}", d.joint);
}
