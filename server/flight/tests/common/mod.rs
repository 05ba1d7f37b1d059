//! Shared test fixtures: the public iRonCub-Mk3 (read from ../shared/reference) carrying the
//! built-in model's home posture and servo gains (the lab's), and small tracks.
#![allow(dead_code)]

use std::path::PathBuf;

use jc_model::Robot;

pub fn reference_robot() -> Robot {
    let root =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/reference/ironcub-models");
    let mut robot = jc_model::urdf::load_urdf(
        &root.join("iRonCub-Mk3/iRonCub/robots/iRonCub-Mk3/model_stl.urdf"),
        Some(&root),
    )
    .unwrap();
    let builtin = jc_design::Workbench::builtin().base().clone();
    robot.home_posture = builtin.home_posture;
    robot.servos = builtin.servos;
    robot
}

/// A track that hovers in place for `duration_s`.
pub fn hover_track(duration_s: f64) -> jc_flight::trajectory::Track {
    let text = format!(
        "name = \"hover\"\n[[waypoints]]\ntime_s = 0.0\nposition_m = [0.0, 0.0, 0.0]\nhover = true\n[[waypoints]]\ntime_s = {duration_s}\nposition_m = [0.0, 0.0, 0.0]\nhover = true\n"
    );
    jc_flight::trajectory::Track::from_toml_str(&text, "hover").unwrap()
}
