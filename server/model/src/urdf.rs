//! URDF import (via urdf-rs): any URDF with revolute/continuous/fixed joints, STL/OBJ/DAE meshes,
//! `package://` URIs resolved against a given package root.

use std::path::{Path, PathBuf};

use nalgebra::{Matrix3, Vector3};

use crate::error::ModelError;
use crate::inertia::Inertial;
use crate::robot::{Geometry, JointKind, JointLimits, JointSpec, Link, Robot, Visual};
use crate::spatial::pose;

/// iRonCub jet frame names, in the project's jet order (l_arm, r_arm, chest_l, chest_r).
pub const IRONCUB_JETS: [&str; 4] = [
    "l_arm_jet_turbine",
    "r_arm_jet_turbine",
    "chest_l_jet_turbine",
    "chest_r_jet_turbine",
];

/// Reads a URDF file. Mesh filenames `package://P/...` resolve to `package_root/P/...`,
/// relative ones against the URDF's folder. Jets, base frame and soles are filled in when the
/// iRonCub names are present; otherwise set them on the returned robot.
pub fn load_urdf(path: &Path, package_root: Option<&Path>) -> Result<Robot, ModelError> {
    let text = std::fs::read_to_string(path).map_err(|cause| ModelError::Io {
        path: path.to_path_buf(),
        cause,
    })?;
    let base_dir = path.parent().unwrap_or(Path::new("."));
    parse_urdf(&text, path, base_dir, package_root)
}

/// Parses URDF text; `source` only names the file in error messages.
pub fn parse_urdf(
    text: &str,
    source: &Path,
    base_dir: &Path,
    package_root: Option<&Path>,
) -> Result<Robot, ModelError> {
    let err = |message: String| ModelError::Urdf {
        path: source.to_path_buf(),
        message,
    };
    let urdf = urdf_rs::read_from_string(text).map_err(|e| err(e.to_string()))?;
    let mut links = Vec::with_capacity(urdf.links.len());
    for l in &urdf.links {
        let i = &l.inertial;
        let o = pose(*i.origin.xyz, *i.origin.rpy);
        let t = &i.inertia;
        let tensor = Matrix3::new(
            t.ixx, t.ixy, t.ixz, t.ixy, t.iyy, t.iyz, t.ixz, t.iyz, t.izz,
        );
        let values = [i.mass.value, t.ixx, t.iyy, t.izz, t.ixy, t.ixz, t.iyz];
        if values.iter().any(|v| !v.is_finite()) || i.mass.value < 0.0 {
            return Err(err(format!(
                "link '{}' has a negative or non-finite inertial",
                l.name
            )));
        }
        let inertial = Inertial {
            mass_kg: i.mass.value,
            com_m: Vector3::zeros(),
            inertia_kgm2: tensor,
        }
        .transformed(&o);
        let mut visuals = Vec::new();
        for v in &l.visual {
            let geometry = match &v.geometry {
                urdf_rs::Geometry::Box { size } => Geometry::Box {
                    size_m: Vector3::from(**size),
                },
                urdf_rs::Geometry::Cylinder { radius, length } => Geometry::Cylinder {
                    radius_m: *radius,
                    length_m: *length,
                },
                urdf_rs::Geometry::Capsule { radius, length } => Geometry::Capsule {
                    radius_m: *radius,
                    length_m: *length,
                },
                urdf_rs::Geometry::Sphere { radius } => Geometry::Sphere { radius_m: *radius },
                urdf_rs::Geometry::Mesh { filename, scale } => Geometry::Mesh {
                    path: resolve_mesh_path(filename, base_dir, package_root)
                        .map_err(|m| err(format!("link '{}': {m}", l.name)))?,
                    scale: scale
                        .map(|s| Vector3::from(*s))
                        .unwrap_or(Vector3::repeat(1.0)),
                    stretches: Vec::new(),
                },
            };
            let rgba = v
                .material
                .as_ref()
                .and_then(|m| material_rgba(m, &urdf.materials))
                .or_else(|| mesh_material_rgba(&geometry))
                .unwrap_or(crate::description::DEFAULT_RGBA);
            visuals.push(Visual {
                origin: pose(*v.origin.xyz, *v.origin.rpy),
                geometry,
                rgba,
            });
        }
        links.push(Link {
            name: l.name.clone(),
            inertial,
            visuals,
        });
    }
    let mut joints = Vec::with_capacity(urdf.joints.len());
    for j in &urdf.joints {
        let (kind, limits) = match j.joint_type {
            urdf_rs::JointType::Revolute => (
                JointKind::Revolute,
                Some(JointLimits {
                    lower_rad: j.limit.lower,
                    upper_rad: j.limit.upper,
                    effort: j.limit.effort,
                    velocity: j.limit.velocity,
                }),
            ),
            urdf_rs::JointType::Continuous => (JointKind::Revolute, None),
            urdf_rs::JointType::Fixed => (JointKind::Fixed, None),
            ref other => {
                return Err(err(format!(
                    "joint '{}' has unsupported type {other:?} (only revolute, continuous and fixed)",
                    j.name
                )));
            }
        };
        if let Some(l) = limits
            && !(l.lower_rad <= l.upper_rad)
        {
            return Err(err(format!(
                "joint '{}' has lower limit above upper limit",
                j.name
            )));
        }
        joints.push(JointSpec {
            name: j.name.clone(),
            kind,
            parent: j.parent.link.clone(),
            child: j.child.link.clone(),
            origin: pose(*j.origin.xyz, *j.origin.rpy),
            axis: Vector3::from(*j.axis.xyz),
            limits,
            damping: j.dynamics.as_ref().map(|d| d.damping).unwrap_or(0.0),
        });
    }
    let mut robot = Robot::from_parts(&urdf.name, links, joints)?;
    if IRONCUB_JETS.iter().all(|n| robot.link_index(n).is_ok()) {
        robot.jets = IRONCUB_JETS.iter().map(|s| s.to_string()).collect();
    }
    if robot.link_index("chest").is_ok() {
        robot.base_frame = "chest".into();
    }
    robot.soles = ["l_sole", "r_sole"]
        .iter()
        .filter(|n| robot.link_index(n).is_ok())
        .map(|s| s.to_string())
        .collect();
    Ok(robot)
}

/// A visual's colour: its own `<color>`, else that of the robot-level `<material>` of the same
/// name (URDF exporters often define each material once and refer to it by name).
fn material_rgba(m: &urdf_rs::Material, named: &[urdf_rs::Material]) -> Option<[f64; 4]> {
    m.color.as_ref().map(|c| *c.rgba).or_else(|| {
        named
            .iter()
            .find(|d| !m.name.is_empty() && d.name == m.name)
            .and_then(|d| d.color.as_ref())
            .map(|c| *c.rgba)
    })
}

/// For a visual the URDF gives no colour: an OBJ mesh's own material colour (`.mtl`).
fn mesh_material_rgba(geometry: &Geometry) -> Option<[f64; 4]> {
    let Geometry::Mesh { path, .. } = geometry else {
        return None;
    };
    let is_obj = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("obj"));
    if is_obj {
        crate::mesh::TriMesh::obj_material_rgba(path)
    } else {
        None
    }
}

/// Resolves a URDF mesh filename to a path on disk.
pub fn resolve_mesh_path(
    filename: &str,
    base_dir: &Path,
    package_root: Option<&Path>,
) -> Result<PathBuf, String> {
    if let Some(rest) = filename.strip_prefix("package://") {
        let root = package_root.ok_or_else(|| {
            format!("mesh '{filename}' uses package:// but no package root was given")
        })?;
        Ok(root.join(rest))
    } else if let Some(rest) = filename.strip_prefix("file://") {
        Ok(PathBuf::from(rest))
    } else {
        Ok(base_dir.join(filename))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn visual_colours_come_inline_or_from_named_materials() {
        let text = r#"<robot name="two">
          <material name="orange"><color rgba="1 0.5 0 1"/></material>
          <link name="a">
            <visual><geometry><box size="1 1 1"/></geometry><material name="orange"/></visual>
            <visual><geometry><box size="1 1 1"/></geometry>
              <material name=""><color rgba="0.1 0.2 0.3 0.4"/></material></visual>
            <visual><geometry><box size="1 1 1"/></geometry></visual>
          </link>
        </robot>"#;
        let robot = parse_urdf(text, Path::new("two.urdf"), Path::new("."), None).unwrap();
        let rgba: Vec<[f64; 4]> = robot.links[0].visuals.iter().map(|v| v.rgba).collect();
        assert_eq!(
            rgba,
            vec![
                [1.0, 0.5, 0.0, 1.0],
                [0.1, 0.2, 0.3, 0.4],
                crate::description::DEFAULT_RGBA
            ]
        );
    }

    #[test]
    fn an_obj_mesh_without_a_urdf_colour_takes_its_material_colour() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(
            dir.path().join("part.mtl"),
            "newmtl blue\nKd 0 0 1\nnewmtl red\nKd 0.8 0.1 0.1\nd 0.5\n",
        )
        .unwrap();
        std::fs::write(
            dir.path().join("part.obj"),
            "mtllib part.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nusemtl red\n\
             f 1 3 2\nf 1 2 4\nf 2 3 4\nf 3 1 4\n",
        )
        .unwrap();
        let text = r#"<robot name="obj">
          <link name="a">
            <visual><geometry><mesh filename="part.obj"/></geometry></visual>
            <visual><geometry><mesh filename="part.obj"/></geometry>
              <material name=""><color rgba="0.1 0.2 0.3 1"/></material></visual>
          </link>
        </robot>"#;
        let urdf = dir.path().join("obj.urdf");
        let robot = parse_urdf(text, &urdf, dir.path(), None).unwrap();
        let rgba: Vec<[f64; 4]> = robot.links[0].visuals.iter().map(|v| v.rgba).collect();
        // The `usemtl` material (not the library's first), alpha from `d`; f32 in the .mtl.
        let red = [0.8, 0.1, 0.1, 0.5];
        assert!(
            rgba[0].iter().zip(red).all(|(a, b)| (a - b).abs() < 1e-7),
            "{:?}",
            rgba[0]
        );
        // A URDF colour wins over the file's.
        assert_eq!(rgba[1], [0.1, 0.2, 0.3, 1.0]);
    }
}
