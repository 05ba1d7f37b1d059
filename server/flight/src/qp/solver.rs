//! The interface between the MPC and a QP backend: the trait and what a solve reports.

use serde::{Deserialize, Serialize};

use super::{QpError, QpProblem};

/// Outcome of a solve.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum QpStatus {
    /// Converged to the requested tolerances.
    Solved,
    /// Converged only to reduced tolerances (the MPC discards these).
    Inaccurate,
    /// Infeasible, unbounded, iteration/time limit or numerical failure.
    #[default]
    Failed,
}

/// Why the backend stopped (diagnostics).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum QpTermination {
    /// Solved to full accuracy.
    Optimal,
    /// Solved to reduced accuracy.
    ReducedAccuracy,
    /// The constraints cannot be satisfied.
    PrimalInfeasible,
    /// The objective is unbounded below.
    DualInfeasible,
    /// Iteration limit.
    MaxIterations,
    /// Time limit.
    MaxTime,
    /// Numerical breakdown or lack of progress.
    Numerical,
    /// No solve yet.
    #[default]
    NotRun,
}

/// Statistics of the last solve.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct QpStats {
    /// Outcome.
    pub status: QpStatus,
    /// Backend reason.
    pub termination: QpTermination,
    /// Interior-point iterations.
    pub iterations: u32,
    /// Backend solve time (s), excluding setup.
    pub solve_time_s: f64,
    /// Objective ½ zᵀPz + qᵀz at the returned point.
    pub objective: f64,
    /// True when this solve had to set up (factorise symbolically) a new backend instance.
    pub setup: bool,
    /// Backend setups so far (one per distinct sparsity/bound structure seen, plus evictions).
    pub setups_total: u64,
}

/// A QP solver the MPC can own and call every tick.
pub trait QpSolver {
    /// Solves `problem`; on Solved/Inaccurate writes the minimiser into `z_out` (length n), on
    /// Failed leaves `z_out` untouched. Malformed data is an error, never a panic.
    fn solve(&mut self, problem: &QpProblem, z_out: &mut [f64]) -> Result<QpStatus, QpError>;
    /// Statistics of the last call to `solve`.
    fn stats(&self) -> &QpStats;
    /// Equality multipliers y of the last successful solve (length m).
    fn eq_multipliers(&self) -> &[f64];
    /// Bound multipliers w of the last successful solve (length n, sign convention in the module doc).
    fn bound_multipliers(&self) -> &[f64];
}
