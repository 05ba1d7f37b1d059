//! Plain forward kinematics and whole-body mass properties of a description at a posture.
//! (The simulator's allocation-free algorithms live in `jc-dynamics`; this is for inspection,
//! screening and export, where clarity beats speed.)

use std::collections::BTreeMap;

use nalgebra::{Isometry3, Matrix3, Vector3};

use crate::error::ModelError;
use crate::inertia::Inertial;
use crate::robot::{JointKind, Robot};

/// A joint posture by joint name (rad); joints not named are at 0.
pub type Posture = BTreeMap<String, f64>;

/// World poses of every link for a root pose and a posture (indexed like `robot.links`).
pub fn link_poses(robot: &Robot, root: &Isometry3<f64>, posture: &Posture) -> Vec<Isometry3<f64>> {
    let mut poses = Vec::with_capacity(robot.links.len());
    poses.push(*root);
    for joint in &robot.joints {
        let q = posture.get(&joint.name).copied().unwrap_or(0.0);
        debug_assert_eq!(poses.len(), joint.child);
        poses.push(poses[joint.parent] * joint.transform(q));
    }
    poses
}

/// Checks that every named joint exists and is revolute, and every value is finite.
pub fn validate_posture(robot: &Robot, posture: &Posture) -> Result<(), ModelError> {
    for (name, value) in posture {
        let j = robot.joint_index(name)?;
        if robot.joints[j].kind != JointKind::Revolute {
            return Err(ModelError::UnknownName {
                kind: "revolute joint",
                name: name.clone(),
            });
        }
        if !value.is_finite() {
            return Err(ModelError::Parameter {
                name: name.clone(),
                value: *value,
                message: "joint position must be finite".into(),
            });
        }
    }
    Ok(())
}

/// Whole-body mass properties in world axes: total mass, CoM and the inertia about the CoM.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WholeBody {
    pub mass_kg: f64,
    pub com_m: Vector3<f64>,
    pub centroidal_inertia_kgm2: Matrix3<f64>,
}

/// Whole-body mass properties at a root pose and posture.
pub fn whole_body(robot: &Robot, root: &Isometry3<f64>, posture: &Posture) -> WholeBody {
    let poses = link_poses(robot, root, posture);
    let world: Vec<Inertial> = robot
        .links
        .iter()
        .zip(&poses)
        .map(|(l, p)| l.inertial.transformed(p))
        .collect();
    let total = Inertial::sum(&world);
    WholeBody {
        mass_kg: total.mass_kg,
        com_m: total.com_m,
        centroidal_inertia_kgm2: total.inertia_kgm2,
    }
}
