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

/// Where one solve of a backend that works by repeated equality-constrained solves went (the fast
/// backend, `qp_fast`): how many kernel solves, how many symbolic set-ups, their multiply-adds,
/// the time of each phase, and which input groups reached or left a bound. Counts are
/// deterministic; the `*_ns` fields are wall-clock times. The group vectors are sized once, when
/// the backend sets up, so filling this allocates nothing.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SolveProfile {
    /// Kernel solves: each one a full factorisation of every stage and one forward sweep.
    pub kernel_solves: u32,
    /// Of those, the ones in the primal active-set fallback (after block pivoting gave up).
    pub fallback_solves: u32,
    /// Symbolic analyses built because the set of fixed inputs was not in the kernel's cache.
    pub symbolic_builds: u32,
    /// Multiply-adds (and multiplies) of the kernel solves as their loops run them, the zero
    /// padding of the 4-wide blocks included.
    pub multiply_adds: u64,
    /// The same counted on the live entries only (no padding, lower triangles exactly).
    pub live_multiply_adds: u64,
    /// Time building symbolic analyses (ns).
    pub symbolic_ns: u64,
    /// Time in the factorisations: the maps' values and the backward elimination (ns).
    pub factor_ns: u64,
    /// Time in the forward sweeps (ns).
    pub sweep_ns: u64,
    /// Time in the passes over the problem's values around each kernel solve: states, gradients,
    /// adjoint (ns).
    pub values_ns: u64,
    /// Per input group: components that reached a bound in this solve, from the active set it
    /// was warm-started with (the previous solve's, with this problem's pins lo = hi, which the
    /// problem fixes and the active set never changes) to the one of its solution.
    pub entered: Vec<u32>,
    /// Per input group: components that left a bound in this solve (a switch between the two
    /// bounds counts as entered and left).
    pub left: Vec<u32>,
}

impl SolveProfile {
    /// Zeroes every count and time, keeping the group vectors' lengths (no allocation).
    pub fn reset(&mut self) {
        let (mut entered, mut left) = (
            std::mem::take(&mut self.entered),
            std::mem::take(&mut self.left),
        );
        entered.fill(0);
        left.fill(0);
        *self = Self {
            entered,
            left,
            ..Self::default()
        };
    }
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
    /// Where the last solve went, for a backend that reports it ([`SolveProfile`]).
    fn profile(&self) -> Option<&SolveProfile> {
        None
    }
}
