//! Shared test fixtures: the public iRonCub-Mk3 (read from ../shared/reference) with the lab's
//! home posture and servo gains, and small tracks.
#![allow(dead_code)]

use std::path::PathBuf;

use jc_model::{Robot, ServoGains};

pub fn reference_robot() -> Robot {
    let root =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/reference/ironcub-models");
    let mut robot = jc_model::urdf::load_urdf(
        &root.join("iRonCub-Mk3/iRonCub/robots/iRonCub-Mk3/model_stl.urdf"),
        Some(&root),
    )
    .unwrap();
    let d = std::f64::consts::PI / 180.0;
    robot.home_posture.insert("torso_roll".into(), -1.02 * d);
    for s in ["l", "r"] {
        for (n, v) in [
            ("shoulder_pitch", -19.0),
            ("shoulder_roll", 18.68),
            ("shoulder_yaw", 31.0),
            ("elbow", 15.0),
            ("hip_pitch", 19.6),
            ("hip_roll", 8.43),
            ("hip_yaw", 4.64),
            ("ankle_pitch", 1.71),
            ("ankle_roll", -8.33),
        ] {
            robot.home_posture.insert(format!("{s}_{n}"), v * d);
        }
    }
    // kp as the lab's MuJoCo model, kv as compiled there (ironcub-mk3-facts §2).
    let gains: &[(&str, f64, f64)] = &[
        ("hip_pitch", 1200.0, 2.816),
        ("hip_roll", 1200.0, 5.219),
        ("hip_yaw", 1200.0, 4.047),
        ("knee", 1800.0, 13.38),
        ("ankle_pitch", 1800.0, 7.153),
        ("ankle_roll", 1800.0, 3.951),
        ("shoulder_pitch", 3000.0, 6.508),
        ("shoulder_roll", 3000.0, 17.63),
        ("shoulder_yaw", 3000.0, 3.034),
        ("elbow", 3000.0, 3.155),
    ];
    for s in ["l", "r"] {
        for (n, kp, kv) in gains {
            robot.servos.insert(
                format!("{s}_{n}"),
                ServoGains {
                    kp_nm_per_rad: *kp,
                    kv_nms_per_rad: *kv,
                },
            );
        }
    }
    for (n, kp, kv) in [
        ("torso_roll", 1500.0, 5.764),
        ("torso_pitch", 1500.0, 4.945),
        ("torso_yaw", 1500.0, 7.820),
        ("neck_pitch", 2000.0, 1.458),
        ("neck_roll", 2000.0, 1.312),
        ("neck_yaw", 2000.0, 0.913),
    ] {
        robot.servos.insert(
            n.into(),
            ServoGains {
                kp_nm_per_rad: kp,
                kv_nms_per_rad: kv,
            },
        );
    }
    robot
}

/// A track that hovers in place for `duration_s`.
pub fn hover_track(duration_s: f64) -> jc_flight::trajectory::Track {
    let text = format!(
        "name = \"hover\"\n[[waypoints]]\ntime_s = 0.0\nposition_m = [0.0, 0.0, 0.0]\nhover = true\n[[waypoints]]\ntime_s = {duration_s}\nposition_m = [0.0, 0.0, 0.0]\nhover = true\n"
    );
    jc_flight::trajectory::Track::from_toml_str(&text, "hover").unwrap()
}
