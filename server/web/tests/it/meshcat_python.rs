//! Our meshcat commands against meshcat-python 0.3.2's for the same input: each command is
//! built both ways, decoded with u-msgpack and compared structurally (tests/meshcat_reference.py).

use jc_model::primitives::box_mesh;
use jc_testkit::Python;
use jc_web::meshcat::Value;
use jc_web::meshcat::animation::{Animation, Clip, Track, TrackKind};
use jc_web::meshcat::commands::{
    column_major, delete, frame, set_animation, set_object, set_property, set_transform,
};
use jc_web::meshcat::scene::xyzw;
use jc_web::meshcat::three::{self, IDENTITY, MaterialKind, MeshFormat, ObjectKind};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use serde_json::{Value as Json, json};

const HELPER: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/meshcat_reference.py");

fn row_major(pose: &Isometry3<f64>) -> Vec<f64> {
    let m = pose.to_homogeneous();
    (0..4)
        .flat_map(|r| (0..4).map(move |c| m[(r, c)]))
        .collect()
}

fn uuids(path: &str) -> (String, String, String) {
    (
        format!("{path}/obj"),
        format!("{path}#geometry"),
        format!("{path}#material"),
    )
}

/// Our framed commands and the plain-data cases describing them.
fn commands() -> (Vec<Value>, Vec<Json>) {
    let mut ours = Vec::new();
    let mut cases = Vec::new();

    // A triangle mesh (a box) with a translucent Phong material.
    let mesh = box_mesh(&Vector3::new(0.1, 0.2, 0.3)).unwrap();
    let path = "/replay/robot/chest/v0";
    let (o, gm, m) = uuids(path);
    ours.push(set_object(
        path,
        three::object(
            &o,
            ObjectKind::Mesh,
            three::triangle_mesh(&gm, &mesh),
            three::material(&m, MaterialKind::MeshPhong, 0xff8000, 0.5, 1.0),
            IDENTITY,
        ),
    ));
    cases.push(json!({
        "kind": "mesh", "path": path, "uuids": {"object": o, "geometry": gm, "material": m},
        "vertices": mesh.vertices.iter().map(|v| [v.x, v.y, v.z]).collect::<Vec<_>>(),
        "faces": mesh.triangles, "material": "MeshPhongMaterial", "color": 0xff8000,
        "opacity": 0.5, "linewidth": 1.0,
    }));

    // The same box as an STL file.
    let mut stl = std::io::Cursor::new(Vec::new());
    mesh.write_stl_to(&mut stl).unwrap();
    let stl = stl.into_inner();
    let path = "/replay/robot/head/v1";
    let (o, gm, m) = uuids(path);
    ours.push(set_object(
        path,
        three::object(
            &o,
            ObjectKind::Mesh,
            three::mesh_file(&gm, MeshFormat::Stl, stl.clone()),
            three::material(&m, MaterialKind::MeshBasic, 0x102030, 1.0, 1.0),
            IDENTITY,
        ),
    ));
    cases.push(json!({
        "kind": "stl", "path": path, "uuids": {"object": o, "geometry": gm, "material": m},
        "stl_b64": base64(&stl), "material": "MeshBasicMaterial", "color": 0x102030,
        "opacity": 1.0, "linewidth": 1.0,
    }));

    // A polyline.
    let points: Vec<[f64; 3]> = (0..40)
        .map(|k| {
            let t = k as f64 * 0.1;
            [t.cos(), t.sin(), 0.05 * t]
        })
        .collect();
    let path = "/replay/reference";
    let (o, gm, m) = uuids(path);
    ours.push(set_object(
        path,
        three::object(
            &o,
            ObjectKind::Line,
            three::points(&gm, &points),
            three::material(&m, MaterialKind::LineBasic, 0x1e64ff, 1.0, 2.0),
            IDENTITY,
        ),
    ));
    cases.push(json!({
        "kind": "line", "path": path, "uuids": {"object": o, "geometry": gm, "material": m},
        "points": points, "material": "LineBasicMaterial", "color": 0x1e64ff,
        "opacity": 1.0, "linewidth": 2.0,
    }));

    // A transform with rotation and translation (column-major order is the point).
    let pose = Isometry3::from_parts(
        Translation3::new(0.3, -1.2, 2.5),
        UnitQuaternion::from_euler_angles(0.3, -0.7, 2.1),
    );
    ours.push(set_transform("/replay/robot/chest", column_major(&pose)));
    cases.push(json!({"kind": "transform", "path": "/replay/robot/chest",
        "matrix_row_major": row_major(&pose)}));

    // A property, a delete.
    ours.push(set_property(
        "/Cameras/default/rotated/<object>",
        "position",
        Value::f64s([3.0, 1.5, -0.25]),
    ));
    cases.push(
        json!({"kind": "property", "path": "/Cameras/default/rotated/<object>",
        "property": "position", "value": [3.0, 1.5, -0.25]}),
    );
    ours.push(set_property("/Grid", "visible", Value::Bool(false)));
    cases.push(json!({"kind": "property", "path": "/Grid", "property": "visible", "value": false}));
    ours.push(delete("/replay"));
    cases.push(json!({"kind": "delete", "path": "/replay"}));

    // An animation: two nodes, 20 frames of moving poses, one with a scale track. Rotations
    // sweep through w < 0 so the quaternion sign convention is exercised.
    let fps = 30.0;
    let mut animation = Animation::default();
    let mut clip_cases = Vec::new();
    for (n, path) in ["/replay/robot/chest", "/replay/plumes/jet"]
        .iter()
        .enumerate()
    {
        let mut position = Track::new("position", TrackKind::Vector3);
        let mut quaternion = Track::new("quaternion", TrackKind::Quaternion);
        let mut scale = Track::new("scale", TrackKind::Vector3);
        let mut keys = Vec::new();
        for f in 0..20 {
            let a = 0.4 * f as f64;
            let pose = Isometry3::from_parts(
                Translation3::new(0.1 * f as f64, -0.05 * f as f64, 1.0 + 0.01 * f as f64),
                UnitQuaternion::from_euler_angles(0.2 * a, -0.1 * a, a),
            );
            let frame = f as f64;
            position
                .keys
                .push((frame, pose.translation.vector.as_slice().to_vec()));
            quaternion.keys.push((frame, xyzw(&pose.rotation)));
            let mut key = json!({"frame": frame, "matrix_row_major": row_major(&pose)});
            if n == 1 {
                let s = vec![1.0, 1.0, 0.2 + 0.01 * f as f64];
                scale.keys.push((frame, s.clone()));
                key["scale"] = json!(s);
            }
            keys.push(key);
        }
        let mut tracks = vec![position, quaternion];
        if n == 1 {
            tracks.push(scale);
        }
        animation.clips.push((
            path.to_string(),
            Clip {
                fps,
                name: "default".into(),
                tracks,
            },
        ));
        clip_cases.push(json!({"path": path, "fps": fps, "keys": keys}));
    }
    ours.push(set_animation(animation.lower(), false, 1));
    cases.push(json!({"kind": "animation", "clips": clip_cases, "play": false, "repetitions": 1}));
    (ours, cases)
}

fn base64(bytes: &[u8]) -> String {
    const ABC: &[u8] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::new();
    for chunk in bytes.chunks(3) {
        let b = [
            chunk[0],
            *chunk.get(1).unwrap_or(&0),
            *chunk.get(2).unwrap_or(&0),
        ];
        let n = (b[0] as u32) << 16 | (b[1] as u32) << 8 | b[2] as u32;
        for k in 0..4 {
            if k <= chunk.len() {
                out.push(ABC[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

#[test]
fn commands_match_meshcat_python() {
    let (ours, cases) = commands();
    let dir = tempfile::tempdir().unwrap();
    let frames = dir.path().join("frames.bin");
    std::fs::write(&frames, frame(&ours)).unwrap();
    let spec = dir.path().join("spec.json");
    std::fs::write(&spec, json!({"frames": frames, "cases": cases}).to_string()).unwrap();
    let reply: Json = Python::new(HELPER, "meshcat and u-msgpack-python")
        .arg(&spec)
        .json();
    let results = reply["results"].as_array().unwrap();
    assert_eq!(results.len(), cases.len());
    for r in results {
        eprintln!(
            "case {} {}: equal {} ({} bytes ours, {} bytes meshcat-python) {}",
            r["case"], r["kind"], r["equal"], r["bytes_ours"], r["bytes_theirs"], r["diff"]
        );
    }
    let failed: Vec<&Json> = results.iter().filter(|r| r["equal"] != true).collect();
    assert!(failed.is_empty(), "differences: {failed:?}");
}

#[test]
fn base64_helper_is_standard() {
    assert_eq!(base64(b""), "");
    assert_eq!(base64(b"f"), "Zg==");
    assert_eq!(base64(b"fo"), "Zm8=");
    assert_eq!(base64(b"foo"), "Zm9v");
    assert_eq!(base64(b"foobar"), "Zm9vYmFy");
}
