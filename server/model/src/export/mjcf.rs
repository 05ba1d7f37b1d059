//! MJCF export for MuJoCo: one body per moving link (fixed children lumped in with exact mass
//! properties, their frames kept as sites), a damped free joint on the root, damped hinges with
//! the joint limits, position servos with explicit kp/kv, and one thrust motor per jet.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, UnitQuaternion};

use super::{MJCF_FILE, MeshFiles, nums, publish, write_file, write_meshes, xml_escape};
use crate::error::ModelError;
use crate::inertia::Inertial;
use crate::robot::{JointKind, Robot};

/// Damping of the six free-joint dofs (N·s/m, N·m·s/rad), as in the lab's model.
pub const FREE_JOINT_DAMPING: f64 = 2.0;
/// Maximum thrust of each jet (N): the motors' control range is 0..this.
pub const MAX_THRUST_N: f64 = 250.0;
/// Simulation step (s).
pub const TIMESTEP_S: f64 = 0.001;
/// Name of the free joint on the root body.
pub const FREE_JOINT_NAME: &str = "floating_base";

/// Writes `dir/robot.xml` and its meshes under `dir/meshes/` atomically; returns the MJCF path.
pub fn write_mjcf(robot: &Robot, dir: &Path) -> Result<PathBuf, ModelError> {
    publish(dir, |tmp| {
        let meshes = write_meshes(robot, tmp)?;
        write_file(&tmp.join(MJCF_FILE), &mjcf_string(robot, &meshes)?)
    })?;
    Ok(dir.join(MJCF_FILE))
}

/// How links map onto MuJoCo bodies.
#[derive(Debug, Clone)]
pub struct Bodies {
    /// For each link, the moving link whose body carries it.
    pub owner: Vec<usize>,
    /// For each link, its frame in the owner body's frame.
    pub in_owner: Vec<Isometry3<f64>>,
}

impl Bodies {
    /// Lumps every fixed-joint child into its nearest moving ancestor.
    pub fn of(robot: &Robot) -> Self {
        let n = robot.links.len();
        let mut owner = vec![0; n];
        let mut in_owner = vec![Isometry3::identity(); n];
        for j in &robot.joints {
            if j.kind == JointKind::Fixed {
                owner[j.child] = owner[j.parent];
                in_owner[j.child] = in_owner[j.parent] * j.origin;
            } else {
                owner[j.child] = j.child;
            }
        }
        Self { owner, in_owner }
    }

    /// Mass properties of the body of moving link `b`, in its frame (exact recombination).
    pub fn inertial(&self, robot: &Robot, b: usize) -> Inertial {
        let parts: Vec<Inertial> = (0..robot.links.len())
            .filter(|&l| self.owner[l] == b)
            .map(|l| robot.links[l].inertial.transformed(&self.in_owner[l]))
            .collect();
        Inertial::sum(&parts)
    }
}

fn quat(q: &UnitQuaternion<f64>) -> String {
    nums(&[q.w, q.i, q.j, q.k])
}

fn pose_attrs(p: &Isometry3<f64>) -> String {
    format!(
        "pos=\"{}\" quat=\"{}\"",
        nums(p.translation.vector.as_slice()),
        quat(&p.rotation)
    )
}

/// The MJCF text of a robot whose visual meshes are at `meshes` (relative paths). Fails when a
/// jet frame is not a link.
pub fn mjcf_string(robot: &Robot, meshes: &MeshFiles) -> Result<String, ModelError> {
    let bodies = Bodies::of(robot);
    let jets: Vec<usize> = robot
        .jets
        .iter()
        .map(|n| robot.link_index(n))
        .collect::<Result<_, _>>()?;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "<!-- {} exported by jetcodesign; SI units -->",
        xml_escape(&robot.name)
    );
    let _ = writeln!(s, "<mujoco model=\"{}\">", xml_escape(&robot.name));
    // Masses come from the inertials only; geoms are visual (no contacts).
    let _ = writeln!(
        s,
        "  <compiler angle=\"radian\" autolimits=\"true\" inertiafromgeom=\"false\"/>"
    );
    let _ = writeln!(
        s,
        "  <option timestep=\"{TIMESTEP_S}\" gravity=\"0 0 -9.81\"/>"
    );
    let _ = writeln!(s, "  <asset>");
    for files in &meshes.files {
        for f in files {
            // Shell inertia never fails on thin or open imported meshes (the geoms carry no mass anyway).
            let _ = writeln!(
                s,
                "    <mesh name=\"{}\" file=\"{}\" inertia=\"shell\"/>",
                xml_escape(MeshFiles::stem(f)),
                xml_escape(f)
            );
        }
    }
    let _ = writeln!(s, "  </asset>");
    let _ = writeln!(s, "  <worldbody>");
    write_body(&mut s, robot, &bodies, meshes, &jets, 0, 2);
    let _ = writeln!(s, "  </worldbody>");
    let _ = writeln!(s, "  <actuator>");
    for j in robot.revolute_joints() {
        let Some(g) = robot.servos.get(&j.name) else {
            continue;
        };
        let range = j
            .limits
            .map(|l| format!(" ctrlrange=\"{} {}\"", l.lower_rad, l.upper_rad))
            .unwrap_or_default();
        let _ = writeln!(
            s,
            "    <position name=\"{0}_motor\" joint=\"{0}\" kp=\"{1}\" kv=\"{2}\"{range}/>",
            xml_escape(&j.name),
            g.kp_nm_per_rad,
            g.kv_nms_per_rad
        );
    }
    for name in &robot.jets {
        // gear (0 0 −1): ctrl newtons along the site's −z, the thrust direction.
        let _ = writeln!(
            s,
            "    <motor name=\"{0}\" site=\"{0}\" gear=\"0 0 -1 0 0 0\" ctrlrange=\"0 {MAX_THRUST_N}\"/>",
            xml_escape(name)
        );
    }
    let _ = writeln!(s, "  </actuator>");
    let _ = writeln!(s, "</mujoco>");
    Ok(s)
}

fn write_body(
    s: &mut String,
    robot: &Robot,
    bodies: &Bodies,
    meshes: &MeshFiles,
    jets: &[usize],
    b: usize,
    depth: usize,
) {
    let pad = " ".repeat(2 * depth);
    let link = &robot.links[b];
    let placement = match robot.parent_joint(b) {
        None => String::new(),
        Some(j) => format!(" {}", pose_attrs(&(bodies.in_owner[j.parent] * j.origin))),
    };
    let _ = writeln!(
        s,
        "{pad}<body name=\"{}\"{placement}>",
        xml_escape(&link.name)
    );
    match robot.parent_joint(b) {
        None => {
            let _ = writeln!(
                s,
                "{pad}  <joint name=\"{FREE_JOINT_NAME}\" type=\"free\" damping=\"{FREE_JOINT_DAMPING}\"/>"
            );
        }
        Some(j) => {
            let range = j
                .limits
                .map(|l| format!(" range=\"{} {}\"", l.lower_rad, l.upper_rad))
                .unwrap_or_default();
            let _ = writeln!(
                s,
                "{pad}  <joint name=\"{}\" type=\"hinge\" axis=\"{}\"{range} damping=\"{}\"/>",
                xml_escape(&j.name),
                nums(j.axis.as_slice()),
                j.damping
            );
        }
    }
    let inertial = bodies.inertial(robot, b);
    if inertial.mass_kg > 0.0 {
        let t = &inertial.inertia_kgm2;
        let _ = writeln!(
            s,
            "{pad}  <inertial pos=\"{}\" mass=\"{}\" fullinertia=\"{}\"/>",
            nums(inertial.com_m.as_slice()),
            inertial.mass_kg,
            nums(&[
                t[(0, 0)],
                t[(1, 1)],
                t[(2, 2)],
                t[(0, 1)],
                t[(0, 2)],
                t[(1, 2)]
            ])
        );
    }
    for l in (0..robot.links.len()).filter(|&l| bodies.owner[l] == b) {
        for (k, v) in robot.links[l].visuals.iter().enumerate() {
            let file = &meshes.files[l][k];
            let _ = writeln!(
                s,
                "{pad}  <geom name=\"{}\" type=\"mesh\" mesh=\"{}\" {} rgba=\"{}\" contype=\"0\" conaffinity=\"0\" group=\"1\"/>",
                xml_escape(MeshFiles::stem(file)),
                xml_escape(MeshFiles::stem(file)),
                pose_attrs(&(bodies.in_owner[l] * v.origin)),
                nums(&v.rgba)
            );
        }
        // Lumped frames (and jets) stay addressable as sites.
        if l != b || jets.contains(&l) {
            let _ = writeln!(
                s,
                "{pad}  <site name=\"{}\" {} size=\"0.01\" group=\"3\"/>",
                xml_escape(&robot.links[l].name),
                pose_attrs(&bodies.in_owner[l])
            );
        }
    }
    for j in &robot.joints {
        if j.kind == JointKind::Revolute && bodies.owner[j.parent] == b {
            write_body(s, robot, bodies, meshes, jets, j.child, depth + 1);
        }
    }
    let _ = writeln!(s, "{pad}</body>");
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::builtin::ironcub_mk3;

    #[test]
    fn lumped_bodies_keep_the_total_mass_and_match_the_reference_mjcf() {
        let r = ironcub_mk3();
        let b = Bodies::of(&r);
        let moving: Vec<usize> = (0..r.links.len()).filter(|&l| b.owner[l] == l).collect();
        assert_eq!(moving.len(), 27);
        let total: f64 = moving.iter().map(|&m| b.inertial(&r, m).mass_kg).sum();
        assert!((total - r.total_mass_kg()).abs() < 1e-12);
        // Facts §2: the lab's MJCF lumps chest + neck_1 + jetpack + 2 turbines = 17.2175 kg,
        // hip_2 + hip_3 = 4.1206 kg (rounded to 0.1 g there).
        let chest = b.inertial(&r, r.link_index("chest").unwrap()).mass_kg;
        assert!((chest - 17.2175).abs() < 1e-4, "{chest}");
        let hip = b.inertial(&r, r.link_index("l_hip_2").unwrap()).mass_kg;
        assert!((hip - 4.1206).abs() < 1e-4, "{hip}");
    }
}
