//! The project's own robot description format (TOML): serde types, loader with field-naming
//! validation, writer, and the converter from any `Robot`.
//!
//! Layout: top-level `name`, `base_frame`, `jets`, `soles`; `[[links]]` with `mass_kg`, `com_m`,
//! `inertia_kgm2 = [ixx, iyy, izz, ixy, ixz, iyz]` (about the CoM, link axes) and
//! `[[links.visuals]]`; `[[joints]]` with `type`, `parent`, `child`, `xyz_m`, `rpy_rad` (URDF
//! convention), `axis`, limits, `damping`, and for revolute joints the optional `home_deg`
//! and servo gains `kp_nm_per_rad`/`kv_nms_per_rad`. Massless links are frames.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use nalgebra::{Matrix3, SymmetricEigen, Vector3};
use serde::{Deserialize, Serialize};

use crate::error::ModelError;
use crate::inertia::Inertial;
use crate::robot::{
    Geometry, JointKind, JointLimits, JointSpec, Link, MeshStretch, Robot, ServoGains, Visual,
};
use crate::spatial::{pose, rpy_from_rotation};

/// Default visual colour (light grey).
pub const DEFAULT_RGBA: [f64; 4] = [0.7, 0.7, 0.72, 1.0];

/// A whole description file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Description {
    pub name: String,
    /// Frame used as the MPC base.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub base_frame: String,
    /// Jet frames in the order l_arm, r_arm, chest_l, chest_r; thrust along each frame's −z.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub jets: Vec<String>,
    /// Sole frames (foot centres on the sole plane).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub soles: Vec<String>,
    pub links: Vec<LinkDesc>,
    #[serde(default)]
    pub joints: Vec<JointDesc>,
}

/// A link; without mass it is a named frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkDesc {
    pub name: String,
    #[serde(default, skip_serializing_if = "is_zero")]
    pub mass_kg: f64,
    #[serde(default, skip_serializing_if = "all_zero")]
    pub com_m: [f64; 3],
    /// `[ixx, iyy, izz, ixy, ixz, iyz]` about the CoM in link axes (kg·m²).
    #[serde(default, skip_serializing_if = "all_zero")]
    pub inertia_kgm2: [f64; 6],
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub visuals: Vec<VisualDesc>,
}

/// Shape of a visual.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Shape {
    Box,
    Cylinder,
    Sphere,
    Capsule,
    Frustum,
    Mesh,
}

/// A visual: pose in the link frame, colour, and the fields its shape needs (`box`: `size_m`;
/// `cylinder`/`capsule`: `radius_m`, `length_m`; `sphere`: `radius_m`; `frustum`:
/// `radius_bottom_m`, `radius_top_m`, `length_m`; `mesh`: `path` (relative to the file), `scale`,
/// `stretches`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VisualDesc {
    pub shape: Shape,
    #[serde(default, skip_serializing_if = "all_zero")]
    pub xyz_m: [f64; 3],
    #[serde(default, skip_serializing_if = "all_zero")]
    pub rpy_rad: [f64; 3],
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rgba: Option<[f64; 4]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub size_m: Option<[f64; 3]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius_m: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius_bottom_m: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius_top_m: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub length_m: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub path: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scale: Option<[f64; 3]>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub stretches: Vec<StretchDesc>,
}

/// A mesh vertex stretch (see `MeshStretch`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StretchDesc {
    pub plane_point_m: [f64; 3],
    pub plane_normal: [f64; 3],
    pub displacement_m: [f64; 3],
}

/// A joint. Revolute joints without limits are continuous.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointDesc {
    pub name: String,
    #[serde(rename = "type")]
    pub kind: JointKind,
    pub parent: String,
    pub child: String,
    #[serde(default, skip_serializing_if = "all_zero")]
    pub xyz_m: [f64; 3],
    #[serde(default, skip_serializing_if = "all_zero")]
    pub rpy_rad: [f64; 3],
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub axis: Option<[f64; 3]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lower_rad: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub upper_rad: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub effort: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub velocity: Option<f64>,
    #[serde(default, skip_serializing_if = "is_zero")]
    pub damping: f64,
    /// Home posture angle (degrees).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub home_deg: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kp_nm_per_rad: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kv_nms_per_rad: Option<f64>,
}

fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

fn all_zero<const N: usize>(x: &[f64; N]) -> bool {
    x.iter().all(|v| *v == 0.0)
}

/// Rounds to `decimals` places, removing float noise from round trips (e.g. rpy → quaternion → rpy).
fn snap(x: f64, decimals: i32) -> f64 {
    let k = 10f64.powi(decimals);
    let y = x * k;
    // `+ 0.0` turns −0.0 into 0.0 so files do not show signed zeros.
    if y.abs() < 4.0e15 {
        y.round() / k + 0.0
    } else {
        x
    }
}

/// Parses description text; `source` names the file in errors.
pub fn parse(text: &str, source: &Path) -> Result<Description, ModelError> {
    toml::from_str(text).map_err(|e| ModelError::Description {
        path: source.to_path_buf(),
        message: e.to_string(),
    })
}

/// Reads and validates a description file into a robot; mesh paths resolve against its folder.
pub fn load(path: &Path) -> Result<Robot, ModelError> {
    let text = std::fs::read_to_string(path).map_err(|source| ModelError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse(&text, path)?.to_robot(path)
}

/// Parses and validates description text into a robot (`source` names it and anchors mesh paths).
pub fn parse_robot(text: &str, source: &Path) -> Result<Robot, ModelError> {
    parse(text, source)?.to_robot(source)
}

/// Serialises a description as TOML, after `header` (written as `#` comment lines).
pub fn to_toml_string(desc: &Description, header: &str) -> Result<String, ModelError> {
    let body = toml::to_string(desc).map_err(|e| ModelError::Write {
        path: PathBuf::from(format!("<description {}>", desc.name)),
        message: e.to_string(),
    })?;
    let mut out = String::new();
    for line in header.lines() {
        out.push_str(if line.is_empty() { "#" } else { "# " });
        out.push_str(line);
        out.push('\n');
    }
    if !header.is_empty() {
        out.push('\n');
    }
    out.push_str(&body);
    Ok(out)
}

/// Writes a description file (TOML with a comment header).
pub fn write(desc: &Description, path: &Path, header: &str) -> Result<(), ModelError> {
    let text = to_toml_string(desc, header)?;
    std::fs::write(path, text).map_err(|e| ModelError::Write {
        path: path.to_path_buf(),
        message: e.to_string(),
    })
}

/// The description of any robot: links, joints, frames, home posture (degrees) and servo gains.
/// Poses are written as URDF xyz/rpy with round-trip noise below 1e-12 removed.
pub fn from_robot(robot: &Robot) -> Description {
    let links = robot.links.iter().map(link_desc).collect();
    let joints = robot
        .joints
        .iter()
        .map(|j| {
            let revolute = j.kind == JointKind::Revolute;
            let servo = if revolute {
                robot.servos.get(&j.name)
            } else {
                None
            };
            let home = if revolute {
                robot.home_posture.get(&j.name)
            } else {
                None
            };
            JointDesc {
                name: j.name.clone(),
                kind: j.kind,
                parent: robot.links[j.parent].name.clone(),
                child: robot.links[j.child].name.clone(),
                xyz_m: j.origin.translation.vector.map(|x| snap(x, 12)).into(),
                rpy_rad: rpy_from_rotation(&j.origin.rotation).map(|x| snap(x, 13)),
                axis: revolute.then(|| j.axis.map(|x| snap(x, 15)).into()),
                lower_rad: j.limits.map(|l| l.lower_rad),
                upper_rad: j.limits.map(|l| l.upper_rad),
                effort: j.limits.map(|l| l.effort),
                velocity: j.limits.map(|l| l.velocity),
                damping: j.damping,
                home_deg: home.map(|q| snap(q.to_degrees(), 9)),
                kp_nm_per_rad: servo.map(|s| s.kp_nm_per_rad),
                kv_nms_per_rad: servo.map(|s| s.kv_nms_per_rad),
            }
        })
        .collect();
    Description {
        name: robot.name.clone(),
        base_frame: robot.base_frame.clone(),
        jets: robot.jets.clone(),
        soles: robot.soles.clone(),
        links,
        joints,
    }
}

fn link_desc(link: &Link) -> LinkDesc {
    let i = &link.inertial.inertia_kgm2;
    LinkDesc {
        name: link.name.clone(),
        mass_kg: link.inertial.mass_kg,
        com_m: link.inertial.com_m.into(),
        inertia_kgm2: [
            i[(0, 0)],
            i[(1, 1)],
            i[(2, 2)],
            i[(0, 1)],
            i[(0, 2)],
            i[(1, 2)],
        ],
        visuals: link.visuals.iter().map(visual_desc).collect(),
    }
}

fn visual_desc(v: &Visual) -> VisualDesc {
    let mut d = VisualDesc {
        shape: Shape::Box,
        xyz_m: v.origin.translation.vector.map(|x| snap(x, 12)).into(),
        rpy_rad: rpy_from_rotation(&v.origin.rotation).map(|x| snap(x, 13)),
        rgba: (v.rgba != DEFAULT_RGBA).then_some(v.rgba),
        size_m: None,
        radius_m: None,
        radius_bottom_m: None,
        radius_top_m: None,
        length_m: None,
        path: None,
        scale: None,
        stretches: Vec::new(),
    };
    match &v.geometry {
        Geometry::Box { size_m } => d.size_m = Some((*size_m).into()),
        Geometry::Cylinder { radius_m, length_m } => {
            d.shape = Shape::Cylinder;
            (d.radius_m, d.length_m) = (Some(*radius_m), Some(*length_m));
        }
        Geometry::Sphere { radius_m } => {
            d.shape = Shape::Sphere;
            d.radius_m = Some(*radius_m);
        }
        Geometry::Capsule { radius_m, length_m } => {
            d.shape = Shape::Capsule;
            (d.radius_m, d.length_m) = (Some(*radius_m), Some(*length_m));
        }
        Geometry::Frustum {
            radius_bottom_m,
            radius_top_m,
            length_m,
        } => {
            d.shape = Shape::Frustum;
            d.radius_bottom_m = Some(*radius_bottom_m);
            d.radius_top_m = Some(*radius_top_m);
            d.length_m = Some(*length_m);
        }
        Geometry::Mesh {
            path,
            scale,
            stretches,
        } => {
            d.shape = Shape::Mesh;
            d.path = Some(path.to_string_lossy().into_owned());
            d.scale = Some((*scale).into());
            d.stretches = stretches
                .iter()
                .map(|s| StretchDesc {
                    plane_point_m: s.plane_point_m.into(),
                    plane_normal: s.plane_normal.into(),
                    displacement_m: s.displacement_m.into(),
                })
                .collect();
        }
    }
    d
}

/// Collects validation errors with the path of the field at fault.
struct Check<'a> {
    source: &'a Path,
}

impl Check<'_> {
    fn fail(&self, field: &str, message: impl std::fmt::Display) -> ModelError {
        ModelError::Description {
            path: self.source.to_path_buf(),
            message: format!("{field}: {message}"),
        }
    }

    fn finite(&self, field: &str, values: &[f64]) -> Result<(), ModelError> {
        match values.iter().find(|v| !v.is_finite()) {
            Some(v) => Err(self.fail(field, format!("{v} is not a finite number"))),
            None => Ok(()),
        }
    }

    fn non_negative(&self, field: &str, v: f64) -> Result<(), ModelError> {
        if v.is_finite() && v >= 0.0 {
            Ok(())
        } else {
            Err(self.fail(field, format!("{v} must be finite and >= 0")))
        }
    }

    fn positive(&self, field: &str, v: f64) -> Result<(), ModelError> {
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err(self.fail(field, format!("{v} must be finite and > 0")))
        }
    }

    fn required<T: Copy>(&self, field: &str, v: Option<T>) -> Result<T, ModelError> {
        v.ok_or_else(|| self.fail(field, "missing (required by this shape or joint type)"))
    }

    fn absent<T>(&self, field: &str, v: &Option<T>, why: &str) -> Result<(), ModelError> {
        match v {
            Some(_) => Err(self.fail(field, format!("not allowed {why}"))),
            None => Ok(()),
        }
    }
}

impl Description {
    /// Validates the description and builds the robot; `source` names the file in errors and
    /// anchors relative mesh paths.
    pub fn to_robot(&self, source: &Path) -> Result<Robot, ModelError> {
        let c = Check { source };
        let base_dir = source.parent().unwrap_or(Path::new("."));
        if self.name.trim().is_empty() {
            return Err(c.fail("name", "must not be empty"));
        }
        let mut links = Vec::with_capacity(self.links.len());
        for (k, l) in self.links.iter().enumerate() {
            links.push(self.link(&c, k, l, base_dir)?);
        }
        let mut specs = Vec::with_capacity(self.joints.len());
        let mut home = BTreeMap::new();
        let mut servos = BTreeMap::new();
        for (k, j) in self.joints.iter().enumerate() {
            let f = |field: &str| format!("joints[{k}] ({}).{field}", j.name);
            if j.name.trim().is_empty() {
                return Err(c.fail(&format!("joints[{k}].name"), "must not be empty"));
            }
            if self.joints[..k].iter().any(|o| o.name == j.name) {
                return Err(c.fail(&f("name"), "joint defined twice"));
            }
            c.finite(&f("xyz_m"), &j.xyz_m)?;
            c.finite(&f("rpy_rad"), &j.rpy_rad)?;
            c.non_negative(&f("damping"), j.damping)?;
            let revolute = j.kind == JointKind::Revolute;
            let (axis, limits) = if revolute {
                let axis = Vector3::from(c.required(&f("axis"), j.axis)?);
                c.finite(&f("axis"), axis.as_slice())?;
                if axis.norm() < 1e-9 {
                    return Err(c.fail(&f("axis"), "must not be zero"));
                }
                let given = [j.lower_rad, j.upper_rad, j.effort, j.velocity];
                let limits = if given.iter().all(Option::is_none) {
                    None
                } else {
                    let lower = c.required(&f("lower_rad"), j.lower_rad)?;
                    let upper = c.required(&f("upper_rad"), j.upper_rad)?;
                    let effort = c.required(&f("effort"), j.effort)?;
                    let velocity = c.required(&f("velocity"), j.velocity)?;
                    c.finite(&f("lower_rad"), &[lower, upper])?;
                    if lower > upper {
                        return Err(c.fail(
                            &f("lower_rad"),
                            format!("{lower} is above upper_rad {upper}"),
                        ));
                    }
                    c.positive(&f("effort"), effort)?;
                    c.positive(&f("velocity"), velocity)?;
                    Some(JointLimits {
                        lower_rad: lower,
                        upper_rad: upper,
                        effort,
                        velocity,
                    })
                };
                if let Some(deg) = j.home_deg {
                    c.finite(&f("home_deg"), &[deg])?;
                    let q = deg.to_radians();
                    if let Some(l) = limits {
                        // 1e-9 rad of slack for the degree round trip.
                        if q < l.lower_rad - 1e-9 || q > l.upper_rad + 1e-9 {
                            return Err(c.fail(
                                &f("home_deg"),
                                format!(
                                    "{deg} deg is outside the limits [{}, {}] deg",
                                    l.lower_rad.to_degrees(),
                                    l.upper_rad.to_degrees()
                                ),
                            ));
                        }
                    }
                    home.insert(j.name.clone(), q);
                }
                match (j.kp_nm_per_rad, j.kv_nms_per_rad) {
                    (None, None) => {}
                    (kp, kv) => {
                        let kp = c.required(&f("kp_nm_per_rad"), kp)?;
                        let kv = c.required(&f("kv_nms_per_rad"), kv)?;
                        c.non_negative(&f("kp_nm_per_rad"), kp)?;
                        c.non_negative(&f("kv_nms_per_rad"), kv)?;
                        servos.insert(
                            j.name.clone(),
                            ServoGains {
                                kp_nm_per_rad: kp,
                                kv_nms_per_rad: kv,
                            },
                        );
                    }
                }
                (axis, limits)
            } else {
                let why = "on a fixed joint";
                c.absent(&f("axis"), &j.axis, why)?;
                for (field, v) in [
                    ("lower_rad", j.lower_rad),
                    ("upper_rad", j.upper_rad),
                    ("effort", j.effort),
                    ("velocity", j.velocity),
                    ("home_deg", j.home_deg),
                    ("kp_nm_per_rad", j.kp_nm_per_rad),
                    ("kv_nms_per_rad", j.kv_nms_per_rad),
                ] {
                    c.absent(&f(field), &v, why)?;
                }
                (Vector3::x(), None)
            };
            specs.push(JointSpec {
                name: j.name.clone(),
                kind: j.kind,
                parent: j.parent.clone(),
                child: j.child.clone(),
                origin: pose(j.xyz_m, j.rpy_rad),
                axis,
                limits,
                damping: j.damping,
            });
        }
        let mut robot =
            Robot::from_parts(&self.name, links, specs).map_err(|e| c.fail("joints", e))?;
        let frame = |field: String, name: &str| {
            robot
                .link_index(name)
                .map(|_| ())
                .map_err(|_| c.fail(&field, format!("'{name}' is not a link of the description")))
        };
        for (k, n) in self.jets.iter().enumerate() {
            frame(format!("jets[{k}]"), n)?;
        }
        for (k, n) in self.soles.iter().enumerate() {
            frame(format!("soles[{k}]"), n)?;
        }
        if !self.base_frame.is_empty() {
            frame("base_frame".into(), &self.base_frame)?;
        }
        robot.jets = self.jets.clone();
        robot.soles = self.soles.clone();
        robot.base_frame = self.base_frame.clone();
        robot.home_posture = home;
        robot.servos = servos;
        Ok(robot)
    }

    fn link(&self, c: &Check, k: usize, l: &LinkDesc, base_dir: &Path) -> Result<Link, ModelError> {
        let f = |field: &str| format!("links[{k}] ({}).{field}", l.name);
        if l.name.trim().is_empty() {
            return Err(c.fail(&format!("links[{k}].name"), "must not be empty"));
        }
        c.non_negative(&f("mass_kg"), l.mass_kg)?;
        c.finite(&f("com_m"), &l.com_m)?;
        c.finite(&f("inertia_kgm2"), &l.inertia_kgm2)?;
        let [ixx, iyy, izz, ixy, ixz, iyz] = l.inertia_kgm2;
        let tensor = Matrix3::new(ixx, ixy, ixz, ixy, iyy, iyz, ixz, iyz, izz);
        let eig = SymmetricEigen::new(tensor).eigenvalues;
        let scale = tensor.abs().max().max(1e-30);
        // A physical tensor is positive semi-definite with principal moments obeying the
        // triangle inequality; 1e-9 relative slack absorbs rounding of written values.
        if eig.min() < -1e-9 * scale {
            return Err(c.fail(
                &f("inertia_kgm2"),
                format!("not positive semi-definite (principal moments {eig:?})"),
            ));
        }
        let (a, b, cc) = (eig[0], eig[1], eig[2]);
        if a + b < cc - 1e-9 * scale || a + cc < b - 1e-9 * scale || b + cc < a - 1e-9 * scale {
            return Err(c.fail(
                &f("inertia_kgm2"),
                format!("principal moments {eig:?} violate the triangle inequality"),
            ));
        }
        let mut visuals = Vec::with_capacity(l.visuals.len());
        for (vk, v) in l.visuals.iter().enumerate() {
            let fv = |field: &str| format!("links[{k}] ({}).visuals[{vk}].{field}", l.name);
            visuals.push(visual(c, v, &fv, base_dir)?);
        }
        Ok(Link {
            name: l.name.clone(),
            inertial: Inertial {
                mass_kg: l.mass_kg,
                com_m: Vector3::from(l.com_m),
                inertia_kgm2: tensor,
            },
            visuals,
        })
    }
}

fn visual(
    c: &Check,
    v: &VisualDesc,
    f: &dyn Fn(&str) -> String,
    base_dir: &Path,
) -> Result<Visual, ModelError> {
    c.finite(&f("xyz_m"), &v.xyz_m)?;
    c.finite(&f("rpy_rad"), &v.rpy_rad)?;
    let rgba = v.rgba.unwrap_or(DEFAULT_RGBA);
    if rgba.iter().any(|x| !(0.0..=1.0).contains(x)) {
        return Err(c.fail(&f("rgba"), format!("{rgba:?} must lie in [0, 1]")));
    }
    // Fields that belong to other shapes are rejected so that typos do not pass silently.
    let used: &[&str] = match v.shape {
        Shape::Box => &["size_m"],
        Shape::Cylinder | Shape::Capsule => &["radius_m", "length_m"],
        Shape::Sphere => &["radius_m"],
        Shape::Frustum => &["radius_bottom_m", "radius_top_m", "length_m"],
        Shape::Mesh => &["path", "scale", "stretches"],
    };
    let present = [
        ("size_m", v.size_m.is_some()),
        ("radius_m", v.radius_m.is_some()),
        ("radius_bottom_m", v.radius_bottom_m.is_some()),
        ("radius_top_m", v.radius_top_m.is_some()),
        ("length_m", v.length_m.is_some()),
        ("path", v.path.is_some()),
        ("scale", v.scale.is_some()),
        ("stretches", !v.stretches.is_empty()),
    ];
    if let Some((field, _)) = present.iter().find(|(n, p)| *p && !used.contains(n)) {
        return Err(c.fail(&f(field), format!("not used by shape {:?}", v.shape)));
    }
    let geometry = match v.shape {
        Shape::Box => {
            let s = c.required(&f("size_m"), v.size_m)?;
            for x in s {
                c.positive(&f("size_m"), x)?;
            }
            Geometry::Box { size_m: s.into() }
        }
        Shape::Cylinder | Shape::Capsule => {
            let r = c.required(&f("radius_m"), v.radius_m)?;
            let len = c.required(&f("length_m"), v.length_m)?;
            c.positive(&f("radius_m"), r)?;
            if v.shape == Shape::Cylinder {
                c.positive(&f("length_m"), len)?;
                Geometry::Cylinder {
                    radius_m: r,
                    length_m: len,
                }
            } else {
                c.non_negative(&f("length_m"), len)?;
                Geometry::Capsule {
                    radius_m: r,
                    length_m: len,
                }
            }
        }
        Shape::Sphere => {
            let r = c.required(&f("radius_m"), v.radius_m)?;
            c.positive(&f("radius_m"), r)?;
            Geometry::Sphere { radius_m: r }
        }
        Shape::Frustum => {
            let rb = c.required(&f("radius_bottom_m"), v.radius_bottom_m)?;
            let rt = c.required(&f("radius_top_m"), v.radius_top_m)?;
            let len = c.required(&f("length_m"), v.length_m)?;
            c.non_negative(&f("radius_bottom_m"), rb)?;
            c.non_negative(&f("radius_top_m"), rt)?;
            c.positive(&f("length_m"), len)?;
            if rb == 0.0 && rt == 0.0 {
                return Err(c.fail(&f("radius_bottom_m"), "both radii are zero"));
            }
            Geometry::Frustum {
                radius_bottom_m: rb,
                radius_top_m: rt,
                length_m: len,
            }
        }
        Shape::Mesh => {
            let path = v
                .path
                .as_ref()
                .ok_or_else(|| c.fail(&f("path"), "missing (required by shape mesh)"))?;
            let scale = v.scale.unwrap_or([1.0; 3]);
            if scale.iter().any(|s| !s.is_finite() || *s == 0.0) {
                return Err(c.fail(
                    &f("scale"),
                    format!("{scale:?} must be finite and non-zero"),
                ));
            }
            let mut stretches = Vec::with_capacity(v.stretches.len());
            for (sk, s) in v.stretches.iter().enumerate() {
                let field = f(&format!("stretches[{sk}]"));
                c.finite(&field, &s.plane_point_m)?;
                c.finite(&field, &s.plane_normal)?;
                c.finite(&field, &s.displacement_m)?;
                stretches.push(MeshStretch {
                    plane_point_m: s.plane_point_m.into(),
                    plane_normal: s.plane_normal.into(),
                    displacement_m: s.displacement_m.into(),
                });
            }
            let p = PathBuf::from(path);
            Geometry::Mesh {
                path: if p.is_absolute() { p } else { base_dir.join(p) },
                scale: scale.into(),
                stretches,
            }
        }
    };
    Ok(Visual {
        origin: pose(v.xyz_m, v.rpy_rad),
        geometry,
        rgba,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const SMALL: &str = r#"
name = "two-link"
jets = ["tip"]

[[links]]
name = "base"
mass_kg = 1.0
com_m = [0.0, 0.0, 0.1]
inertia_kgm2 = [0.01, 0.01, 0.005, 0.0, 0.0, 0.0]

[[links.visuals]]
shape = "capsule"
radius_m = 0.02
length_m = 0.1

[[links]]
name = "arm"
mass_kg = 0.5
inertia_kgm2 = [0.002, 0.002, 0.001, 0.0, 0.0, 0.0]

[[links]]
name = "tip"

[[joints]]
name = "shoulder"
type = "revolute"
parent = "base"
child = "arm"
xyz_m = [0.0, 0.0, 0.2]
axis = [0.0, 1.0, 0.0]
lower_rad = -1.0
upper_rad = 1.0
effort = 10.0
velocity = 5.0
damping = 2.0
home_deg = 30.0
kp_nm_per_rad = 100.0
kv_nms_per_rad = 2.0

[[joints]]
name = "tip_fixed"
type = "fixed"
parent = "arm"
child = "tip"
xyz_m = [0.3, 0.0, 0.0]
rpy_rad = [3.14159, 0.0, 0.0]
"#;

    fn err(text: &str) -> String {
        parse_robot(text, Path::new("test.toml"))
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn small_description_loads_and_round_trips() {
        let r = parse_robot(SMALL, Path::new("test.toml")).unwrap();
        assert_eq!(r.links.len(), 3);
        assert_eq!(r.revolute_joint_names(), vec!["shoulder"]);
        assert_eq!(r.jets, vec!["tip"]);
        assert!((r.home_posture["shoulder"] - 30f64.to_radians()).abs() < 1e-15);
        assert_eq!(r.servos["shoulder"].kv_nms_per_rad, 2.0);
        let text = to_toml_string(&from_robot(&r), "a header").unwrap();
        assert!(text.starts_with("# a header\n"));
        let back = parse_robot(&text, Path::new("again.toml")).unwrap();
        assert_eq!(back.links, r.links);
        for (a, b) in back.joints.iter().zip(&r.joints) {
            assert_eq!(
                (a.name.as_str(), a.kind, a.limits, a.axis),
                (b.name.as_str(), b.kind, b.limits, b.axis)
            );
            // rpy → quaternion → rpy: equal to rounding (1e-15).
            assert!(
                (a.origin.to_homogeneous() - b.origin.to_homogeneous())
                    .abs()
                    .max()
                    < 1e-15
            );
        }
        assert_eq!(back.home_posture, r.home_posture);
        assert_eq!(back.servos, r.servos);
    }

    #[test]
    fn malformed_descriptions_name_the_field() {
        // Wrong type: the TOML error shows the offending key.
        let e = err(&SMALL.replace("mass_kg = 0.5", "mass_kg = \"heavy\""));
        assert!(e.contains("mass_kg") && e.contains("test.toml"), "{e}");
        // Unknown (misspelt) key.
        let e = err(&SMALL.replace("damping = 2.0", "dampnig = 2.0"));
        assert!(e.contains("dampnig"), "{e}");
        // Missing required key.
        let e = err(&SMALL.replace("name = \"arm\"\n", ""));
        assert!(e.contains("name"), "{e}");
        // Semantic checks name the entry and the field.
        let e = err(&SMALL.replace("mass_kg = 0.5", "mass_kg = -0.5"));
        assert!(
            e.contains("links[1] (arm).mass_kg") && e.contains("-0.5"),
            "{e}"
        );
        let e = err(&SMALL.replace("radius_m = 0.02", "size_m = [1.0, 1.0, 1.0]"));
        assert!(e.contains("visuals[0].size_m"), "{e}");
        let e = err(&SMALL.replace("velocity = 5.0\n", ""));
        assert!(e.contains("joints[0] (shoulder).velocity"), "{e}");
        let e = err(&SMALL.replace("home_deg = 30.0", "home_deg = 80.0"));
        assert!(
            e.contains("home_deg") && e.contains("outside the limits"),
            "{e}"
        );
        let e = err(&SMALL.replace("kv_nms_per_rad = 2.0\n", ""));
        assert!(e.contains("kv_nms_per_rad"), "{e}");
        let e = err(&SMALL.replace("jets = [\"tip\"]", "jets = [\"nozzle\"]"));
        assert!(e.contains("jets[0]") && e.contains("nozzle"), "{e}");
        let e = err(&SMALL.replace("parent = \"arm\"", "parent = \"forearm\""));
        assert!(e.contains("forearm"), "{e}");
        let e = err(&SMALL.replace("[0.002, 0.002, 0.001,", "[0.002, 0.0005, 0.001,"));
        assert!(
            e.contains("links[1] (arm).inertia_kgm2") && e.contains("triangle"),
            "{e}"
        );
        let e = err(&SMALL.replace(
            "rpy_rad = [3.14159, 0.0, 0.0]",
            "rpy_rad = [3.14159, 0.0, 0.0]\naxis = [1.0, 0.0, 0.0]",
        ));
        assert!(e.contains("joints[1] (tip_fixed).axis"), "{e}");
    }
}
