//! Exported URDF/MJCF files load in the established tools and reproduce the model: Pinocchio
//! (python package `pin`) for the URDF, MuJoCo (`mujoco`) for the MJCF. The python helpers are
//! beside this file; a missing package makes the test fail with the helper's message.

use std::path::{Path, PathBuf};

use jc_model::builtin::ironcub_mk3;
use jc_model::export::{mjcf::write_mjcf, urdf::write_urdf, write_urdf_and_mjcf};
use jc_model::kinematics::{Posture, link_poses, whole_body};
use jc_model::mesh::TriMesh;
use jc_model::urdf::load_urdf;
use jc_model::{Geometry, MeshStretch, Robot};
use jc_testkit::{Python, reference_root, reference_urdf};
use nalgebra::{Isometry3, Matrix3, Vector3};
use serde_json::Value;

fn posture_file(dir: &Path, posture: &Posture) -> PathBuf {
    let path = dir.join("posture.json");
    std::fs::write(&path, serde_json::to_string(posture).unwrap()).unwrap();
    path
}

fn vec3(v: &Value) -> Vector3<f64> {
    Vector3::from_iterator((0..3).map(|i| v[i].as_f64().unwrap()))
}

fn mat3(v: &Value) -> Matrix3<f64> {
    Matrix3::from_fn(|i, j| v[i][j].as_f64().unwrap())
}

fn jet_and_sole_frames(robot: &Robot) -> Vec<String> {
    robot.jets.iter().chain(&robot.soles).cloned().collect()
}

#[test]
fn pinocchio_reproduces_the_exported_urdf_at_home() {
    let robot = ironcub_mk3();
    let tmp = tempfile::tempdir().unwrap();
    let urdf = write_urdf(&robot, &tmp.path().join("urdf")).unwrap();
    let posture = posture_file(tmp.path(), &robot.home_posture);
    let frames = jet_and_sole_frames(&robot);
    let pin = Python::new(
        concat!(env!("CARGO_MANIFEST_DIR"), "/tests/pin_check.py"),
        "pin",
    )
    .args(&[&urdf, &posture])
    .args(&frames)
    .json();
    let ours = whole_body(&robot, &Isometry3::identity(), &robot.home_posture);
    assert_eq!(pin["nq"], 7 + 26);
    let names: Vec<String> = pin["joint_names"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap().to_string())
        .collect();
    let mut expected = robot.revolute_joint_names();
    let mut got = names.clone();
    expected.sort();
    got.sort();
    assert_eq!(got, expected);
    assert!((pin["mass"].as_f64().unwrap() - ours.mass_kg).abs() < 1e-9);
    // Required: CoM within 0.1 mm and centroidal inertia within 0.1 %. The same numbers go
    // through an independent implementation, so we hold it to rounding level (1e-9) instead.
    let dc = (vec3(&pin["com"]) - ours.com_m).norm();
    assert!(dc < 1e-9, "CoM differs by {dc} m");
    assert!(vec3(&pin["centroidal_lever"]).norm() < 1e-9);
    let ig = mat3(&pin["centroidal_inertia"]);
    let rel = (ig - ours.centroidal_inertia_kgm2).norm() / ours.centroidal_inertia_kgm2.norm();
    assert!(rel < 1e-9, "centroidal inertia differs by {rel} (relative)");
    eprintln!(
        "Pinocchio vs ours at home: CoM {:.3e} m, centroidal inertia {:.3e} relative",
        dc, rel
    );
    // Frame placements (jets, soles) agree with our kinematics to rounding (1e-9 m / 1e-9).
    let poses = link_poses(&robot, &Isometry3::identity(), &robot.home_posture);
    for f in &frames {
        let p = poses[robot.link_index(f).unwrap()];
        let t = vec3(&pin["frames"][f]["translation"]);
        let r = mat3(&pin["frames"][f]["rotation"]);
        assert!(
            (t - p.translation.vector).norm() < 1e-9,
            "frame {f} position"
        );
        assert!(
            (r - p.rotation.to_rotation_matrix().matrix()).abs().max() < 1e-9,
            "frame {f} rotation"
        );
    }
    // Every visual and collision mesh loads (relative paths, resolved beside the URDF).
    let visuals: usize = robot.links.iter().map(|l| l.visuals.len()).sum();
    assert_eq!(pin["visual_geometries"], visuals);
    assert_eq!(pin["collision_geometries"], visuals);
}

#[test]
fn mujoco_loads_the_exported_mjcf_with_the_same_mass_and_layout() {
    let robot = ironcub_mk3();
    let tmp = tempfile::tempdir().unwrap();
    let xml = write_mjcf(&robot, &tmp.path().join("mjcf")).unwrap();
    let posture = posture_file(tmp.path(), &robot.home_posture);
    let sites = jet_and_sole_frames(&robot);
    let mj = Python::new(
        concat!(env!("CARGO_MANIFEST_DIR"), "/tests/mujoco_check.py"),
        "mujoco",
    )
    .args(&[&xml, &posture])
    .args(&sites)
    .json();
    // 27 moving links (root + 26 hinged) plus the world body; 1 free joint + 26 hinges;
    // 26 servos + 4 jets; one site per lumped frame (34 fixed joints); one geom per visual.
    let visuals: usize = robot.links.iter().map(|l| l.visuals.len()).sum();
    for (key, n) in [
        ("nbody", 28),
        ("njnt", 27),
        ("nq", 33),
        ("nv", 32),
        ("nu", 30),
        ("nsite", 34),
        ("ngeom", visuals),
        ("nmesh", visuals),
    ] {
        assert_eq!(mj[key], n, "{key}");
    }
    assert_eq!(mj["timestep"], 0.001);
    assert_eq!(vec3(&mj["gravity"]), Vector3::new(0.0, 0.0, -9.81));
    let mass = mj["total_mass"].as_f64().unwrap();
    assert!(
        (mass - robot.total_mass_kg()).abs() < 1e-6,
        "MuJoCo mass {mass}"
    );
    assert!((mass - 65.95).abs() < 1e-3);
    assert_eq!(
        (mj["max_contype"].as_i64(), mj["max_conaffinity"].as_i64()),
        (Some(0), Some(0))
    );
    // Lumped bodies: the whole-body CoM and centroidal inertia at home equal ours to rounding
    // (MuJoCo diagonalises each body inertia; 1e-9 m and 1e-8 relative allow for that).
    let ours = whole_body(&robot, &Isometry3::identity(), &robot.home_posture);
    let dc = (vec3(&mj["com"]) - ours.com_m).norm();
    assert!(dc < 1e-9, "CoM differs by {dc} m");
    let rel = (mat3(&mj["centroidal_inertia"]) - ours.centroidal_inertia_kgm2).norm()
        / ours.centroidal_inertia_kgm2.norm();
    assert!(rel < 1e-8, "centroidal inertia differs by {rel}");
    eprintln!(
        "MuJoCo vs ours at home: CoM {dc:.3e} m, centroidal inertia {rel:.3e} relative, mass {mass}"
    );
    // Jet and sole sites sit at our frames.
    let poses = link_poses(&robot, &Isometry3::identity(), &robot.home_posture);
    for s in &sites {
        let p = poses[robot.link_index(s).unwrap()];
        assert!(
            (vec3(&mj["sites"][s]["translation"]) - p.translation.vector).norm() < 1e-9,
            "site {s}"
        );
        let r = mat3(&mj["sites"][s]["rotation"]);
        assert!(
            (r - p.rotation.to_rotation_matrix().matrix()).abs().max() < 1e-9,
            "site {s} rotation"
        );
    }
    // Joints: free joint damped 2 on all six dofs, hinges with the URDF limits and damping 2.
    let joints = mj["joints"].as_array().unwrap();
    assert_eq!(joints[0]["type"], 0);
    assert_eq!(
        joints[0]["damping"],
        serde_json::json!([2.0, 2.0, 2.0, 2.0, 2.0, 2.0])
    );
    for j in &joints[1..] {
        let ours = &robot.joints[robot.joint_index(j["name"].as_str().unwrap()).unwrap()];
        let l = ours.limits.unwrap();
        assert_eq!(j["type"], 3, "hinge");
        assert_eq!(j["limited"], true);
        assert_eq!(j["range"], serde_json::json!([l.lower_rad, l.upper_rad]));
        assert_eq!(j["damping"], serde_json::json!([2.0]));
    }
    // Actuators: position servos (force = kp (ctrl − q) − kv q̇) then the four thrust motors.
    let acts = mj["actuators"].as_array().unwrap();
    for a in &acts[..26] {
        let joint = a["target"].as_str().unwrap();
        let g = robot.servos[joint];
        assert_eq!(a["name"], format!("{joint}_motor"));
        assert_eq!(a["gain"], g.kp_nm_per_rad);
        assert_eq!(
            a["bias"],
            serde_json::json!([0.0, -g.kp_nm_per_rad, -g.kv_nms_per_rad])
        );
        let l = robot.joints[robot.joint_index(joint).unwrap()]
            .limits
            .unwrap();
        assert_eq!(
            a["ctrlrange"],
            serde_json::json!([l.lower_rad, l.upper_rad])
        );
    }
    for (a, jet) in acts[26..].iter().zip(&robot.jets) {
        assert_eq!(&a["name"], jet);
        assert_eq!(&a["target"], jet);
        assert_eq!(
            a["gear"],
            serde_json::json!([0.0, 0.0, -1.0, 0.0, 0.0, 0.0])
        );
        assert_eq!(a["ctrlrange"], serde_json::json!([0.0, 250.0]));
        assert_eq!(a["ctrllimited"], true);
    }
}

#[test]
fn imported_meshes_are_exported_with_their_stretch_applied() {
    // The public model (mesh visuals) with its forearm mesh stretched 40 mm along −z below z = −50 mm.
    let mut robot = load_urdf(&reference_urdf(), Some(&reference_root())).unwrap();
    let elbow = robot.link_index("l_elbow_1").unwrap();
    let Geometry::Mesh {
        path, stretches, ..
    } = &mut robot.links[elbow].visuals[0].geometry
    else {
        panic!("reference visuals are meshes");
    };
    let original = path.clone();
    stretches.push(MeshStretch {
        plane_point_m: Vector3::new(0.0, 0.0, -0.05),
        plane_normal: Vector3::new(0.0, 0.0, -1.0),
        displacement_m: Vector3::new(0.0, 0.0, -0.04),
    });
    let tmp = tempfile::tempdir().unwrap();
    let (urdf, xml) = write_urdf_and_mjcf(&robot, &tmp.path().join("both")).unwrap();
    assert!(urdf.exists() && xml.exists());
    let mut before = TriMesh::read(&original).unwrap();
    before.scale(&Vector3::repeat(0.001));
    let after = TriMesh::read(&tmp.path().join("both/meshes/l_elbow_1_0.stl")).unwrap();
    let (b0, b1) = (
        before.bounding_box().unwrap(),
        after.bounding_box().unwrap(),
    );
    // The far end moves 40 mm down, the near end stays (f32 STL storage: 1e-6 m).
    assert!(
        (b1.min.z - (b0.min.z - 0.04)).abs() < 1e-6,
        "{} vs {}",
        b1.min.z,
        b0.min.z
    );
    assert!((b1.max.z - b0.max.z).abs() < 1e-6);
    // Both exports load in MuJoCo with the same mass (no servos: only the 4 jet motors).
    let posture = posture_file(tmp.path(), &Posture::new());
    let mj = Python::new(
        concat!(env!("CARGO_MANIFEST_DIR"), "/tests/mujoco_check.py"),
        "mujoco",
    )
    .args([&xml, &posture])
    .json();
    assert!((mj["total_mass"].as_f64().unwrap() - robot.total_mass_kg()).abs() < 1e-6);
    assert_eq!(mj["nu"], 4);
}
