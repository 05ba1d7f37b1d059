//! The momentum-based linear time-varying MPC of the lab (`docs/flight.md`, "The MPC"), with the
//! project's choices (README "Flight model choices"): references sampled at knot times, joint-limit boxes, α_g state.

pub mod controller;
pub mod grid;
pub mod model;
pub mod problem;
pub mod weights;

/// Errors in MPC settings or inputs.
#[derive(Debug, thiserror::Error)]
pub enum MpcError {
    #[error("MPC settings: {0}")]
    Settings(String),
    #[error("MPC weights: {0}")]
    Weights(String),
}
