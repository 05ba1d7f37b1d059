//! Airborne trim: the `root_link` attitude (roll, pitch; yaw held) and the four thrusts for
//! which the net force and the net torque about the CoM vanish at a fixed posture.

use nalgebra::{Isometry3, SMatrix, SVector, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use jc_model::Robot;
use jc_model::kinematics::{Posture, link_poses};

/// Why a trim could not be found.
#[derive(Debug, thiserror::Error)]
pub enum TrimError {
    #[error("robot '{0}' does not name four jet frames")]
    NoJets(String),
    #[error("trim did not converge (residual {residual:.3e} after {iterations} Newton steps)")]
    NoConvergence { residual: f64, iterations: usize },
    #[error("trim needs thrust {thrust_n:.1} N on jet {jet}, outside 0–250 N")]
    ThrustOutOfRange { jet: usize, thrust_n: f64 },
    #[error(transparent)]
    Model(#[from] jc_model::ModelError),
}

/// The trimmed hover.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Trim {
    pub root_roll_rad: f64,
    pub root_pitch_rad: f64,
    pub root_yaw_rad: f64,
    pub thrusts_n: [f64; 4],
    /// Norm of the residual wrench (N, N·m).
    pub residual: f64,
}

impl Trim {
    /// World pose of `root_link` with its origin at `position`.
    pub fn root_pose(&self, position: Vector3<f64>) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::from(position),
            UnitQuaternion::from_euler_angles(
                self.root_roll_rad,
                self.root_pitch_rad,
                self.root_yaw_rad,
            ),
        )
    }
}

/// Net wrench (force; torque about the CoM) of gravity and the given thrusts.
fn residual(
    robot: &Robot,
    jets: &[usize; 4],
    posture: &Posture,
    x: &SVector<f64, 6>,
    gravity: f64,
) -> SVector<f64, 6> {
    let root = Isometry3::from_parts(
        Translation3::identity(),
        UnitQuaternion::from_euler_angles(x[0], x[1], 0.0),
    );
    let poses = link_poses(robot, &root, posture);
    let mut mass = 0.0;
    let mut com = Vector3::zeros();
    for (l, p) in robot.links.iter().zip(&poses) {
        mass += l.inertial.mass_kg;
        com += p.transform_point(&l.inertial.com_m.into()).coords * l.inertial.mass_kg;
    }
    com /= mass;
    let mut force = Vector3::new(0.0, 0.0, -mass * gravity);
    let mut torque = Vector3::zeros();
    for (k, &j) in jets.iter().enumerate() {
        let pose = &poses[j];
        // Thrust acts along the jet frame's −z at its origin.
        let f = pose.rotation * Vector3::new(0.0, 0.0, -x[2 + k]);
        force += f;
        torque += (pose.translation.vector - com).cross(&f);
    }
    let mut r = SVector::<f64, 6>::zeros();
    r.fixed_rows_mut::<3>(0).copy_from(&force);
    r.fixed_rows_mut::<3>(3).copy_from(&torque);
    r
}

/// Solves the trim by Newton's method (finite-difference Jacobian), yaw fixed at 0.
pub fn solve_trim(robot: &Robot, posture: &Posture, gravity: f64) -> Result<Trim, TrimError> {
    if robot.jets.len() != 4 {
        return Err(TrimError::NoJets(robot.name.clone()));
    }
    let mut jets = [0usize; 4];
    for (k, name) in robot.jets.iter().enumerate() {
        jets[k] = robot.link_index(name)?;
    }
    let weight = robot.total_mass_kg() * gravity;
    let mut x = SVector::<f64, 6>::from_column_slice(&[
        0.0,
        0.0,
        weight / 4.0,
        weight / 4.0,
        weight / 4.0,
        weight / 4.0,
    ]);
    let mut r = residual(robot, &jets, posture, &x, gravity);
    let mut iterations = 0;
    while r.norm() > 1e-11 * weight && iterations < 50 {
        let mut jac = SMatrix::<f64, 6, 6>::zeros();
        for c in 0..6 {
            let h = if c < 2 { 1e-7 } else { 1e-5 };
            let mut xp = x;
            xp[c] += h;
            let mut xm = x;
            xm[c] -= h;
            let col = (residual(robot, &jets, posture, &xp, gravity)
                - residual(robot, &jets, posture, &xm, gravity))
                / (2.0 * h);
            jac.set_column(c, &col);
        }
        let Some(step) = jac.lu().solve(&(-r)) else {
            break;
        };
        // Damp large attitude steps so Newton stays in the basin of the upright solution.
        let scale = (0.3 / step.fixed_rows::<2>(0).amax()).min(1.0);
        x += step * scale;
        r = residual(robot, &jets, posture, &x, gravity);
        iterations += 1;
    }
    let res = r.norm();
    if !(res <= 1e-8 * weight) {
        return Err(TrimError::NoConvergence {
            residual: res,
            iterations,
        });
    }
    let thrusts_n = [x[2], x[3], x[4], x[5]];
    for (jet, &t) in thrusts_n.iter().enumerate() {
        if !(0.0..=250.0).contains(&t) {
            return Err(TrimError::ThrustOutOfRange { jet, thrust_n: t });
        }
    }
    Ok(Trim {
        root_roll_rad: x[0],
        root_pitch_rad: x[1],
        root_yaw_rad: 0.0,
        thrusts_n,
        residual: res,
    })
}
