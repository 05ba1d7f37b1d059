//! The one error type of the QP module: malformed data, never a solver outcome.

use thiserror::Error;

/// Malformed QP data (solver outcomes such as infeasibility are a [`QpStatus`], not an error).
#[derive(Debug, Error, Clone, PartialEq)]
pub enum QpError {
    /// Sizes do not fit together.
    #[error("QP: {field} has length/size {got}, expected {expected}")]
    Dimension {
        field: &'static str,
        got: usize,
        expected: usize,
    },
    /// A CSC matrix is not well formed.
    #[error("QP: {field}: {message}")]
    Structure {
        field: &'static str,
        message: String,
    },
    /// A value is NaN (or ±∞ where not allowed).
    #[error("QP: {field}[{index}] = {value} is not allowed")]
    NonFinite {
        field: &'static str,
        index: usize,
        value: f64,
    },
    /// A lower bound exceeds its upper bound.
    #[error("QP: bounds of variable {index}: lo = {lo} > hi = {hi}")]
    Bounds { index: usize, lo: f64, hi: f64 },
    /// The backend refused the data.
    #[error("QP backend: {0}")]
    Backend(String),
}
