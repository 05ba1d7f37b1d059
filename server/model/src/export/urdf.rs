//! URDF export: links with inertials, visuals and collisions as STL meshes beside the file,
//! revolute (or continuous) and fixed joints with limits and damping.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use nalgebra::Isometry3;

use super::{MeshFiles, URDF_FILE, nums, publish, write_file, write_meshes, xml_escape};
use crate::error::ModelError;
use crate::robot::{JointKind, Robot};
use crate::spatial::rpy_from_rotation;

/// Writes `dir/robot.urdf` and its meshes under `dir/meshes/` atomically; returns the URDF path.
pub fn write_urdf(robot: &Robot, dir: &Path) -> Result<PathBuf, ModelError> {
    publish(dir, |tmp| {
        let meshes = write_meshes(robot, tmp)?;
        write_file(&tmp.join(URDF_FILE), &urdf_string(robot, &meshes))
    })?;
    Ok(dir.join(URDF_FILE))
}

fn origin(p: &Isometry3<f64>) -> String {
    format!(
        "<origin xyz=\"{}\" rpy=\"{}\"/>",
        nums(p.translation.vector.as_slice()),
        nums(&rpy_from_rotation(&p.rotation))
    )
}

/// The URDF text of a robot whose visual meshes are at `meshes` (relative paths).
pub fn urdf_string(robot: &Robot, meshes: &MeshFiles) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "<?xml version=\"1.0\"?>");
    let _ = writeln!(
        s,
        "<!-- {} exported by jetcodesign; SI units, meshes in metres -->",
        xml_escape(&robot.name)
    );
    let _ = writeln!(s, "<robot name=\"{}\">", xml_escape(&robot.name));
    for (li, link) in robot.links.iter().enumerate() {
        let name = xml_escape(&link.name);
        let _ = writeln!(s, "  <link name=\"{name}\">");
        let i = &link.inertial;
        if i.mass_kg > 0.0 {
            let t = &i.inertia_kgm2;
            let _ = writeln!(s, "    <inertial>");
            let _ = writeln!(
                s,
                "      <origin xyz=\"{}\" rpy=\"0 0 0\"/>",
                nums(i.com_m.as_slice())
            );
            let _ = writeln!(s, "      <mass value=\"{}\"/>", i.mass_kg);
            let _ = writeln!(
                s,
                "      <inertia ixx=\"{}\" ixy=\"{}\" ixz=\"{}\" iyy=\"{}\" iyz=\"{}\" izz=\"{}\"/>",
                t[(0, 0)],
                t[(0, 1)],
                t[(0, 2)],
                t[(1, 1)],
                t[(1, 2)],
                t[(2, 2)]
            );
            let _ = writeln!(s, "    </inertial>");
        }
        for (k, v) in link.visuals.iter().enumerate() {
            let file = xml_escape(&meshes.files[li][k]);
            let geometry =
                format!("<geometry><mesh filename=\"{file}\" scale=\"1 1 1\"/></geometry>");
            let _ = writeln!(s, "    <visual>");
            let _ = writeln!(s, "      {}", origin(&v.origin));
            let _ = writeln!(s, "      {geometry}");
            let _ = writeln!(
                s,
                "      <material name=\"{name}_{k}\"><color rgba=\"{}\"/></material>",
                nums(&v.rgba)
            );
            let _ = writeln!(s, "    </visual>");
            let _ = writeln!(s, "    <collision>");
            let _ = writeln!(s, "      {}", origin(&v.origin));
            let _ = writeln!(s, "      {geometry}");
            let _ = writeln!(s, "    </collision>");
        }
        let _ = writeln!(s, "  </link>");
    }
    for j in &robot.joints {
        let kind = match (j.kind, j.limits.is_some()) {
            (JointKind::Fixed, _) => "fixed",
            (JointKind::Revolute, true) => "revolute",
            (JointKind::Revolute, false) => "continuous",
        };
        let _ = writeln!(
            s,
            "  <joint name=\"{}\" type=\"{kind}\">",
            xml_escape(&j.name)
        );
        let _ = writeln!(s, "    {}", origin(&j.origin));
        let _ = writeln!(
            s,
            "    <parent link=\"{}\"/>",
            xml_escape(&robot.links[j.parent].name)
        );
        let _ = writeln!(
            s,
            "    <child link=\"{}\"/>",
            xml_escape(&robot.links[j.child].name)
        );
        if j.kind == JointKind::Revolute {
            let _ = writeln!(s, "    <axis xyz=\"{}\"/>", nums(j.axis.as_slice()));
            if let Some(l) = j.limits {
                let _ = writeln!(
                    s,
                    "    <limit lower=\"{}\" upper=\"{}\" effort=\"{}\" velocity=\"{}\"/>",
                    l.lower_rad, l.upper_rad, l.effort, l.velocity
                );
            }
            let _ = writeln!(
                s,
                "    <dynamics damping=\"{}\" friction=\"0\"/>",
                j.damping
            );
        }
        let _ = writeln!(s, "  </joint>");
    }
    let _ = writeln!(s, "</robot>");
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::builtin::ironcub_mk3;
    use crate::kinematics::whole_body;
    use crate::mesh::TriMesh;
    use crate::urdf::load_urdf;

    #[test]
    fn exported_urdf_reads_back_with_the_same_tree_and_masses() {
        let robot = ironcub_mk3();
        let root = tempfile::tempdir().unwrap();
        let dir = root.path().join("export");
        let path = write_urdf(&robot, &dir).unwrap();
        let back = load_urdf(&path, None).unwrap();
        assert_eq!(back.links.len(), robot.links.len());
        assert_eq!(back.revolute_joint_names(), robot.revolute_joint_names());
        for (a, b) in back.links.iter().zip(&robot.links) {
            assert_eq!(a.name, b.name);
            // Written in shortest round-trip form: exact.
            assert_eq!(a.inertial, b.inertial, "{}", a.name);
            assert_eq!(a.visuals.len(), b.visuals.len());
        }
        for (a, b) in back.joints.iter().zip(&robot.joints) {
            // rpy re-extracted from the rotation: equal to rounding.
            assert!(
                (a.origin.to_homogeneous() - b.origin.to_homogeneous())
                    .abs()
                    .max()
                    < 1e-14,
                "{}",
                a.name
            );
            assert_eq!((a.limits, a.damping), (b.limits, b.damping));
        }
        let wa = whole_body(&back, &Isometry3::identity(), &robot.home_posture);
        let wb = whole_body(&robot, &Isometry3::identity(), &robot.home_posture);
        assert!((wa.com_m - wb.com_m).norm() < 1e-14);
        // Every mesh is a closed STL beside the URDF, referenced by a relative path.
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(text.contains("filename=\"meshes/chest_0.stl\""));
        for l in &back.links {
            for v in &l.visuals {
                if let crate::Geometry::Mesh { path, .. } = &v.geometry {
                    assert!(path.starts_with(&dir), "{}", path.display());
                    assert!(
                        TriMesh::read(path).unwrap().is_closed(),
                        "{}",
                        path.display()
                    );
                }
            }
        }
    }
}
