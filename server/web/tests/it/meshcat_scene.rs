//! The replay of a real study evaluation (short track, FlightEvaluator): the scene's link
//! placement, plumes, paths and animation, decoded with u-msgpack (tests/meshcat_inspect.py),
//! and the `/replay` and `/scene` endpoints over HTTP, including their errors.

use std::io::{Read, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::sync::atomic::AtomicBool;

use jc_model::kinematics::{Posture, link_poses, whole_body};
use jc_store::{EvaluationRow, RunnerLock, Store};
use jc_study::{FlightEvaluator, Overrides, Preset, StudyConfig, create_study, run_study};
use jc_testkit::Python;
use jc_web::api::replay::{ReplayCache, flight, replay_json, scene_frames};
use jc_web::meshcat::scene::{PLUME_M_PER_N, SCENE_FPS, replay_scene};
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use serde_json::Value as Json;

use crate::common;

const INSPECT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/meshcat_inspect.py");

struct Fixture {
    _dir: tempfile::TempDir,
    db: PathBuf,
    /// Shared by the tests, as a server's is by its requests.
    replays: ReplayCache,
    study: i64,
    /// A second study with no evaluations.
    empty_study: i64,
    evaluations: Vec<EvaluationRow>,
}

/// One small real study (K = 3, population 4, one generation, short track), flown once.
fn fixture() -> &'static Fixture {
    static FIXTURE: OnceLock<Fixture> = OnceLock::new();
    FIXTURE.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let db = dir.path().join("studies.db");
        let config = StudyConfig::from_preset(
            Preset::Paper50,
            &Overrides {
                k: Some(3),
                population: Some(4),
                generations: Some(1),
                design_count: Some(50),
                track: Some("short".into()),
                ..Overrides::default()
            },
        )
        .unwrap();
        let mut store = Store::open(&db).unwrap();
        let study = create_study(&mut store, &config, &jc_design::Workbench::builtin()).unwrap();
        let empty_study =
            create_study(&mut store, &config, &jc_design::Workbench::builtin()).unwrap();
        {
            let lock = RunnerLock::acquire(&db).unwrap();
            let evaluator =
                FlightEvaluator::new(&config, &jc_design::Workbench::builtin()).unwrap();
            run_study(
                &mut store,
                &lock,
                study,
                &evaluator,
                &AtomicBool::new(false),
                &mut |_| {},
            )
            .unwrap();
        }
        let evaluations = store.evaluations(study).unwrap();
        assert!(!evaluations.is_empty());
        Fixture {
            _dir: dir,
            db,
            replays: ReplayCache::new(),
            study,
            empty_study,
            evaluations,
        }
    })
}

/// A feasible evaluation (a flight that ran the whole track).
fn feasible(f: &Fixture) -> &EvaluationRow {
    f.evaluations
        .iter()
        .find(|e| e.feasible)
        .expect("the small study has a feasible flight")
}

fn inspect(frames: &[u8]) -> Json {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("scene.bin");
    std::fs::write(&path, frames).unwrap();
    Python::new(INSPECT, "u-msgpack-python").arg(&path).json()
}

fn vec3(v: &Json) -> Vector3<f64> {
    Vector3::new(
        v[0].as_f64().unwrap(),
        v[1].as_f64().unwrap(),
        v[2].as_f64().unwrap(),
    )
}

fn clip<'a>(scene: &'a Json, path: &str) -> Option<&'a Json> {
    scene["clips"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["path"] == path)
}

/// A node's own transform at the first frame, as the viewer sets it: its `set_transform`
/// matrix (column-major), with the animation's first `.position` / `.quaternion` (x, y, z, w)
/// on top where the node is animated.
fn local_pose(scene: &Json, path: &str) -> Isometry3<f64> {
    let mut pose = match scene["transforms"].get(path) {
        Some(m) => {
            let m: Vec<f64> = m
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect();
            let m = nalgebra::Matrix4::from_column_slice(&m);
            let r = nalgebra::Rotation3::from_matrix(&m.fixed_view::<3, 3>(0, 0).into_owned());
            Isometry3::from_parts(
                Translation3::new(m[(0, 3)], m[(1, 3)], m[(2, 3)]),
                UnitQuaternion::from_rotation_matrix(&r),
            )
        }
        None => Isometry3::identity(),
    };
    if let Some(c) = clip(scene, path) {
        if let Some(p) = c["first"].get(".position") {
            pose.translation = Translation3::from(vec3(p));
        }
        if let Some(q) = c["first"].get(".quaternion") {
            let q = Quaternion::new(
                q[3].as_f64().unwrap(),
                q[0].as_f64().unwrap(),
                q[1].as_f64().unwrap(),
                q[2].as_f64().unwrap(),
            );
            pose.rotation = UnitQuaternion::from_quaternion(q);
        }
    }
    pose
}

/// World pose of a scene node: its own transform composed with all its ancestors' under `root`.
fn world_pose(scene: &Json, root: &str, path: &str) -> Isometry3<f64> {
    let rest = path.strip_prefix(root).unwrap();
    let mut pose = Isometry3::identity();
    let mut at = root.to_string();
    for segment in rest.split('/').filter(|s| !s.is_empty()) {
        at = format!("{at}/{segment}");
        pose *= local_pose(scene, &at);
    }
    pose
}

/// Scene paths of the robot's link nodes: nested along the tree (the scene's convention).
fn node_paths(robot: &jc_model::Robot, prefix: &str) -> Vec<String> {
    let mut paths: Vec<String> = Vec::new();
    for (l, link) in robot.links.iter().enumerate() {
        paths.push(match robot.parent_joint(l) {
            None => format!("{prefix}/robot/{}", link.name),
            Some(j) => format!("{}/{}", paths[j.parent], link.name),
        });
    }
    paths
}

#[test]
fn scene_places_the_robot_plumes_and_paths() {
    let f = fixture();
    let e = feasible(f);
    let fl = flight(&f.replays, &f.db, f.study, e.id).unwrap();
    let log = &fl.log;
    let robot = &fl.robot;
    assert!(log.samples.len() > 100, "{} samples", log.samples.len());
    let frames = scene_frames(&f.replays, &f.db, f.study, e.id, "/replay").unwrap();
    let scene = inspect(&frames);
    eprintln!(
        "scene: {} commands, {} objects, {} clips, {} bytes, {} samples",
        scene["commands"].as_array().unwrap().len(),
        scene["objects"].as_array().unwrap().len(),
        scene["clips"].as_array().unwrap().len(),
        scene["bytes"],
        log.samples.len()
    );

    // The first command clears the prefix; the animation is loaded paused, once.
    assert_eq!(scene["commands"][0]["type"], "delete");
    assert_eq!(scene["commands"][0]["path"], "/replay");
    assert_eq!(scene["options"]["play"], false);
    assert_eq!(scene["options"]["repetitions"], 1);

    // One object per link visual, each under its link's node.
    let visuals: usize = robot.links.iter().map(|l| l.visuals.len()).sum();
    let robot_objects: Vec<&Json> = scene["objects"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|o| o["path"].as_str().unwrap().starts_with("/replay/robot/"))
        .filter(|o| !o["path"].as_str().unwrap().ends_with("/plume"))
        .collect();
    assert_eq!(robot_objects.len(), visuals);
    assert!(
        robot_objects
            .iter()
            .all(|o| o["path"].as_str().unwrap().contains("/visual"))
    );
    assert!(
        robot_objects
            .iter()
            .all(|o| o["vertices"].as_u64().unwrap() >= 8)
    );

    // The animation lasts the flight and has one key per kept sample (≥ SCENE_FPS − 1 per s).
    let duration = log.samples.last().unwrap().time_s - log.samples[0].time_s;
    let paths = node_paths(robot, "/replay");
    let chest_path = &paths[robot.link_index("chest").unwrap()];
    let chest = clip(&scene, chest_path).expect("the chest turns with the torso joints");
    assert!((chest["duration_s"].as_f64().unwrap() - duration).abs() < 1e-3);
    let keys = chest["keys"].as_u64().unwrap() as f64;
    assert!(
        keys >= (SCENE_FPS - 1.0) * duration && keys <= 51.0 * duration + 2.0,
        "{keys} keys for {duration} s"
    );

    // Link placement at t0: the pose the scene starts each link at makes the robot's CoM
    // land on the logged CoM (an independent check of the root-pose and joint conventions),
    // feet below the chest, head above it.
    let s0 = &log.samples[0];
    let [w, x, y, z] = s0.base_quat_wxyz;
    let root = Isometry3::from_parts(
        Translation3::from(Vector3::from(s0.base_position_m)),
        UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z)),
    );
    let posture: Posture = log
        .joint_names
        .iter()
        .cloned()
        .zip(s0.joint_positions_rad.iter().copied())
        .collect();
    let com = whole_body(robot, &root, &posture).com_m;
    assert!(
        (com - Vector3::from(s0.com_m)).norm() < 1e-6,
        "CoM from link poses {com:?} vs logged {:?}",
        s0.com_m
    );
    let poses = link_poses(robot, &root, &posture);
    // Every link node, composed as the viewer composes the nested nodes, sits at its pose.
    for (l, path) in paths.iter().enumerate() {
        let scene_pose = world_pose(&scene, "", path);
        let ours = poses[l];
        assert!(
            (scene_pose.translation.vector - ours.translation.vector).norm() < 1e-5,
            "{path}"
        );
        assert!(
            scene_pose.rotation.angle_to(&ours.rotation) < 1e-5,
            "{path}"
        );
    }
    let at = |name: &str| world_pose(&scene, "", &paths[robot.link_index(name).unwrap()]);
    let chest_z = at("chest").translation.z;
    assert!(at("head").translation.z > chest_z + 0.1);
    for sole in &robot.soles {
        // Sole frames carry no visual; the foot link above them does.
        let foot = robot
            .joints
            .iter()
            .find(|j| robot.links[j.child].name == *sole)
            .unwrap();
        let foot_link = &robot.links[foot.parent].name;
        assert!(
            at(foot_link).translation.z < chest_z - 0.6,
            "{foot_link} at {} vs chest {chest_z}",
            at(foot_link).translation.z
        );
    }

    // Plumes: start at each jet frame, point down (exhaust along the frame's +z while
    // hovering), length proportional to the thrust.
    for (j, jet) in robot.jets.iter().enumerate() {
        let plume = format!("{}/plume", paths[robot.link_index(jet).unwrap()]);
        let c = clip(&scene, &plume).unwrap();
        let pose = world_pose(&scene, "", &plume);
        let jet_pose = poses[robot.link_index(jet).unwrap()];
        assert!((pose.translation.vector - jet_pose.translation.vector).norm() < 1e-5);
        let exhaust = pose.rotation * Vector3::z();
        assert!(exhaust.z < -0.8, "{jet} plume points {exhaust:?}");
        let length = c["first"][".scale"][2].as_f64().unwrap();
        let expected = s0.thrusts_n[j] * PLUME_M_PER_N;
        assert!(
            (length - expected).abs() < 1e-5 * expected.max(1.0),
            "{jet}: {length} vs {expected}"
        );
        assert!(
            expected > 0.1,
            "{jet} thrust {} N at hover",
            s0.thrusts_n[j]
        );
    }

    // The reference line is the path the MPC tracked: it passes through every logged reference.
    let reference = scene["objects"]
        .as_array()
        .unwrap()
        .iter()
        .find(|o| o["path"] == "/replay/reference")
        .unwrap();
    assert_eq!(reference["type"], "Line");
    for s in log.samples.iter().step_by(25) {
        let p = fl.track.sample(s.time_s).0;
        assert!(
            (p - Vector3::from(s.com_ref_m)).norm() < 1e-9,
            "reference at {} s",
            s.time_s
        );
    }
    let waypoints = fl.track.spec().waypoints.len();
    let spheres = scene["objects"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|o| {
            o["path"]
                .as_str()
                .unwrap()
                .starts_with("/replay/waypoints/")
        })
        .count();
    assert_eq!(spheres, waypoints);

    // The CoM marker ends where the flight ended.
    let com_clip = clip(&scene, "/replay/com").unwrap();
    let end = vec3(&com_clip["last"][".position"]);
    assert!((end - Vector3::from(log.samples.last().unwrap().com_m)).norm() < 1e-5);
    // The short track flies 2 m forward and 1 m up; a feasible flight follows it that way.
    assert!(end.x > 0.5 && end.z > 0.3, "flight ended at {end:?}");
}

#[test]
fn prefixes_move_the_whole_scene() {
    let f = fixture();
    let e = feasible(f);
    let scene = inspect(&scene_frames(&f.replays, &f.db, f.study, e.id, "/ghost/1").unwrap());
    for c in scene["commands"].as_array().unwrap() {
        let path = c["path"].as_str().unwrap();
        let global = path.is_empty() || path.starts_with("/Cameras/") || path == "/Grid";
        assert!(path.starts_with("/ghost/1") || global, "{path}");
    }
    assert!(
        scene["clips"]
            .as_array()
            .unwrap()
            .iter()
            .all(|c| c["path"].as_str().unwrap().starts_with("/ghost/1/"))
    );
    // Encoded once per prefix: a second request gets the cached bytes.
    let again = scene_frames(&f.replays, &f.db, f.study, e.id, "/ghost/1").unwrap();
    let first = scene_frames(&f.replays, &f.db, f.study, e.id, "/ghost/1").unwrap();
    assert_eq!(again.as_ptr(), first.as_ptr());
    // Same flight, same commands: only the paths differ.
    let plain = inspect(&scene_frames(&f.replays, &f.db, f.study, e.id, "/replay").unwrap());
    assert_eq!(
        plain["commands"].as_array().unwrap().len(),
        scene["commands"].as_array().unwrap().len()
    );
}

#[test]
fn empty_logs_and_bad_prefixes_are_errors() {
    let f = fixture();
    let fl = flight(&f.replays, &f.db, f.study, feasible(f).id).unwrap();
    let mut empty = fl.log.clone();
    empty.samples.clear();
    let err = replay_scene(&fl.robot, &empty, &fl.track, "/replay").unwrap_err();
    assert!(err.to_string().contains("no samples"), "{err}");
    let mut short = fl.log.clone();
    short.samples[3].joint_positions_rad.pop();
    let err = replay_scene(&fl.robot, &short, &fl.track, "/replay").unwrap_err();
    assert!(err.to_string().contains("joint positions"), "{err}");
    let err = scene_frames(&f.replays, &f.db, f.study, feasible(f).id, "/Lights/x").unwrap_err();
    assert_eq!(err.status.as_u16(), 400);
    assert_eq!(err.field.as_deref(), Some("prefix"));
}

#[test]
fn replay_json_carries_the_time_series() {
    let f = fixture();
    let e = feasible(f);
    let json: Json =
        serde_json::from_slice(&replay_json(&f.replays, &f.db, f.study, e.id).unwrap()).unwrap();
    let fl = flight(&f.replays, &f.db, f.study, e.id).unwrap();
    assert_eq!(json["evaluation_id"], e.id);
    assert_eq!(json["design_id"], e.design_id);
    assert_eq!(json["jets"].as_array().unwrap().len(), 4);
    let samples = json["samples"].as_array().unwrap();
    assert_eq!(samples.len(), fl.log.samples.len());
    let s = &samples[samples.len() / 2];
    for key in ["time_s", "com_m", "com_ref_m", "thrusts_n", "throttles_pct"] {
        assert!(!s[key].is_null(), "sample lacks {key}");
    }
    assert_eq!(s["thrusts_n"].as_array().unwrap().len(), 4);
    let reference = json["track"]["reference"].as_array().unwrap();
    let last = reference.last().unwrap();
    assert!((last[0].as_f64().unwrap() - 15.0).abs() < 1e-9);
    assert!(
        (vec3(&Json::from(&last.as_array().unwrap()[1..])) - Vector3::new(2.0, 0.0, 1.0)).norm()
            < 1e-9
    );
    assert_eq!(json["track"]["waypoints"].as_array().unwrap().len(), 5);
    assert!((json["duration_s"].as_f64().unwrap() - 15.0).abs() < 0.05);
}

/// A plain HTTP/1.1 GET against the real server; returns (status, content type, body).
fn get(addr: &std::net::SocketAddr, path: &str) -> (u16, String, Vec<u8>) {
    let mut stream = TcpStream::connect(addr).unwrap();
    write!(
        stream,
        "GET {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n"
    )
    .unwrap();
    let mut raw = Vec::new();
    stream.read_to_end(&mut raw).unwrap();
    let split = raw.windows(4).position(|w| w == b"\r\n\r\n").unwrap();
    let head = String::from_utf8_lossy(&raw[..split]).to_string();
    let status = head[9..12].parse().unwrap();
    let content_type = head
        .lines()
        .find_map(|l| {
            l.to_ascii_lowercase()
                .strip_prefix("content-type:")
                .map(|v| v.trim().to_string())
        })
        .unwrap_or_default();
    let mut body = raw[split + 4..].to_vec();
    if head
        .to_ascii_lowercase()
        .contains("transfer-encoding: chunked")
    {
        body = dechunk(&body);
    }
    (status, content_type, body)
}

fn dechunk(mut data: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    loop {
        let line_end = data.windows(2).position(|w| w == b"\r\n").unwrap();
        let size =
            usize::from_str_radix(std::str::from_utf8(&data[..line_end]).unwrap().trim(), 16)
                .unwrap();
        if size == 0 {
            return out;
        }
        out.extend_from_slice(&data[line_end + 2..line_end + 2 + size]);
        data = &data[line_end + 2 + size + 2..];
    }
}

/// Serves the replay routes of a server on the fixture's database on a loopback port.
fn serve(db: &Path) -> std::net::SocketAddr {
    let server = common::server(db.parent().unwrap()).start();
    assert_eq!(server.state.db_path, db);
    common::serve_on_loopback(jc_web::api::replay::router().with_state(server.state))
}

#[test]
fn endpoints_serve_the_replay_and_name_bad_input() {
    let f = fixture();
    let e = feasible(f);
    let addr = serve(&f.db);
    let base = format!("/api/studies/{}/evaluations/{}", f.study, e.id);

    let (status, ct, body) = get(&addr, &format!("{base}/scene?prefix=/pinned/1"));
    assert_eq!(status, 200);
    assert_eq!(ct, "application/octet-stream");
    let scene = inspect(&body);
    assert_eq!(scene["commands"][0]["path"], "/pinned/1");

    let (status, ct, body) = get(&addr, &format!("{base}/replay"));
    assert_eq!(status, 200);
    assert_eq!(ct, "application/json");
    let json: Json = serde_json::from_slice(&body).unwrap();
    assert_eq!(json["evaluation_id"], e.id);

    let error = |path: &str, status: u16, field: &str| {
        let (s, ct, body) = get(&addr, path);
        assert_eq!(s, status, "{path}: {}", String::from_utf8_lossy(&body));
        assert_eq!(ct, "application/json", "{path}");
        let json: Json = serde_json::from_slice(&body).unwrap();
        assert_eq!(json["field"], field, "{path}: {json}");
        assert!(json["error"].as_str().unwrap().len() > 5, "{path}: {json}");
        json
    };
    error(
        &format!("/api/studies/9999/evaluations/{}/scene", e.id),
        404,
        "id",
    );
    error(
        &format!("/api/studies/{}/evaluations/99999/replay", f.study),
        404,
        "evaluation_id",
    );
    let other = error(
        &format!("/api/studies/{}/evaluations/{}/replay", f.empty_study, e.id),
        404,
        "evaluation_id",
    );
    assert!(
        other["error"]
            .as_str()
            .unwrap()
            .contains(&format!("belongs to study {}", f.study))
    );
    error(
        &format!("/api/studies/abc/evaluations/{}/scene", e.id),
        400,
        "id",
    );
    error(
        &format!("/api/studies/{}/evaluations/-3/scene", f.study),
        400,
        "evaluation_id",
    );
    error(&format!("{base}/scene?prefix=relative"), 400, "prefix");
    error(&format!("{base}/scene?prefix=/Cameras/x"), 400, "prefix");
}
