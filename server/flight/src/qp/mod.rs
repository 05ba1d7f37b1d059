//! Convex QPs for the MPC behind a small trait, with two backends: clarabel's interior-point
//! solver ([`ClarabelQp`], the reference) and the structure-exploiting exact solver
//! ([`crate::qp_fast::FastQp`]); the flight stage names them (`QpBackend`) and flies with either.
//!
//! Problem: minimise ½ zᵀPz + qᵀz subject to A_eq z = b_eq and lo ≤ z ≤ hi (±∞ allowed; lo = hi
//! pins a variable). P (upper triangle) and A_eq are CSC matrices whose sparsity pattern stays
//! fixed between solves (structural zeros are kept), so a backend sets up once and then only
//! updates values.
//!
//! Multiplier convention (used by [`kkt_residuals`]): stationarity reads
//! P z + q + A_eqᵀ y + w = 0, with y the equality multipliers and w the bound multipliers,
//! w_i ≥ 0 when z_i sits at its upper bound, w_i ≤ 0 at its lower bound, 0 when inactive.
//!
//! Files: `csc` (the matrix), `problem` (the instance and its validation), `solver` (the trait
//! and its reports), `clarabel` (the backend), `kkt` (an independent optimality check),
//! `lru` (the structure cache both backends use).

mod clarabel;
mod csc;
mod error;
mod kkt;
pub(crate) mod lru;
mod problem;
mod solver;

pub use clarabel::{ClarabelQp, ClarabelQpSettings};
pub use csc::CscMatrix;
pub use error::QpError;
pub use kkt::{KktResiduals, kkt_residuals};
pub use problem::QpProblem;
pub use solver::{QpSolver, QpStats, QpStatus, QpTermination, SolveProfile};

#[cfg(test)]
mod tests;
