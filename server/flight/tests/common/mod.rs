//! Shared test fixtures: the public iRonCub-Mk3 (read from ../shared/reference) carrying the
//! built-in model's home posture and servo gains (the lab's), and small tracks.
#![allow(dead_code)]

use jc_model::Robot;
use jc_testkit::{TrackFile, reference_root, reference_urdf};

pub fn reference_robot() -> Robot {
    let mut robot = jc_model::urdf::load_urdf(&reference_urdf(), Some(&reference_root())).unwrap();
    let builtin = jc_design::Workbench::builtin().base().clone();
    robot.home_posture = builtin.home_posture;
    robot.servos = builtin.servos;
    robot
}

/// A track that hovers in place for `duration_s`.
pub fn hover_track(duration_s: f64) -> jc_flight::trajectory::Track {
    let text = TrackFile::hover("hover", 0.0, duration_s).toml();
    jc_flight::trajectory::Track::from_toml_str(&text, "hover").unwrap()
}
