//! The plant started at the airborne trim: at rest, the CoM at the world origin, either rigid at
//! the home posture ([`trimmed_plant`], the open-loop runs) or settled into its loaded servo
//! equilibrium ([`settled_plant`], the flights).

use nalgebra::Vector3;

use jc_model::Robot;
use jc_model::kinematics::Posture;

use super::{Plant, PlantError};
use crate::jets::{JetState, NUM_JETS};
use crate::trim::solve_trim;

/// The home posture of a robot as a name → angle map.
pub fn home_posture(robot: &Robot) -> Posture {
    robot.home_posture.clone()
}

/// Builds the plant at the airborne trim: home posture, zero velocity, root CoM at the origin.
pub fn trimmed_plant(robot: &Robot) -> Result<(Plant, [f64; NUM_JETS]), PlantError> {
    plant_at_trim(robot, robot)
}

/// [`trimmed_plant`] of `robot` at the attitude and thrusts trimmed on `trim_robot`.
fn plant_at_trim(
    robot: &Robot,
    trim_robot: &Robot,
) -> Result<(Plant, [f64; NUM_JETS]), PlantError> {
    let posture = home_posture(robot);
    let trim = solve_trim(trim_robot, &posture, 9.81)?;
    let joints = robot.home_configuration();
    let root = trim.root_pose(Vector3::zeros());
    let jets = trim.thrusts_n.map(|t| JetState {
        thrust_n: t,
        rate_n_per_s: 0.0,
    });
    let mut plant = Plant::new(robot, &root, &joints, jets)?;
    // Put the CoM at the world origin so track offsets are world positions.
    let com = plant.state()?.com_m;
    let mut q = plant.q.clone();
    for k in 0..3 {
        q[k] -= com[k];
    }
    plant.q = q;
    Ok((plant, trim.thrusts_n))
}

/// Fixed-point passes of [`settled_plant`]; the sag changes the trim by well under 1 % per pass.
const SAG_PASSES: usize = 4;

/// The trimmed plant started at its loaded servo equilibrium: every joint commanded to the home
/// posture but deflected by the static torque it carries (gravity and thrusts) over its servo
/// gain, with attitude and thrusts trimmed for that deflected posture. Started from the rigid
/// trim instead, the servos sag in the first second and the CoM drops by ≈ 1 cm before the MPC
/// catches it (the lab lets its robot settle for 2 s on the ground before flying).
///
/// The trims are solved on `trim_robot`: the robot the controller believes it flies, so that it
/// starts at the thrusts it expects to hold `robot` (one and the same robot when the controller's
/// nominal model is the plant's).
pub fn settled_plant(
    robot: &Robot,
    trim_robot: &Robot,
) -> Result<(Plant, [f64; NUM_JETS]), PlantError> {
    let home = robot.home_configuration();
    let (mut plant, mut thrusts) = plant_at_trim(robot, trim_robot)?;
    for _ in 0..SAG_PASSES {
        let torques = plant.static_joint_torques()?;
        let kp = plant.servo_kp();
        // A joint without position gain has no servo equilibrium to settle into: keep it home.
        let joints: Vec<f64> = (0..home.len())
            .map(|k| {
                if kp[k] > 0.0 {
                    home[k] - torques[k] / kp[k]
                } else {
                    home[k]
                }
            })
            .collect();
        let names = &plant.model.joint_names;
        let posture: Posture = names.iter().cloned().zip(joints.iter().copied()).collect();
        let trim = solve_trim(trim_robot, &posture, 9.81)?;
        thrusts = trim.thrusts_n;
        let jets = thrusts.map(|t| JetState {
            thrust_n: t,
            rate_n_per_s: 0.0,
        });
        plant = Plant::new(robot, &trim.root_pose(Vector3::zeros()), &joints, jets)?;
    }
    let com = plant.state()?.com_m;
    for k in 0..3 {
        plant.q[k] -= com[k];
    }
    plant.hold_with_current_sag(&home);
    Ok((plant, thrusts))
}
