//! Open-loop plant runs: start at the airborne trim, hold fixed thrusts and joint targets for a
//! while, report the initial and final pose of `root_link` and the joint angles. These runs are
//! what the MuJoCo cross-check compares against.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use jc_model::Robot;
// The plant clamps thrusts to the MJCF motors' range.
use jc_model::export::mjcf::MAX_THRUST_N;

use crate::jets::{JetModel, NUM_JETS};
use crate::plant::{
    FlightLog, JetDrive, PHYSICS_DT_S, Plant, PlantError, log_sample, trimmed_plant,
};

/// Errors of an open-loop run (all bad input is reported before the run starts).
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error("sim: duration {0} s must be finite and at least one physics step (0.001 s)")]
    Duration(f64),
    #[error("sim: thrust of jet {jet} = {thrust_n} N must be finite and within 0–{MAX_THRUST_N} N")]
    Thrust { jet: usize, thrust_n: f64 },
    #[error(
        "sim: --thrusts needs {NUM_JETS} comma-separated values (l_arm, r_arm, chest_l, chest_r), got '{0}'"
    )]
    ThrustList(String),
    #[error("sim: joint target '{0}' is not NAME=RAD")]
    TargetSyntax(String),
    #[error("sim: unknown joint '{name}' (joints: {known})")]
    UnknownJoint { name: String, known: String },
    #[error(
        "sim: joint target {name} = {value} rad must be finite and within [{lower}, {upper}] rad"
    )]
    Target {
        name: String,
        value: f64,
        lower: f64,
        upper: f64,
    },
    #[error("sim: log rate {0} Hz must be positive and finite")]
    LogRate(f64),
    #[error("sim: state became non-finite at t = {0:.3} s")]
    Diverged(f64),
    #[error(transparent)]
    Plant(#[from] PlantError),
}

/// What to hold and for how long.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct SimSettings {
    /// Simulated time (s), rounded to whole 1 ms physics steps.
    pub duration_s: f64,
    /// Thrusts held fixed (N, l_arm, r_arm, chest_l, chest_r); `None` keeps the trim thrusts.
    pub thrusts_n: Option<[f64; NUM_JETS]>,
    /// Joint targets (rad) by joint name that replace the home posture's.
    pub joint_targets_rad: BTreeMap<String, f64>,
    /// Replay log rate (Hz); `None` for no log.
    pub log_rate_hz: Option<f64>,
}

/// Pose of `root_link` (world) and the joint angles by name.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimState {
    pub time_s: f64,
    pub base_position_m: [f64; 3],
    pub base_quat_wxyz: [f64; 4],
    pub joint_positions_rad: BTreeMap<String, f64>,
}

/// The result of an open-loop run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimResult {
    pub initial: SimState,
    #[serde(rename = "final")]
    pub final_state: SimState,
    /// Thrusts held (N).
    pub thrusts_n: [f64; NUM_JETS],
    /// Joint targets held (rad), every joint.
    pub joint_targets_rad: BTreeMap<String, f64>,
    #[serde(skip)]
    pub log: Option<FlightLog>,
}

/// Parses `T1,T2,T3,T4` (N) and checks the range.
pub fn parse_thrusts(text: &str) -> Result<[f64; NUM_JETS], SimError> {
    let values: Vec<&str> = text.split(',').map(str::trim).collect();
    if values.len() != NUM_JETS {
        return Err(SimError::ThrustList(text.to_string()));
    }
    let mut out = [0.0; NUM_JETS];
    for (jet, v) in values.iter().enumerate() {
        out[jet] = v
            .parse()
            .map_err(|_| SimError::ThrustList(text.to_string()))?;
    }
    check_thrusts(&out)?;
    Ok(out)
}

fn check_thrusts(thrusts: &[f64; NUM_JETS]) -> Result<(), SimError> {
    for (jet, &t) in thrusts.iter().enumerate() {
        if !(t.is_finite() && (0.0..=MAX_THRUST_N).contains(&t)) {
            return Err(SimError::Thrust { jet, thrust_n: t });
        }
    }
    Ok(())
}

/// Parses `NAME=RAD,...` (names are checked against the robot by [`simulate`]).
pub fn parse_joint_targets(text: &str) -> Result<BTreeMap<String, f64>, SimError> {
    let mut out = BTreeMap::new();
    for item in text.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let (name, value) = item
            .split_once('=')
            .ok_or_else(|| SimError::TargetSyntax(item.to_string()))?;
        let value: f64 = value
            .trim()
            .parse()
            .map_err(|_| SimError::TargetSyntax(item.to_string()))?;
        out.insert(name.trim().to_string(), value);
    }
    Ok(out)
}

fn snapshot(plant: &Plant) -> SimState {
    let q = plant.q.as_slice();
    let quat = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
        q[6], q[3], q[4], q[5],
    ));
    SimState {
        time_s: plant.time_s,
        base_position_m: [q[0], q[1], q[2]],
        base_quat_wxyz: [quat.w, quat.i, quat.j, quat.k],
        joint_positions_rad: plant
            .model
            .joint_names
            .iter()
            .enumerate()
            .map(|(k, n)| (n.clone(), plant.joint_position(k)))
            .collect(),
    }
}

/// Runs the plant from the airborne trim with the controls of `settings` held fixed.
pub fn simulate(robot: &Robot, settings: &SimSettings) -> Result<SimResult, SimError> {
    let steps = (settings.duration_s / PHYSICS_DT_S).round();
    if !(settings.duration_s.is_finite() && steps >= 1.0) {
        return Err(SimError::Duration(settings.duration_s));
    }
    if let Some(t) = &settings.thrusts_n {
        check_thrusts(t)?;
    }
    if let Some(hz) = settings.log_rate_hz
        && !(hz.is_finite() && hz > 0.0)
    {
        return Err(SimError::LogRate(hz));
    }
    let (mut plant, trim_thrusts) = trimmed_plant(robot)?;
    for (name, &value) in &settings.joint_targets_rad {
        let k = plant
            .model
            .joint_names
            .iter()
            .position(|n| n == name)
            .ok_or_else(|| SimError::UnknownJoint {
                name: name.clone(),
                known: plant.model.joint_names.join(", "),
            })?;
        let (lower, upper) = plant.model.joint_limits[k]
            .map(|l| (l.lower_rad, l.upper_rad))
            .unwrap_or((f64::NEG_INFINITY, f64::INFINITY));
        if !(value.is_finite() && (lower..=upper).contains(&value)) {
            return Err(SimError::Target {
                name: name.clone(),
                value,
                lower,
                upper,
            });
        }
        plant.joint_targets[k] = value;
    }
    let thrusts = settings.thrusts_n.unwrap_or(trim_thrusts);
    plant.drive = JetDrive::FixedThrust(thrusts);
    let initial = snapshot(&plant);
    let steps = steps as u64;
    let log_every = settings
        .log_rate_hz
        .map(|hz| ((1.0 / hz) / PHYSICS_DT_S).round().max(1.0) as u64);
    let mut log = log_every.map(|every| FlightLog {
        joint_names: plant.model.joint_names.clone(),
        samples: Vec::with_capacity((steps / every) as usize + 2),
    });
    // The log's throttle column: the steady throttle of each held thrust (saturated outside the
    // jet's 0–100 % range), the reference is the trim CoM.
    let jet_model = JetModel::lab();
    let throttles = thrusts.map(|t| {
        jet_model
            .steady_throttle_pct(t)
            .unwrap_or(if t < jet_model.thrust_mean_n {
                0.0
            } else {
                100.0
            })
    });
    let com0 = plant.state()?.com_m;
    let record = |plant: &mut Plant, log: &mut Option<FlightLog>| -> Result<(), SimError> {
        if let Some(log) = log.as_mut() {
            let com = plant.state()?.com_m;
            log.samples.push(log_sample(plant, com, com0, throttles));
        }
        Ok(())
    };
    record(&mut plant, &mut log)?;
    for step in 1..=steps {
        plant.step()?;
        if !plant.q.iter().chain(plant.v.iter()).all(|x| x.is_finite()) {
            return Err(SimError::Diverged(plant.time_s));
        }
        if log_every.is_some_and(|every| step % every == 0) {
            record(&mut plant, &mut log)?;
        }
    }
    let final_state = snapshot(&plant);
    let joint_targets_rad = plant
        .model
        .joint_names
        .iter()
        .zip(plant.joint_targets.iter())
        .map(|(n, &t)| (n.clone(), t))
        .collect();
    Ok(SimResult {
        initial,
        final_state,
        thrusts_n: thrusts,
        joint_targets_rad,
        log,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parsing_names_the_fault() {
        assert_eq!(
            parse_thrusts("1, 2,3,4").unwrap(),
            [1.0, 2.0, 3.0, 4.0],
            "spaces are allowed"
        );
        assert!(matches!(
            parse_thrusts("1,2,3"),
            Err(SimError::ThrustList(_))
        ));
        assert!(matches!(
            parse_thrusts("1,2,3,x"),
            Err(SimError::ThrustList(_))
        ));
        let e = parse_thrusts("1,2,260,4").unwrap_err();
        assert!(matches!(e, SimError::Thrust { jet: 2, .. }), "{e}");
        assert!(matches!(
            parse_thrusts("1,2,NaN,4"),
            Err(SimError::Thrust { jet: 2, .. })
        ));
        let t = parse_joint_targets("l_elbow=0.5, neck_pitch = -0.1").unwrap();
        assert_eq!(t["l_elbow"], 0.5);
        assert_eq!(t["neck_pitch"], -0.1);
        assert!(matches!(
            parse_joint_targets("l_elbow"),
            Err(SimError::TargetSyntax(_))
        ));
    }

    #[test]
    fn bad_settings_are_errors_before_the_run() {
        let robot = jc_design::Workbench::builtin().base().clone();
        let ok = SimSettings {
            duration_s: 0.01,
            ..Default::default()
        };
        for d in [0.0, -1.0, f64::NAN, f64::INFINITY, 0.0004] {
            let s = SimSettings {
                duration_s: d,
                ..ok.clone()
            };
            assert!(
                matches!(simulate(&robot, &s), Err(SimError::Duration(_))),
                "{d}"
            );
        }
        let mut s = ok.clone();
        s.joint_targets_rad.insert("l_wing".into(), 0.0);
        let e = simulate(&robot, &s).unwrap_err();
        assert!(e.to_string().contains("unknown joint 'l_wing'"), "{e}");
        let mut s = ok.clone();
        s.joint_targets_rad.insert("l_elbow".into(), 10.0);
        let e = simulate(&robot, &s).unwrap_err();
        assert!(e.to_string().contains("l_elbow = 10"), "{e}");
        let s = SimSettings {
            thrusts_n: Some([100.0, -1.0, 100.0, 100.0]),
            ..ok.clone()
        };
        assert!(matches!(
            simulate(&robot, &s),
            Err(SimError::Thrust { jet: 1, .. })
        ));
    }

    #[test]
    fn zero_thrust_is_free_fall_and_defaults_hold_trim() {
        let robot = jc_design::Workbench::builtin().base().clone();
        // No thrust for 0.3 s = n steps of dt: semi-implicit Euler falls g dt² n (n + 1) / 2
        // = 0.4429 m (exact free fall g t²/2 = 0.4415 m; the extra g t dt / 2 = 1.5 mm is the
        // scheme's), less the base damping's drag c g t³ / (6 m) = 1.3 mm (c = 2 N·s/m,
        // m = 65.95 kg). 0.1 mm allows for the drag's second-order terms.
        let s = SimSettings {
            duration_s: 0.3,
            thrusts_n: Some([0.0; NUM_JETS]),
            log_rate_hz: Some(50.0),
            ..Default::default()
        };
        let r = simulate(&robot, &s).unwrap();
        let dz = r.final_state.base_position_m[2] - r.initial.base_position_m[2];
        let (t, dt, g): (f64, f64, f64) = (0.3, PHYSICS_DT_S, 9.81);
        let expected = -0.5 * g * t * (t + dt) + 2.0 * g * t.powi(3) / (6.0 * 65.95);
        assert!(
            (dz - expected).abs() < 1e-4,
            "fell {dz} m, expected {expected} m"
        );
        assert!((r.final_state.time_s - 0.3).abs() < 1e-9);
        let log = r.log.unwrap();
        assert_eq!(log.samples.len(), 16, "0.3 s at 50 Hz plus the start");
        assert_eq!(log.joint_names.len(), 26);
        // Defaults: the trim thrusts and the home posture are held, the robot stays put (the
        // servo sag drifts it by millimetres, see tests/it/plant_open_loop.rs).
        let r = simulate(
            &robot,
            &SimSettings {
                duration_s: 0.2,
                ..Default::default()
            },
        )
        .unwrap();
        let moved: f64 = (0..3)
            .map(|k| (r.final_state.base_position_m[k] - r.initial.base_position_m[k]).powi(2))
            .sum::<f64>()
            .sqrt();
        assert!(moved < 5e-3, "moved {moved} m");
        assert!((r.thrusts_n.iter().sum::<f64>() - 696.7).abs() < 0.5);
        for (name, q) in &r.initial.joint_positions_rad {
            assert_eq!(robot.home_posture.get(name).copied().unwrap_or(0.0), *q);
        }
    }
}
