//! The replay scene of a design of the public iRonCub-Mk3 URDF (read from ../shared/reference):
//! every visual is the model's own mesh after the design's stretches, in the URDF's colour,
//! sent once per scene (the animation moves nodes, never resends geometry).

use std::io::Cursor;
use std::time::Instant;

use jc_design::{ModelSource, RobotSource, Workbench};
use jc_flight::flight::{FlightLog, LogSample};
use jc_flight::trajectory::Track;
use jc_model::mesh::TriMesh;
use jc_model::primitives::geometry_mesh;
use jc_model::{DesignParams, Geometry};
use jc_web::meshcat::Value;
use jc_web::meshcat::scene::replay_scene;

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
