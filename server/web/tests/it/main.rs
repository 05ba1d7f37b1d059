//! jc-web's integration tests in one test binary (one link for all of them), one module
//! per subject. A module runs alone by name:
//! `cargo test --release -p jc-web --test it api::`.

mod common;

mod api;
mod api_flight_options;
mod api_pick;
mod api_robot;
mod api_survey;
mod meshcat_python;
mod meshcat_scene;
mod meshcat_urdf;
mod ws;
