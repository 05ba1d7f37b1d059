//! Shared test fixtures: the public iRonCub-Mk3 (read from ../shared/reference) carrying the
//! built-in model's home posture and servo gains (the lab's; from jc-testkit), and small tracks.
#![allow(dead_code)]

use jc_testkit::TrackFile;

pub use jc_testkit::reference_robot_with_builtin_pose_and_servos;

/// A track that hovers in place for `duration_s`.
pub fn hover_track(duration_s: f64) -> jc_flight::trajectory::Track {
    let text = TrackFile::hover("hover", 0.0, duration_s).toml();
    jc_flight::trajectory::Track::from_toml_str(&text, "hover").unwrap()
}
