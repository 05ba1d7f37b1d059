//! The public iRonCub-Mk3 (from [`crate::reference`]) as the tests' robot, in the two forms
//! they need. Each needs a project crate, so each sits behind a feature (`model`, `design`):
//! a crate's tests may only turn on the features of crates it depends on, never one that
//! depends on the crate itself.

use jc_model::Robot;

use crate::reference::{reference_root, reference_urdf};

/// The public iRonCub-Mk3 exactly as its URDF describes it: home posture all zeros and no servo
/// gains (the URDF has neither). The kinematics and dynamics are checked against this one.
pub fn reference_urdf_robot() -> Robot {
    jc_model::urdf::load_urdf(&reference_urdf(), Some(&reference_root()))
        .expect("the public iRonCub-Mk3 URDF loads")
}

/// The public iRonCub-Mk3 URDF given the built-in model's home posture and servo gains (the
/// lab's), so that it can fly: the controller starts from that posture and the simulator's
/// joint servos need the gains.
#[cfg(feature = "design")]
pub fn reference_robot_with_builtin_pose_and_servos() -> Robot {
    let mut robot = reference_urdf_robot();
    let builtin = jc_design::Workbench::builtin().base().clone();
    robot.home_posture = builtin.home_posture;
    robot.servos = builtin.servos;
    robot
}
