//! The replay log of a run (a flight or an open-loop run): root_link pose, joints, thrusts,
//! throttles and the CoM with its reference, sampled from the plant.

use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use super::Plant;
use crate::jets::NUM_JETS;

/// One replay sample.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LogSample {
    pub time_s: f64,
    pub base_position_m: [f64; 3],
    pub base_quat_wxyz: [f64; 4],
    pub joint_positions_rad: Vec<f64>,
    pub thrusts_n: [f64; NUM_JETS],
    pub throttles_pct: [f64; NUM_JETS],
    pub com_m: [f64; 3],
    pub com_ref_m: [f64; 3],
}

/// The replay log of a flight (root_link pose, joints in `joint_names` order).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct FlightLog {
    pub joint_names: Vec<String>,
    pub samples: Vec<LogSample>,
}

/// One replay sample of the plant's current state.
pub(crate) fn log_sample(
    plant: &Plant,
    com: Vector3<f64>,
    com_ref: Vector3<f64>,
    throttles: [f64; NUM_JETS],
) -> LogSample {
    let q = plant.q.as_slice();
    let quat = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[6], q[3], q[4], q[5]));
    LogSample {
        time_s: plant.time_s,
        base_position_m: [q[0], q[1], q[2]],
        base_quat_wxyz: [quat.w, quat.i, quat.j, quat.k],
        joint_positions_rad: (0..plant.model.n_joints)
            .map(|k| plant.joint_position(k))
            .collect(),
        thrusts_n: plant.thrusts_n(),
        throttles_pct: throttles,
        com_m: com.into(),
        com_ref_m: com_ref.into(),
    }
}
