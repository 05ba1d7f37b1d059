//! The dashboard behind `jetcodesign serve`: an axum server that runs studies in the
//! background, serves the REST API under `/api`, streams study events over WebSocket, renders
//! the pages (askama) and drives the meshcat viewer with meshcat's own scene commands.
//!
//! Modules, one job each:
//! - `state`: the shared application state (database path, study manager, security settings).
//! - `manager`: runs studies on worker threads with a bounded number at once and a queue;
//!   resumes interrupted studies on start; fans out runner events to subscribers.
//! - `api`: the JSON routes (`/api/...`), one file per resource; `error` is their error type.
//! - `events`: the per-study WebSocket event stream.
//! - `security`: loopback/token policy, Origin checks, body limits.
//! - `pages`: the askama pages and static asset serving.
//! - `meshcat`: meshcat's scene protocol (msgpack commands) and the replay scene of a flight.

pub mod state;
