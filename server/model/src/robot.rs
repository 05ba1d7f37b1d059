//! The robot description: a kinematic tree of links joined by revolute and fixed joints.
//! Massless links are named frames (jets, soles, sensors); every one stays addressable by name.

use std::collections::BTreeMap;
use std::path::PathBuf;

use nalgebra::{Isometry3, Unit, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::error::ModelError;
use crate::inertia::Inertial;

/// Shape of a visual.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Geometry {
    Box {
        size_m: Vector3<f64>,
    },
    Cylinder {
        radius_m: f64,
        length_m: f64,
    },
    Sphere {
        radius_m: f64,
    },
    /// Cylinder with hemispherical caps, axis along z, `length_m` between the cap centres.
    Capsule {
        radius_m: f64,
        length_m: f64,
    },
    /// Truncated cone along z from `radius_bottom_m` at z = −length/2 to `radius_top_m` at +length/2.
    Frustum {
        radius_bottom_m: f64,
        radius_top_m: f64,
        length_m: f64,
    },
    /// A triangle mesh file (STL, OBJ or DAE), scaled, with vertex stretches applied on top.
    Mesh {
        path: PathBuf,
        scale: Vector3<f64>,
        #[serde(default)]
        stretches: Vec<MeshStretch>,
    },
}

/// Moves every mesh vertex on the positive side of a cut plane by `displacement_m` (mesh frame,
/// after scaling): how an imported mesh shows a lengthened part.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MeshStretch {
    pub plane_point_m: Vector3<f64>,
    pub plane_normal: Vector3<f64>,
    pub displacement_m: Vector3<f64>,
}

/// A visual element of a link.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Visual {
    pub origin: Isometry3<f64>,
    pub geometry: Geometry,
    pub rgba: [f64; 4],
}

/// A rigid link (or, when massless, a named frame).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Link {
    pub name: String,
    pub inertial: Inertial,
    pub visuals: Vec<Visual>,
}

/// Joint type; the floating base is implicit at the root link.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JointKind {
    Revolute,
    Fixed,
}

/// Position, effort and velocity limits of a revolute joint.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct JointLimits {
    pub lower_rad: f64,
    pub upper_rad: f64,
    pub effort: f64,
    pub velocity: f64,
}

/// A joint from `parent` to `child` (link indices). `origin` places the child frame in the parent
/// frame at zero angle; a revolute joint then rotates the child about `axis` (child frame).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Joint {
    pub name: String,
    pub kind: JointKind,
    pub parent: usize,
    pub child: usize,
    pub origin: Isometry3<f64>,
    pub axis: Vector3<f64>,
    pub limits: Option<JointLimits>,
    pub damping: f64,
}

impl Joint {
    /// The joint's own rotation at angle `q` (rad): about `axis` for a revolute joint, none
    /// for a fixed one (which ignores `q`).
    pub fn motion(&self, q: f64) -> UnitQuaternion<f64> {
        match self.kind {
            JointKind::Revolute => {
                UnitQuaternion::from_axis_angle(&Unit::new_normalize(self.axis), q)
            }
            JointKind::Fixed => UnitQuaternion::identity(),
        }
    }

    /// The child frame in the parent frame at angle `q`: `origin` then [`Joint::motion`].
    pub fn transform(&self, q: f64) -> Isometry3<f64> {
        self.origin * self.motion(q)
    }
}

/// A joint as written in a description file: parent and child by link name.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JointSpec {
    pub name: String,
    pub kind: JointKind,
    pub parent: String,
    pub child: String,
    pub origin: Isometry3<f64>,
    pub axis: Vector3<f64>,
    pub limits: Option<JointLimits>,
    pub damping: f64,
}

/// A whole robot. Links are stored parents-first (`links[0]` is the root) and `joints[i]`
/// is ordered by its child, so one forward sweep over `joints` visits the tree top-down.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Robot {
    pub name: String,
    pub links: Vec<Link>,
    pub joints: Vec<Joint>,
    /// Jet frames, in the order used everywhere: l_arm, r_arm, chest_l, chest_r. Thrust acts along each frame's −z.
    pub jets: Vec<String>,
    /// Frame used as the MPC base (`chest` for iRonCub).
    pub base_frame: String,
    /// Sole frames (foot centres on the sole plane).
    pub soles: Vec<String>,
    /// Home posture by joint name (rad); joints not listed are at 0.
    pub home_posture: BTreeMap<String, f64>,
    /// Position-servo gains by joint name (the plant's PD servos and the MJCF actuators).
    pub servos: BTreeMap<String, ServoGains>,
}

/// Gains of a joint's position servo: torque = kp (q_cmd − q) − kv q̇.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ServoGains {
    pub kp_nm_per_rad: f64,
    pub kv_nms_per_rad: f64,
}

impl Robot {
    /// Builds a robot from unordered links and joints, sorting them parents-first and
    /// checking that they form a single tree.
    pub fn from_parts(
        name: &str,
        links: Vec<Link>,
        joints: Vec<JointSpec>,
    ) -> Result<Self, ModelError> {
        let tree_err = |message: String| ModelError::Tree {
            robot: name.to_string(),
            message,
        };
        let names: Vec<String> = links.iter().map(|l| l.name.clone()).collect();
        let mut index: BTreeMap<&str, usize> = BTreeMap::new();
        for (i, l) in names.iter().enumerate() {
            if index.insert(l.as_str(), i).is_some() {
                return Err(tree_err(format!("link '{l}' defined twice")));
            }
        }
        let mut parent_of: Vec<Option<usize>> = vec![None; links.len()];
        for (ji, j) in joints.iter().enumerate() {
            let p = *index.get(j.parent.as_str()).ok_or_else(|| {
                tree_err(format!(
                    "joint '{}' has unknown parent link '{}'",
                    j.name, j.parent
                ))
            })?;
            let c = *index.get(j.child.as_str()).ok_or_else(|| {
                tree_err(format!(
                    "joint '{}' has unknown child link '{}'",
                    j.name, j.child
                ))
            })?;
            if parent_of[c].is_some() {
                return Err(tree_err(format!(
                    "link '{}' has two parent joints",
                    j.child
                )));
            }
            parent_of[c] = Some(ji);
            if p == c {
                return Err(tree_err(format!(
                    "joint '{}' connects link '{}' to itself",
                    j.name, j.child
                )));
            }
        }
        let roots: Vec<usize> = (0..links.len())
            .filter(|&i| parent_of[i].is_none())
            .collect();
        if roots.len() != 1 {
            let names: Vec<&str> = roots.iter().map(|&i| names[i].as_str()).collect();
            return Err(tree_err(format!(
                "expected exactly one root link, found {names:?}"
            )));
        }
        // Breadth-first order from the root, children in declaration order.
        let mut order = vec![roots[0]];
        let mut k = 0;
        while k < order.len() {
            let link = order[k];
            for j in &joints {
                if index[j.parent.as_str()] == link {
                    order.push(index[j.child.as_str()]);
                }
            }
            k += 1;
        }
        if order.len() != links.len() {
            return Err(tree_err("the joints contain a cycle".into()));
        }
        let mut new_index = vec![0usize; links.len()];
        for (new, &old) in order.iter().enumerate() {
            new_index[old] = new;
        }
        let mut new_links: Vec<Option<Link>> = links.into_iter().map(Some).collect();
        let sorted_links: Vec<Link> = order
            .iter()
            .map(|&o| new_links[o].take().expect("each link once"))
            .collect();
        let mut sorted_joints: Vec<Joint> = Vec::with_capacity(joints.len());
        for &old in order.iter().skip(1) {
            let ji = parent_of[old].expect("non-root has a parent");
            let j = &joints[ji];
            let axis = if j.kind == JointKind::Revolute {
                let n = j.axis.norm();
                if !(n > 0.0) || !n.is_finite() {
                    return Err(tree_err(format!(
                        "joint '{}' has a zero or non-finite axis",
                        j.name
                    )));
                }
                j.axis / n
            } else {
                j.axis
            };
            sorted_joints.push(Joint {
                name: j.name.clone(),
                kind: j.kind,
                parent: new_index[index[j.parent.as_str()]],
                child: new_index[old],
                origin: j.origin,
                axis,
                limits: j.limits,
                damping: j.damping,
            });
        }
        Ok(Self {
            name: name.to_string(),
            links: sorted_links,
            joints: sorted_joints,
            jets: Vec::new(),
            base_frame: String::new(),
            soles: Vec::new(),
            home_posture: BTreeMap::new(),
            servos: BTreeMap::new(),
        })
    }

    /// Index of a link (or frame) by name.
    pub fn link_index(&self, name: &str) -> Result<usize, ModelError> {
        self.links
            .iter()
            .position(|l| l.name == name)
            .ok_or_else(|| ModelError::UnknownName {
                kind: "link",
                name: name.to_string(),
            })
    }

    /// Index of a joint by name.
    pub fn joint_index(&self, name: &str) -> Result<usize, ModelError> {
        self.joints
            .iter()
            .position(|j| j.name == name)
            .ok_or_else(|| ModelError::UnknownName {
                kind: "joint",
                name: name.to_string(),
            })
    }

    /// The joint whose child is `link` (None for the root).
    pub fn parent_joint(&self, link: usize) -> Option<&Joint> {
        if link == 0 {
            None
        } else {
            Some(&self.joints[link - 1])
        }
    }

    /// Revolute joints in tree order: the order of the configuration vector.
    pub fn revolute_joints(&self) -> impl Iterator<Item = &Joint> {
        self.joints.iter().filter(|j| j.kind == JointKind::Revolute)
    }

    /// Names of the revolute joints in configuration order.
    pub fn revolute_joint_names(&self) -> Vec<String> {
        self.revolute_joints().map(|j| j.name.clone()).collect()
    }

    /// Total mass (kg).
    pub fn total_mass_kg(&self) -> f64 {
        self.links.iter().map(|l| l.inertial.mass_kg).sum()
    }

    /// Home posture as a configuration vector in `revolute_joint_names` order.
    pub fn home_configuration(&self) -> Vec<f64> {
        self.revolute_joints()
            .map(|j| self.home_posture.get(&j.name).copied().unwrap_or(0.0))
            .collect()
    }
}
