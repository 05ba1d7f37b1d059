//! The project's own robot description format (TOML): serde types, loader with field-naming
//! validation, writer, and the converter from any `Robot`.
//!
//! Layout: top-level `name`, `base_frame`, `jets`, `soles`; `[[links]]` with `mass_kg`, `com_m`,
//! `inertia_kgm2 = [ixx, iyy, izz, ixy, ixz, iyz]` (about the CoM, link axes) and
//! `[[links.visuals]]`; `[[joints]]` with `type`, `parent`, `child`, `xyz_m`, `rpy_rad` (URDF
//! convention), `axis`, limits, `damping`, and for revolute joints the optional `home_deg`
//! and servo gains `kp_nm_per_rad`/`kv_nms_per_rad`. Massless links are frames.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::ModelError;
use crate::robot::{Geometry, JointKind, Link, Robot, Visual};
use crate::spatial::rpy_from_rotation;

mod validate;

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
    let text = std::fs::read_to_string(path).map_err(|cause| ModelError::Io {
        path: path.to_path_buf(),
        cause,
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
