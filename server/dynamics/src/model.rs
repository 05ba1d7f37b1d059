//! The immutable dynamics model: a floating base plus one body per revolute joint, built from a
//! `jc_model::Robot` with fixed joints merged into their moving parent, and the configuration
//! manifold (Pinocchio's free-flyer convention).
//!
//! Configuration `q` (length `nq = 7 + n`): base position in the world (3), base orientation as a
//! unit quaternion stored `(x, y, z, w)` (4), then the `n` joint angles in `joint_names` order.
//! Velocity `v` (length `nv = 6 + n`): base linear velocity (of the base origin) and base angular
//! velocity, both expressed in the base (local) frame, then the `n` joint rates. Hence
//! ṗ = R·v[0..3] and Ṙ = R·[v[3..6]]×. Generalised forces use the same layout: `tau[0..6]` is the
//! wrench applied to the base at its origin in base axes `[force; torque]`, `tau[6 + k]` the torque of joint k.

use nalgebra::{DVector, Isometry3, UnitQuaternion, Vector3};

use jc_model::{Inertial, JointKind, JointLimits, Robot};

use crate::error::DynamicsError;
use crate::spatial::{Se3, exp6};

/// Index of the first joint angle in `q`.
pub const JOINT_Q_OFFSET: usize = 7;
/// Index of the first joint rate in `v`.
pub const JOINT_V_OFFSET: usize = 6;

/// A named frame rigidly attached to a body (every link of the description is one).
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    pub name: String,
    /// Body index (0 = floating base).
    pub body: usize,
    /// Frame pose in the body frame.
    pub placement: Se3,
}

/// The dynamics model. Body 0 is the floating base (the root link and everything fixed to it);
/// body `k + 1` is moved by revolute joint `k`, whose angle is `q[7 + k]` and rate `v[6 + k]`.
#[derive(Debug, Clone)]
pub struct Model {
    /// Name of the robot it was built from.
    pub robot_name: String,
    /// Number of revolute joints `n`.
    pub n_joints: usize,
    /// Configuration size `7 + n`.
    pub nq: usize,
    /// Velocity size `6 + n`.
    pub nv: usize,
    /// Link name of each body (the link whose frame is the body frame).
    pub body_names: Vec<String>,
    /// Parent body of each body (`parent[0] = 0`, unused); always `parent[i] < i`.
    pub parent: Vec<usize>,
    /// Joint frame of body `i` in its parent body frame at zero angle (identity for body 0).
    pub joint_placement: Vec<Se3>,
    /// Unit rotation axis of body `i`'s joint in body `i`'s frame (unused for body 0).
    pub joint_axis: Vec<Vector3<f64>>,
    /// Mass properties of each body (fixed links merged exactly), body frame.
    pub body_inertia: Vec<Inertial>,
    /// Revolute joint names in configuration order.
    pub joint_names: Vec<String>,
    /// Joint limits (None for continuous joints), configuration order.
    pub joint_limits: Vec<Option<JointLimits>>,
    /// Viscous joint damping (N·m·s/rad) from the description; the algorithms do not apply it.
    pub joint_damping: Vec<f64>,
    /// One frame per link of the description, in the description's link order (so a frame index
    /// equals the `Robot::link_index` of the same name).
    pub frames: Vec<Frame>,
    /// Gravity acceleration in the world (m/s²), z up.
    pub gravity: Vector3<f64>,
    /// Total mass (kg).
    pub total_mass_kg: f64,
}

impl Model {
    /// Builds the model of a robot: bodies are the root and the child of every revolute joint,
    /// fixed-joint children are merged into their moving parent.
    pub fn from_robot(robot: &Robot) -> Result<Self, DynamicsError> {
        let n_links = robot.links.len();
        // Body and placement within that body of every link.
        let mut link_body = vec![0usize; n_links];
        let mut link_place = vec![Se3::identity(); n_links];
        let mut body_names = vec![robot.links[0].name.clone()];
        let mut parent = vec![0usize];
        let mut joint_placement = vec![Se3::identity()];
        let mut joint_axis = vec![Vector3::zeros()];
        let mut joint_names = Vec::new();
        let mut joint_limits = Vec::new();
        let mut joint_damping = Vec::new();
        for joint in &robot.joints {
            let (p, c) = (joint.parent, joint.child);
            let origin = Se3::from_isometry(&joint.origin);
            match joint.kind {
                JointKind::Fixed => {
                    link_body[c] = link_body[p];
                    link_place[c] = link_place[p].compose(&origin);
                }
                JointKind::Revolute => {
                    let body = parent.len();
                    parent.push(link_body[p]);
                    joint_placement.push(link_place[p].compose(&origin));
                    let n = joint.axis.norm();
                    if !(n > 0.0 && n.is_finite()) {
                        return Err(DynamicsError::Body {
                            robot: robot.name.clone(),
                            body: robot.links[c].name.clone(),
                            message: format!(
                                "joint '{}' has a zero or non-finite axis",
                                joint.name
                            ),
                        });
                    }
                    joint_axis.push(joint.axis / n);
                    body_names.push(robot.links[c].name.clone());
                    joint_names.push(joint.name.clone());
                    joint_limits.push(joint.limits);
                    joint_damping.push(joint.damping);
                    link_body[c] = body;
                    link_place[c] = Se3::identity();
                }
            }
        }
        let n_bodies = parent.len();
        let mut body_inertia = vec![Inertial::zero(); n_bodies];
        for (l, link) in robot.links.iter().enumerate() {
            if link.inertial.mass_kg > 0.0 {
                let placed = link.inertial.transformed(&link_place[l].to_isometry());
                body_inertia[link_body[l]] = body_inertia[link_body[l]].combined(&placed);
            }
        }
        for (b, inertial) in body_inertia.iter().enumerate() {
            let bad = |message: String| DynamicsError::Body {
                robot: robot.name.clone(),
                body: body_names[b].clone(),
                message,
            };
            let finite = inertial.mass_kg.is_finite()
                && inertial.com_m.iter().all(|x| x.is_finite())
                && inertial.inertia_kgm2.iter().all(|x| x.is_finite());
            if !finite {
                return Err(bad("non-finite mass properties".into()));
            }
            if inertial.mass_kg <= 0.0 {
                return Err(bad(format!(
                    "mass {} kg after merging fixed links: every moving body needs a positive mass",
                    inertial.mass_kg
                )));
            }
            let eig = inertial.inertia_kgm2.symmetric_eigenvalues();
            if eig.iter().any(|&e| e < -1e-12 * eig.amax().max(1.0)) {
                return Err(bad(format!(
                    "inertia tensor is not positive semi-definite (eigenvalues {eig:?})"
                )));
            }
        }
        let frames = robot
            .links
            .iter()
            .enumerate()
            .map(|(l, link)| Frame {
                name: link.name.clone(),
                body: link_body[l],
                placement: link_place[l],
            })
            .collect();
        let n = joint_names.len();
        Ok(Self {
            robot_name: robot.name.clone(),
            n_joints: n,
            nq: JOINT_Q_OFFSET + n,
            nv: JOINT_V_OFFSET + n,
            total_mass_kg: body_inertia.iter().map(|b| b.mass_kg).sum(),
            body_names,
            parent,
            joint_placement,
            joint_axis,
            body_inertia,
            joint_names,
            joint_limits,
            joint_damping,
            frames,
            gravity: Vector3::new(0.0, 0.0, -9.81),
        })
    }

    /// Number of bodies (`n + 1`).
    pub fn n_bodies(&self) -> usize {
        self.parent.len()
    }

    /// Index of a frame (= link of the description) by name.
    pub fn frame_index(&self, name: &str) -> Result<usize, DynamicsError> {
        self.frames
            .iter()
            .position(|f| f.name == name)
            .ok_or_else(|| DynamicsError::UnknownName {
                kind: "frame",
                name: name.to_string(),
            })
    }

    /// Index (0-based, configuration order) of a revolute joint by name; its angle is
    /// `q[7 + k]` and its rate `v[6 + k]`.
    pub fn joint_index(&self, name: &str) -> Result<usize, DynamicsError> {
        self.joint_names
            .iter()
            .position(|j| j == name)
            .ok_or_else(|| DynamicsError::UnknownName {
                kind: "revolute joint",
                name: name.to_string(),
            })
    }

    /// The neutral configuration: base at the origin, identity orientation, joints at zero.
    pub fn neutral_configuration(&self) -> DVector<f64> {
        let mut q = DVector::zeros(self.nq);
        q[6] = 1.0;
        q
    }

    /// A configuration from a base pose (world) and joint angles in configuration order.
    pub fn configuration(
        &self,
        base: &Isometry3<f64>,
        joints: &[f64],
    ) -> Result<DVector<f64>, DynamicsError> {
        check_len("joint angles", self.n_joints, joints.len())?;
        let mut q = DVector::zeros(self.nq);
        set_base_pose(q.as_mut_slice(), base);
        q.as_mut_slice()[JOINT_Q_OFFSET..].copy_from_slice(joints);
        Ok(q)
    }

    /// `q ⊕ v·dt`: base by the SE(3) exponential of the body twist (as Pinocchio's free flyer),
    /// joints by `q + v dt`. Writes `q_out`; the quaternion comes out normalised.
    pub fn integrate(
        &self,
        q: &[f64],
        v: &[f64],
        dt_s: f64,
        q_out: &mut [f64],
    ) -> Result<(), DynamicsError> {
        check_len("q", self.nq, q.len())?;
        check_len("q_out", self.nq, q_out.len())?;
        q_out.copy_from_slice(q);
        self.integrate_in_place(q_out, v, dt_s)
    }

    /// `q ← q ⊕ v·dt` (see `integrate`).
    pub fn integrate_in_place(
        &self,
        q: &mut [f64],
        v: &[f64],
        dt_s: f64,
    ) -> Result<(), DynamicsError> {
        check_len("q", self.nq, q.len())?;
        check_len("v", self.nv, v.len())?;
        let rot = base_quaternion(q)?;
        let lin = Vector3::new(v[0], v[1], v[2]) * dt_s;
        let ang = Vector3::new(v[3], v[4], v[5]) * dt_s;
        let (dr, dp) = exp6(&lin, &ang);
        let p = Vector3::new(q[0], q[1], q[2]) + rot * dp;
        let r = rot * dr;
        let c = r.coords;
        q[..7].copy_from_slice(&[p.x, p.y, p.z, c.x, c.y, c.z, c.w]);
        for k in 0..self.n_joints {
            q[JOINT_Q_OFFSET + k] += v[JOINT_V_OFFSET + k] * dt_s;
        }
        Ok(())
    }
}

/// Base pose stored in `q` (quaternion normalised).
pub fn base_pose(q: &[f64]) -> Result<Isometry3<f64>, DynamicsError> {
    check_len("q (base part)", 7, q.len().min(7))?;
    let rot = base_quaternion(q)?;
    Ok(Isometry3::from_parts(
        nalgebra::Translation3::new(q[0], q[1], q[2]),
        rot,
    ))
}

/// Writes a base pose into `q[0..7]` (position, quaternion x y z w).
pub fn set_base_pose(q: &mut [f64], pose: &Isometry3<f64>) {
    let t = pose.translation.vector;
    let c = pose.rotation.coords;
    q[..7].copy_from_slice(&[t.x, t.y, t.z, c.x, c.y, c.z, c.w]);
}

/// The normalised base quaternion of `q`, or an error when it is zero or not finite.
pub(crate) fn base_quaternion(q: &[f64]) -> Result<UnitQuaternion<f64>, DynamicsError> {
    let (x, y, z, w) = (q[3], q[4], q[5], q[6]);
    let n2 = x * x + y * y + z * z + w * w;
    if !(n2 > 1e-300 && n2.is_finite()) {
        return Err(DynamicsError::Quaternion { x, y, z, w });
    }
    Ok(UnitQuaternion::new_unchecked(
        nalgebra::Quaternion::new(w, x, y, z) / n2.sqrt(),
    ))
}

/// Length check shared by every algorithm.
#[inline]
pub(crate) fn check_len(
    what: &'static str,
    expected: usize,
    got: usize,
) -> Result<(), DynamicsError> {
    if expected == got {
        Ok(())
    } else {
        Err(DynamicsError::Length {
            what,
            expected,
            got,
        })
    }
}
