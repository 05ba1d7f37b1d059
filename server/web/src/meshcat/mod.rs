//! meshcat's scene protocol, written for the dashboard's flight replay: our own MessagePack
//! encoder (`msgpack`), the scene commands (`commands`), three.js JSON geometries, materials
//! and objects (`three`), animation clips (`animation`), and the replay scene of a flight
//! (`scene`). The field layout follows meshcat-python's encoders, so meshcat's viewer bundle
//! (PyPI `meshcat` 0.3.2) decodes our bytes as it decodes theirs.

pub mod animation;
pub mod commands;
pub mod msgpack;
pub mod scene;
pub mod three;

pub use msgpack::Value;
pub use scene::{DEFAULT_PREFIX, SceneError, SceneSummary, replay_scene, validate_prefix};
