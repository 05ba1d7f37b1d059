//! Errors of the dynamics layer; every message names the quantity, body or frame at fault.

/// Anything that can go wrong while building a dynamics model or running an algorithm.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DynamicsError {
    #[error("{what} has length {got}, expected {expected}")]
    Length {
        what: &'static str,
        expected: usize,
        got: usize,
    },
    #[error("matrix {what} is {rows}×{cols}, expected {expected_rows}×{expected_cols}")]
    Shape {
        what: &'static str,
        rows: usize,
        cols: usize,
        expected_rows: usize,
        expected_cols: usize,
    },
    #[error("base quaternion q[3..7] = (x {x}, y {y}, z {z}, w {w}) is zero or not finite")]
    Quaternion { x: f64, y: f64, z: f64, w: f64 },
    #[error("unknown {kind} '{name}'")]
    UnknownName { kind: &'static str, name: String },
    #[error("{kind} index {index} out of range (the model has {count})")]
    Index {
        kind: &'static str,
        index: usize,
        count: usize,
    },
    #[error("body '{body}' (robot '{robot}'): {message}")]
    Body {
        robot: String,
        body: String,
        message: String,
    },
    #[error(
        "articulated inertia of body '{body}' is not positive definite ({value}); the model is degenerate"
    )]
    Singular { body: String, value: f64 },
    #[error("{what} is not up to date: call {call} at the current configuration first")]
    Stale {
        what: &'static str,
        call: &'static str,
    },
}
