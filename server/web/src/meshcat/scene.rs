//! The replay scene of one flight as meshcat commands: the realised robot's link visuals, the
//! reference path and waypoints, the flown CoM trail, a plume per jet scaled by its thrust, a
//! camera preset, and one animation clip set that moves it all over the flight.
//!
//! Layout under the scene prefix `P` (so two replays can share a viewer): the robot's links
//! as nested nodes along the kinematic tree, `P/robot/root_link/<child>/<grandchild>/...`, each
//! with its visuals `.../visual<k>` and, on jets, `.../plume`; `P/reference`,
//! `P/waypoints/w<k>`, `P/com_trail` and the animated CoM marker `P/com`.

use std::io::Cursor;

use jc_flight::{FlightLog, Track};
use jc_model::kinematics::{Posture, link_poses};
use jc_model::primitives::{ROUND_SEGMENTS, frustum_mesh, geometry_mesh, sphere_mesh};
use jc_model::robot::{Geometry, JointKind, Robot};
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use thiserror::Error;

use super::animation::{Animation, Clip, Track as KeyTrack, TrackKind};
use super::commands::{
    column_major, delete, set_animation, set_object, set_property, set_transform,
};
use super::msgpack::Value;
use super::three::{
    self, IDENTITY, MaterialKind, MeshFormat, ObjectKind, hex_colour, material, object, object_at,
};

/// Frame rate of the animation clip: the log (≥ 30 Hz) is thinned to about this rate, which
/// is smooth on screen and keeps a long flight's scene a few MB.
pub const SCENE_FPS: f64 = 30.0;

/// Plume length per newton of thrust: 0.6 m at the jets' 250 N limit.
pub const PLUME_M_PER_N: f64 = 0.6 / 250.0;

/// Plume radius at the nozzle.
const PLUME_RADIUS_M: f64 = 0.035;

/// Waypoint marker radius: 1 % of the track's extent, within these bounds (visible on a
/// 2 m track and on a 20 m loop alike).
const WAYPOINT_RADIUS_M: (f64, f64) = (0.05, 0.25);

/// CoM marker radius.
const COM_RADIUS_M: f64 = 0.03;

/// Default scene prefix.
pub const DEFAULT_PREFIX: &str = "/replay";

/// Top-level nodes of meshcat's own scene, which a replay prefix must not overwrite.
const RESERVED: [&str; 5] = ["Cameras", "Lights", "Grid", "Background", "Axes"];

/// Why a replay scene cannot be built.
#[derive(Debug, Error, PartialEq)]
pub enum SceneError {
    /// The scene prefix is not a clean meshcat path.
    #[error("prefix '{prefix}': {reason}")]
    Prefix { prefix: String, reason: String },
    /// The flight log has no samples or does not fit the robot.
    #[error("flight log: {0}")]
    Log(String),
    /// A visual cannot be turned into a mesh.
    #[error("link '{link}': {reason}")]
    Visual { link: String, reason: String },
}

/// Checks a scene prefix: `/seg/seg...` of letters, digits, `_`, `-`, `.`, first segment
/// not one of meshcat's own (`Cameras`, `Lights`, ...), at most 8 segments.
pub fn validate_prefix(prefix: &str) -> Result<(), SceneError> {
    let fail = |reason: &str| {
        Err(SceneError::Prefix {
            prefix: prefix.into(),
            reason: reason.into(),
        })
    };
    let Some(rest) = prefix.strip_prefix('/') else {
        return fail("must start with '/'");
    };
    let segments: Vec<&str> = rest.split('/').collect();
    if segments.len() > 8 || prefix.len() > 128 {
        return fail("at most 8 segments and 128 characters");
    }
    for s in &segments {
        if s.is_empty() {
            return fail("empty path segment");
        }
        if !s
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'))
        {
            return fail("segments may hold only letters, digits, '_', '-' and '.'");
        }
    }
    if RESERVED.contains(&segments[0]) {
        return fail("names one of meshcat's own scene nodes");
    }
    Ok(())
}

/// Root pose of a log sample.
fn root_pose(position: [f64; 3], quat_wxyz: [f64; 4]) -> Isometry3<f64> {
    let [w, x, y, z] = quat_wxyz;
    Isometry3::from_parts(
        Translation3::new(position[0], position[1], position[2]),
        UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z)),
    )
}

/// three.js quaternion order x, y, z, w, with w ≥ 0 (meshcat-python's convention; three.js
/// interpolates along the shorter arc whatever the signs of neighbouring keys).
pub fn xyzw(q: &UnitQuaternion<f64>) -> Vec<f64> {
    let c = q.coords;
    let s = if c.w < 0.0 { -1.0 } else { 1.0 };
    vec![s * c.x, s * c.y, s * c.z, s * c.w]
}

/// Indices of the log samples kept for the clip: for each tick of a 1/`fps` grid from the
/// first sample, the first sample at or after it (each kept once), and the last sample.
pub fn thinned(times: &[f64], fps: f64) -> Vec<usize> {
    let mut keep = Vec::new();
    let Some(&t0) = times.first() else {
        return keep;
    };
    let mut tick = 0u64;
    for (i, &t) in times.iter().enumerate() {
        if t - t0 + 1e-9 >= tick as f64 / fps {
            keep.push(i);
            while tick as f64 / fps <= t - t0 + 1e-9 {
                tick += 1;
            }
        }
    }
    // `times` is not empty here, so `keep` holds at least the first sample.
    if keep.last() != Some(&(times.len() - 1)) {
        keep.push(times.len() - 1);
    }
    keep
}

/// What the scene shows of a flight, besides the commands.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneSummary {
    /// Length of the animation (s), from the first to the last log sample.
    pub duration_s: f64,
    /// Number of keyframes per animated track.
    pub frames: usize,
    /// Link nodes with visuals.
    pub links: usize,
}

/// The meshcat commands of a flight's replay under `prefix` (validated by the caller or here).
pub fn replay_scene(
    robot: &Robot,
    log: &FlightLog,
    track: &Track,
    prefix: &str,
) -> Result<(Vec<Value>, SceneSummary), SceneError> {
    validate_prefix(prefix)?;
    if log.samples.is_empty() {
        return Err(SceneError::Log(
            "no samples (the flight did not start)".into(),
        ));
    }
    for name in &log.joint_names {
        robot
            .joint_index(name)
            .map_err(|_| SceneError::Log(format!("joint '{name}' is not in the robot")))?;
    }
    if let Some(s) = log
        .samples
        .iter()
        .find(|s| s.joint_positions_rad.len() != log.joint_names.len())
    {
        return Err(SceneError::Log(format!(
            "sample at {} s has {} joint positions for {} joints",
            s.time_s,
            s.joint_positions_rad.len(),
            log.joint_names.len()
        )));
    }
    let jets: Vec<usize> = robot
        .jets
        .iter()
        .map(|j| {
            robot
                .link_index(j)
                .map_err(|_| SceneError::Log(format!("jet frame '{j}' is not a link")))
        })
        .collect::<Result<_, _>>()?;

    let times: Vec<f64> = log.samples.iter().map(|s| s.time_s).collect();
    let keep = thinned(&times, SCENE_FPS);
    let t0 = times[0];
    let frame_time = |i: usize| (log.samples[i].time_s - t0) * SCENE_FPS;
    // Joint positions of each kept sample, indexed like `robot.joints`.
    let joint_of: Vec<usize> = log
        .joint_names
        .iter()
        .map(|n| robot.joint_index(n).expect("checked above"))
        .collect();
    let joint_q: Vec<Vec<f64>> = keep
        .iter()
        .map(|&i| {
            let mut q = vec![0.0; robot.joints.len()];
            for (&j, &v) in joint_of.iter().zip(&log.samples[i].joint_positions_rad) {
                q[j] = v;
            }
            q
        })
        .collect();
    let s0 = &log.samples[0];
    let posture0: Posture = log
        .joint_names
        .iter()
        .cloned()
        .zip(s0.joint_positions_rad.iter().copied())
        .collect();
    let world0 = link_poses(
        robot,
        &root_pose(s0.base_position_m, s0.base_quat_wxyz),
        &posture0,
    );

    let mut commands = vec![delete(prefix)];
    let mut animation = Animation::default();

    // Robot: one node per link, nested along the kinematic tree, so a node's own transform is
    // its joint's (origin, then the joint rotation): the root is animated in position and
    // orientation, each revolute joint's child only in orientation, fixed joints not at all.
    let mut node_paths: Vec<String> = Vec::with_capacity(robot.links.len());
    let mut links = 0;
    for (l, link) in robot.links.iter().enumerate() {
        let node = match robot.parent_joint(l) {
            None => format!("{prefix}/robot/{}", link.name),
            Some(j) => format!("{}/{}", node_paths[j.parent], link.name),
        };
        node_paths.push(node.clone());
        if !link.visuals.is_empty() {
            links += 1;
        }
        for (k, visual) in link.visuals.iter().enumerate() {
            let path = format!("{node}/visual{k}");
            let geometry =
                visual_geometry(&path, &visual.geometry).map_err(|reason| SceneError::Visual {
                    link: link.name.clone(),
                    reason,
                })?;
            let rgba = visual.rgba;
            let mat = material(
                &format!("{path}#material"),
                MaterialKind::MeshPhong,
                hex_colour([rgba[0], rgba[1], rgba[2]]),
                rgba[3],
                1.0,
            );
            commands.push(set_object(
                &path,
                object_at(&path, ObjectKind::Mesh, geometry, mat, &visual.origin),
            ));
        }
        let local = |f: usize| -> Isometry3<f64> {
            match robot.parent_joint(l) {
                None => {
                    let s = &log.samples[keep[f]];
                    root_pose(s.base_position_m, s.base_quat_wxyz)
                }
                Some(j) => j.transform(joint_q[f][l - 1]),
            }
        };
        commands.push(set_transform(&node, column_major(&local(0))));
        let mut tracks = Vec::new();
        if l == 0 {
            let mut position = KeyTrack::new("position", TrackKind::Vector3);
            for (f, &i) in keep.iter().enumerate() {
                position.keys.push((
                    frame_time(i),
                    local(f).translation.vector.as_slice().to_vec(),
                ));
            }
            tracks.push(position);
        }
        if l == 0 || robot.joints[l - 1].kind == JointKind::Revolute {
            let mut quaternion = KeyTrack::new("quaternion", TrackKind::Quaternion);
            for (f, &i) in keep.iter().enumerate() {
                quaternion
                    .keys
                    .push((frame_time(i), xyzw(&local(f).rotation)));
            }
            tracks.push(quaternion);
        }
        if !tracks.is_empty() {
            animation.clips.push((node, clip_of(tracks)));
        }
    }

    // Plumes: below each jet's node, a unit cone from the nozzle along the jet frame's +z (the
    // exhaust; thrust on the robot acts along −z), its length scaled by the thrust.
    for (j, &link) in jets.iter().enumerate() {
        let path = format!("{}/plume", node_paths[link]);
        let cone = frustum_mesh(PLUME_RADIUS_M, 0.0, 1.0, ROUND_SEGMENTS)
            .map_err(|e| SceneError::Log(e.to_string()))?;
        let mut offset = IDENTITY;
        offset[14] = 0.5; // cone spans z ∈ [0, 1]
        commands.push(set_object(
            &path,
            object(
                &format!("{path}/cone"),
                ObjectKind::Mesh,
                three::triangle_mesh(&format!("{path}#geometry"), &cone),
                material(
                    &format!("{path}#material"),
                    MaterialKind::MeshBasic,
                    0xff7f1e,
                    0.7,
                    1.0,
                ),
                offset,
            ),
        ));
        let mut scale = KeyTrack::new("scale", TrackKind::Vector3);
        for &i in &keep {
            let thrust = log.samples[i].thrusts_n.get(j).copied().unwrap_or(0.0);
            scale
                .keys
                .push((frame_time(i), vec![1.0, 1.0, plume_length(thrust)]));
        }
        animation.clips.push((path, clip_of(vec![scale])));
    }

    // Reference path and waypoints (track positions are world positions: the flight starts
    // with the CoM at the origin).
    let reference = reference_points(track);
    let waypoint_radius =
        (0.01 * extent(&reference)).clamp(WAYPOINT_RADIUS_M.0, WAYPOINT_RADIUS_M.1);
    commands.push(line(&format!("{prefix}/reference"), &reference, 0x1e64ff));
    for (k, w) in track.spec().waypoints.iter().enumerate() {
        let path = format!("{prefix}/waypoints/w{k}");
        let sphere =
            sphere_mesh(waypoint_radius, 16, 6).map_err(|e| SceneError::Log(e.to_string()))?;
        commands.push(set_object(
            &path,
            object(
                &format!("{path}/sphere"),
                ObjectKind::Mesh,
                three::triangle_mesh(&format!("{path}#geometry"), &sphere),
                material(
                    &format!("{path}#material"),
                    MaterialKind::MeshPhong,
                    0x1e64ff,
                    0.8,
                    1.0,
                ),
                IDENTITY,
            ),
        ));
        let p = w.position_m;
        commands.push(set_transform(
            &path,
            column_major(&Isometry3::translation(p[0], p[1], p[2])),
        ));
    }

    // CoM trail (the whole flown path) and a marker that follows the CoM.
    let trail: Vec<[f64; 3]> = log.samples.iter().map(|s| s.com_m).collect();
    commands.push(line(&format!("{prefix}/com_trail"), &trail, 0xe0218a));
    let com_path = format!("{prefix}/com");
    let marker = sphere_mesh(COM_RADIUS_M, 16, 6).map_err(|e| SceneError::Log(e.to_string()))?;
    commands.push(set_object(
        &com_path,
        object(
            &format!("{com_path}/sphere"),
            ObjectKind::Mesh,
            three::triangle_mesh(&format!("{com_path}#geometry"), &marker),
            material(
                &format!("{com_path}#material"),
                MaterialKind::MeshBasic,
                0xe0218a,
                1.0,
                1.0,
            ),
            IDENTITY,
        ),
    ));
    let mut com_track = KeyTrack::new("position", TrackKind::Vector3);
    for &i in &keep {
        com_track
            .keys
            .push((frame_time(i), log.samples[i].com_m.to_vec()));
    }
    animation.clips.push((com_path, clip_of(vec![com_track])));

    commands.extend(camera_and_grid(&reference, &trail, &world0));
    // Not auto-played: the page's replay driver owns the clock (play/pause/seek, shared clocks).
    commands.push(set_animation(animation.lower(), false, 1));

    let summary = SceneSummary {
        duration_s: times[times.len() - 1] - t0,
        frames: keep.len(),
        links,
    };
    Ok((commands, summary))
}

/// Plume length for a thrust (never exactly zero, which would make a singular transform).
pub fn plume_length(thrust_n: f64) -> f64 {
    (thrust_n.max(0.0) * PLUME_M_PER_N).max(1e-3)
}

/// A clip of the scene's rate.
fn clip_of(tracks: Vec<KeyTrack>) -> Clip {
    Clip {
        fps: SCENE_FPS,
        name: "default".into(),
        tracks,
    }
}

/// The geometry of a visual: primitives tessellated and sent as triangle buffers; mesh files
/// (after their scale and design stretches) sent as STL for the viewer's own loader.
fn visual_geometry(path: &str, geometry: &Geometry) -> Result<three::Geometry, String> {
    let mesh = geometry_mesh(geometry).map_err(|e| e.to_string())?;
    let uuid = format!("{path}#geometry");
    Ok(match geometry {
        Geometry::Mesh { .. } => {
            let mut stl = Cursor::new(Vec::new());
            mesh.write_stl_to(&mut stl).map_err(|e| e.to_string())?;
            three::mesh_file(&uuid, MeshFormat::Stl, stl.into_inner())
        }
        _ => three::triangle_mesh(&uuid, &mesh),
    })
}

/// The reference path sampled at the scene rate.
pub fn reference_points(track: &Track) -> Vec<[f64; 3]> {
    let (start, end) = (track.start_time_s(), track.end_time_s());
    let n = ((end - start) * SCENE_FPS).ceil().max(1.0) as usize;
    (0..=n)
        .map(|k| {
            let t = start + (end - start) * k as f64 / n as f64;
            let p = track.sample(t).0;
            [p.x, p.y, p.z]
        })
        .collect()
}

/// Diagonal of the bounding box of some points (0 for none).
fn extent(points: &[[f64; 3]]) -> f64 {
    let mut lo = Vector3::repeat(f64::INFINITY);
    let mut hi = Vector3::repeat(f64::NEG_INFINITY);
    for p in points {
        let v = Vector3::from(*p);
        lo = lo.inf(&v);
        hi = hi.sup(&v);
    }
    if points.is_empty() {
        0.0
    } else {
        (hi - lo).norm()
    }
}

/// A polyline object.
fn line(path: &str, points: &[[f64; 3]], colour: i64) -> Value {
    set_object(
        path,
        object(
            &format!("{path}/line"),
            ObjectKind::Line,
            three::points(&format!("{path}#geometry"), points),
            material(
                &format!("{path}#material"),
                MaterialKind::LineBasic,
                colour,
                1.0,
                2.0,
            ),
            IDENTITY,
        ),
    )
}

/// Camera preset (from the front-left of the paths' middle, far enough to see
/// them and the robot) and the grid moved down to the robot's feet at the start.
fn camera_and_grid(
    reference: &[[f64; 3]],
    trail: &[[f64; 3]],
    start_poses: &[Isometry3<f64>],
) -> Vec<Value> {
    let mut lo = Vector3::repeat(f64::INFINITY);
    let mut hi = Vector3::repeat(f64::NEG_INFINITY);
    for p in reference.iter().chain(trail) {
        let v = Vector3::from(*p);
        lo = lo.inf(&v);
        hi = hi.sup(&v);
    }
    let centre = (lo + hi) / 2.0;
    let extent = (hi - lo).norm();
    let distance = (1.2 * extent).max(2.5);
    // meshcat's orbit controls look at the world origin (where the flight starts); the page's
    // replay driver re-targets them at the centre of the paths. The camera node is y-up
    // (meshcat rotates it +90° about x), so world (x, y, z) is (x, z, −y) there.
    let eye = centre + Vector3::new(0.75, 0.55, 0.35).normalize() * distance;
    let floor = start_poses
        .iter()
        .map(|p| p.translation.z)
        .fold(f64::INFINITY, f64::min)
        - 0.05;
    vec![
        set_property(
            "/Cameras/default/rotated/<object>",
            "position",
            Value::f64s([eye.x, eye.z, -eye.y]),
        ),
        set_transform(
            "/Grid",
            column_major(&Isometry3::translation(0.0, 0.0, floor)),
        ),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prefixes_are_checked() {
        assert!(validate_prefix("/replay").is_ok());
        assert!(validate_prefix("/pinned/1").is_ok());
        for bad in [
            "replay",
            "/",
            "/a//b",
            "/a/",
            "/Cameras/x",
            "/a b",
            "/a/<object>",
        ] {
            assert!(validate_prefix(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn thinning_keeps_first_last_and_the_rate() {
        let times: Vec<f64> = (0..=100).map(|k| k as f64 * 0.02).collect(); // 50 Hz, 2 s
        let keep = thinned(&times, 30.0);
        assert_eq!(keep[0], 0);
        assert_eq!(*keep.last().unwrap(), 100);
        // 3 of every 5 samples (ticks at 0, 33, 67 ms → samples at 0, 40, 80 ms), 61 in 2 s.
        assert_eq!(keep.len(), 61);
        assert_eq!(&keep[..4], &[0, 2, 4, 5]);
        // A log slower than the grid keeps every sample.
        let slow: Vec<f64> = (0..10).map(|k| k as f64 * 0.1).collect();
        assert_eq!(thinned(&slow, 30.0), (0..10).collect::<Vec<_>>());
        assert_eq!(thinned(&[], 30.0), Vec::<usize>::new());
        assert_eq!(thinned(&[1.0], 30.0), vec![0]);
    }

    #[test]
    fn plume_length_is_proportional_to_thrust() {
        assert!((plume_length(250.0) - 0.6).abs() < 1e-12);
        assert!((plume_length(125.0) - 0.3).abs() < 1e-12);
        assert_eq!(plume_length(0.0), 1e-3);
        assert_eq!(plume_length(-5.0), 1e-3);
    }
}
