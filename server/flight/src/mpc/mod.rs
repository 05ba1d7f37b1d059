//! The momentum-based linear time-varying MPC of the lab (`docs/flight.md`, "The MPC"), with the
//! project's choices (docs/flight.md, "Flight model choices"): references sampled at knot times, joint-limit boxes, α_g state.
//!
//! The controller keeps its own model of the robot ([`operating_point::NominalModel`]) and
//! evaluates its operating point on it at the state the plant measures, so the plant it flies
//! need not be that model.

pub mod controller;
pub mod grid;
pub mod model;
pub mod operating_point;
pub mod problem;
pub mod weights;

/// Errors in MPC settings or inputs.
#[derive(Debug, thiserror::Error)]
pub enum MpcError {
    #[error("MPC settings: {0}")]
    Settings(String),
    #[error("MPC weights: {0}")]
    Weights(String),
    #[error("MPC measurement: {0}")]
    Measurement(String),
    #[error("MPC model: robot must name 4 jets and a base frame")]
    Roles,
    #[error(transparent)]
    Dynamics(#[from] jc_dynamics::DynamicsError),
}
