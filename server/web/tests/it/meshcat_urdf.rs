//! The replay scene of a design of the public iRonCub-Mk3 URDF (read from ../shared/reference):
//! every visual is the model's own mesh after the design's stretches, in the URDF's colour,
//! sent once per scene (the animation moves nodes, never resends geometry); a visual given as
//! a COLLADA file lands where its STL does.

use std::io::Cursor;
use std::time::Instant;

use jc_design::{ModelSource, RobotSource, Workbench};
use jc_flight::{FlightLog, LogSample, Track};
use jc_model::mesh::TriMesh;
use jc_model::primitives::geometry_mesh;
use jc_model::{DesignParams, Geometry};
use jc_web::meshcat::Value;
use jc_web::meshcat::scene::replay_scene;
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

fn public_model() -> Workbench {
    Workbench::build(&RobotSource {
        model: ModelSource::Urdf {
            path: jc_testkit::reference_urdf(),
            package_root: Some(jc_testkit::reference_root()),
        },
        variation: None,
    })
    .unwrap()
}

fn get<'a>(v: &'a Value, key: &str) -> Option<&'a Value> {
    match v {
        Value::Map(entries) => entries.iter().find(|(k, _)| k == key).map(|(_, v)| v),
        _ => None,
    }
}

fn text<'a>(v: &'a Value, key: &str) -> Option<&'a str> {
    match get(v, key) {
        Some(Value::Str(s)) => Some(s),
        _ => None,
    }
}

/// A hover log of `n` samples at 50 Hz, root at the origin, joints at the home posture.
fn hover_log(bench: &Workbench, n: usize) -> FlightLog {
    let base = bench.base();
    let joint_names = base.revolute_joint_names();
    let q: Vec<f64> = joint_names
        .iter()
        .map(|j| base.home_posture.get(j).copied().unwrap_or(0.0))
        .collect();
    FlightLog {
        joint_names,
        samples: (0..n)
            .map(|k| LogSample {
                time_s: k as f64 * 0.02,
                base_position_m: [0.0, 0.0, 0.001 * k as f64],
                base_quat_wxyz: [1.0, 0.0, 0.0, 0.0],
                joint_positions_rad: q.clone(),
                thrusts_n: [160.0; 4],
                throttles_pct: [50.0; 4],
                com_m: [0.0; 3],
                com_ref_m: [0.0; 3],
            })
            .collect(),
    }
}

#[test]
fn urdf_scene_holds_every_stretched_mesh_once_in_its_colour() {
    let bench = public_model();
    // forearm +40 mm and ankle +25 mm: both stretch mesh visuals.
    let params = DesignParams::from_values([0.0, 0.0, 0.0, 40.0, 0.0, 0.0, 25.0, 0.0]);
    let robot = bench.realise(&params).unwrap();
    let log = hover_log(&bench, 151); // 3 s
    let track = Track::builtin("short").unwrap();
    let started = Instant::now();
    let (commands, summary) = replay_scene(&robot, &log, &track, "/replay").unwrap();
    let built_s = started.elapsed().as_secs_f64();
    let bytes: usize = commands.iter().map(|c| c.to_bytes().len()).sum();

    // The visuals in link order, as the scene names them.
    let mut visuals = Vec::new();
    for link in &robot.links {
        for v in &link.visuals {
            visuals.push((link.name.clone(), v));
        }
    }
    assert_eq!(visuals.len(), 41);
    let mesh_objects: Vec<&Value> = commands
        .iter()
        .filter(|c| text(c, "type") == Some("set_object"))
        .filter(|c| {
            get(c, "object")
                .and_then(|o| get(o, "geometries"))
                .is_some_and(|g| match g {
                    Value::Array(a) => a
                        .iter()
                        .any(|g| text(g, "type") == Some("_meshfile_geometry")),
                    _ => false,
                })
        })
        .collect();
    // Exactly one set_object per visual mesh: sent once, not per frame.
    assert_eq!(mesh_objects.len(), 41);
    let mut stretched = 0;
    for (c, (link, visual)) in mesh_objects.iter().zip(&visuals) {
        let path = text(c, "path").unwrap();
        assert!(
            path.contains(&format!("/{link}/visual")),
            "{path} for {link}"
        );
        let object = get(c, "object").unwrap();
        let Some(Value::Array(geometries)) = get(object, "geometries") else {
            panic!("geometries")
        };
        let Some(Value::Ext(_, stl)) = get(&geometries[0], "data") else {
            panic!("STL bytes")
        };
        let sent =
            TriMesh::from_stl_reader(&mut Cursor::new(stl), std::path::Path::new(path)).unwrap();
        let expected = geometry_mesh(&visual.geometry).unwrap();
        let (a, b) = (
            sent.bounding_box().unwrap(),
            expected.bounding_box().unwrap(),
        );
        // STL stores f32: 1e-6 m on parts a few decimetres across.
        assert!(
            (a.min - b.min).norm() < 1e-6 && (a.max - b.max).norm() < 1e-6,
            "{path}"
        );
        if let Geometry::Mesh { stretches, .. } = &visual.geometry
            && !stretches.is_empty()
        {
            stretched += 1;
        }
        // The URDF's colour (0.5 grey) on a lit material.
        let Some(Value::Array(materials)) = get(object, "materials") else {
            panic!("materials")
        };
        assert!(
            matches!(get(&materials[0], "color"), Some(Value::Int(0x808080))),
            "{path}"
        );
    }
    assert!(
        stretched >= 4,
        "forearms and ankles show their stretch ({stretched})"
    );
    // No geometry in the animation: set_animation carries keyframes only.
    let animation = commands
        .iter()
        .find(|c| text(c, "type") == Some("set_animation"))
        .unwrap();
    assert!(animation.to_bytes().len() < bytes / 4);
    assert_eq!(summary.frames, 91);
    eprintln!(
        "public model scene, 3 s hover: {:.2} MB in {} commands, built in {built_s:.2} s",
        bytes as f64 / 1e6,
        commands.len()
    );
}

/// The visual mesh the scene sends for `link` (its STL bytes decoded).
fn sent_mesh(commands: &[Value], link: &str) -> TriMesh {
    let command = commands
        .iter()
        .filter(|c| text(c, "type") == Some("set_object"))
        .find(|c| text(c, "path").is_some_and(|p| p.contains(&format!("/{link}/visual"))))
        .unwrap_or_else(|| panic!("no visual object for {link}"));
    let object = get(command, "object").unwrap();
    let Some(Value::Array(geometries)) = get(object, "geometries") else {
        panic!("geometries")
    };
    assert_eq!(text(&geometries[0], "type"), Some("_meshfile_geometry"));
    let Some(Value::Ext(_, stl)) = get(&geometries[0], "data") else {
        panic!("STL bytes")
    };
    TriMesh::from_stl_reader(&mut Cursor::new(stl), std::path::Path::new(link)).unwrap()
}

/// The public model with its left forearm mesh as a COLLADA file made here from the STL: the
/// same part in millimetres (`<unit meter="0.001">`), its coordinates written in the frame of a
/// turned and shifted node inside a shifted parent node, so that only a reader applying the unit
/// and both node transforms in the right order puts it back where the STL has it.
#[test]
fn a_dae_visual_is_placed_scaled_and_stretched_like_its_stl() {
    let tmp = tempfile::tempdir().unwrap();
    let urdf = jc_testkit::copy_reference_model(tmp.path());
    let stl_name = "sim_icub3_l_elbow_prosup.stl";
    let meshes = tmp.path().join("iRonCub-Mk3/iRonCub/meshes/stl");
    let part = TriMesh::read(&meshes.join(stl_name)).unwrap(); // millimetres

    let parent = Vector3::new(5.0, -2.5, 12.0); // mm
    let node = Isometry3::from_parts(
        Translation3::new(30.0, -7.0, 40.0),
        UnitQuaternion::from_euler_angles(0.4, -0.3, 1.1),
    );
    // Written coordinates x with parent + node · x = the STL's vertex.
    let positions: Vec<[f64; 3]> = part
        .vertices
        .iter()
        .map(|v| {
            let x = node.inverse_transform_point(&Point3::from(v - parent));
            [x.x, x.y, x.z]
        })
        .collect();
    let mut matrix = [0.0; 16];
    let m = node.to_homogeneous();
    for (k, value) in matrix.iter_mut().enumerate() {
        *value = m[(k / 4, k % 4)];
    }
    let dae = jc_testkit::dae_document(
        &positions,
        &part.triangles,
        0.001,
        [parent.x, parent.y, parent.z],
        matrix,
    );
    let dae_path = meshes.join("sim_icub3_l_elbow_prosup.dae");
    std::fs::write(&dae_path, &dae).unwrap();
    // The DAE carries its unit, so the URDF's 0.001 scale becomes 1.
    let text_urdf = std::fs::read_to_string(&urdf).unwrap();
    let stl_ref = format!("{stl_name}\" scale=\"0.001 0.001 0.001\"");
    assert_eq!(
        text_urdf.matches(&stl_ref).count(),
        2,
        "visual and collision"
    );
    std::fs::write(
        &urdf,
        text_urdf.replace(&stl_ref, "sim_icub3_l_elbow_prosup.dae\" scale=\"1 1 1\""),
    )
    .unwrap();

    let source = RobotSource {
        model: ModelSource::Urdf {
            path: urdf.clone(),
            package_root: Some(tmp.path().to_path_buf()),
        },
        variation: None,
    };
    let with_dae = Workbench::build(&source).unwrap();
    // The record hashes the DAE as one of the model's meshes.
    let dae_digest = with_dae
        .record()
        .files
        .iter()
        .find(|f| f.path.ends_with("sim_icub3_l_elbow_prosup.dae"))
        .expect("the DAE is in the robot record");
    assert_eq!(dae_digest.role, "mesh");

    // forearm +40 mm: the strut is cut at z = -80 mm and its clamp end moves 40 mm down.
    let params = DesignParams::from_values([0.0, 0.0, 0.0, 40.0, 0.0, 0.0, 0.0, 0.0]);
    let track = Track::builtin("short").unwrap();
    let scene_of = |bench: &Workbench, p: &DesignParams| {
        let robot = bench.realise(p).unwrap();
        let log = hover_log(bench, 11);
        replay_scene(&robot, &log, &track, "/replay").map(|(commands, _)| commands)
    };
    let stl_bench = public_model();
    let dae_sent = sent_mesh(&scene_of(&with_dae, &params).unwrap(), "l_elbow_1");
    let stl_sent = sent_mesh(&scene_of(&stl_bench, &params).unwrap(), "l_elbow_1");
    let base_sent = sent_mesh(
        &scene_of(&stl_bench, &DesignParams::from_values([0.0; 8])).unwrap(),
        "l_elbow_1",
    );
    let (dae_box, stl_box, base_box) = (
        dae_sent.bounding_box().unwrap(),
        stl_sent.bounding_box().unwrap(),
        base_sent.bounding_box().unwrap(),
    );
    // Both go through f32 (the DAE's parser, the STL file and the scene's STL): 1e-6 m on a
    // part 0.2 m long. Misreading the unit or the node order would be off by centimetres or more.
    assert!(
        (dae_box.min - stl_box.min).norm() < 1e-6 && (dae_box.max - stl_box.max).norm() < 1e-6,
        "DAE {:?}..{:?} vs STL {:?}..{:?}",
        dae_box.min,
        dae_box.max,
        stl_box.min,
        stl_box.max
    );
    assert_eq!(dae_sent.triangles.len(), stl_sent.triangles.len());
    // The stretch shows: the clamp end sits 40 mm lower than on the base design.
    let drop_m = base_box.min.z - dae_box.min.z;
    assert!((drop_m - 0.040).abs() < 1e-6, "bottom moved {drop_m} m");
    eprintln!(
        "l_elbow_1 from DAE: {} triangles, {:?}..{:?} m",
        dae_sent.triangles.len(),
        dae_box.min,
        dae_box.max
    );

    // A malformed DAE: the replay refuses it, naming the link and the file.
    std::fs::write(&dae_path, &dae[..dae.len() / 2]).unwrap();
    let broken = Workbench::build(&source).unwrap();
    let e = scene_of(&broken, &params).unwrap_err().to_string();
    assert!(
        e.contains("l_elbow_1")
            && e.contains("sim_icub3_l_elbow_prosup.dae")
            && e.contains("not XML"),
        "{e}"
    );
    // And the study's record of the good file no longer matches, naming the DAE.
    let e = Workbench::from_record(with_dae.record())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("sim_icub3_l_elbow_prosup.dae") && e.contains("changed"),
        "{e}"
    );
}
