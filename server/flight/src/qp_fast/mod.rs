//! The fast QP backend: an exact solver for the MPC's multistage QP that exploits its structure.
//!
//! The MPC's QP (`mpc/problem.rs`) is a linear-quadratic control problem: states linked stage by
//! stage by the dynamics, costs per knot and over inputs, boxes only on inputs, inputs shared by
//! several stages (the multi-rate grid). [`FastQp`] recognises that layout in the sparse
//! [`QpProblem`] it is handed (so it sits behind the same [`QpSolver`] trait as clarabel, and the
//! two can be compared on the very same problems) and solves it by
//! - an equality-constrained kernel (riccati.rs): inputs at a bound are fixed, the rest is solved
//!   exactly by a Riccati-type backward elimination over the live variables of each stage;
//! - block principal pivoting on the input boxes (primal-dual active-set exchanges with Murty's
//!   safeguard), warm-started from the previous solve's active set — MPC ticks rarely change it,
//!   so one kernel solve usually suffices — with the classical primal active-set method as a
//!   fallback that always terminates.
//!
//! Everything is preallocated at the first solve of a given sparsity pattern; later solves of that
//! pattern allocate nothing.
//!
//! Files: `layout` (recognising the stage structure), `riccati` (the kernel), `active_set` (the
//! two active-set stages), `values` (states, adjoint, gradient and checks from the problem's
//! values); this file holds the backend itself.

mod active_set;
pub mod layout;
mod riccati;
mod stage_map;
mod values;

use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::qp::{QpError, QpProblem, QpSolver, QpStats, QpStatus, QpTermination, SolveProfile};
use active_set::{Stage, Tolerances};
use layout::{StageLayout, Structure};
use riccati::Kernel;
use values::{adjoint, check_values, gradient, simulate, validate_values};

/// Tolerances and limits of [`FastQp`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FastQpSettings {
    /// A free input may exceed its bound by this much (relative to 1 + |bound|) and stay free.
    pub primal_tol: f64,
    /// A bound multiplier of the wrong sign up to this times the largest input curvature is
    /// treated as zero (so bounds that are only weakly active do not flip back and forth).
    pub dual_tol: f64,
    /// Block-pivoting iterations before falling back to the primal active-set method.
    pub max_pivoting_iterations: u32,
    /// Kernel solves per QP before giving up.
    pub max_iterations: u32,
    /// Run the kernel's AVX2 build on processors that have it (bit-identical results: no fused
    /// multiply-add, same order of operations).
    pub allow_avx2: bool,
}

impl Default for FastQpSettings {
    fn default() -> Self {
        Self {
            primal_tol: 1e-10,
            dual_tol: 1e-12,
            max_pivoting_iterations: 15,
            max_iterations: 400,
            allow_avx2: true,
        }
    }
}

/// How an input component is treated in the active-set iteration.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Bound {
    Free,
    Lower,
    Upper,
    /// lo = hi: fixed by the problem, not by the active set.
    Pinned,
}

/// Everything set up for one sparsity pattern.
struct Setup {
    structure: Structure,
    kernel: Kernel,
    bound: Vec<Bound>,
    /// What the kernel holds fixed, and at which value.
    fixed: Vec<bool>,
    value: Vec<f64>,
    /// Base point, its gradient, the kernel's step, and the solution of the last kernel solve.
    zbar: Vec<f64>,
    grad: Vec<f64>,
    delta: Vec<f64>,
    z: Vec<f64>,
    /// Reduced gradient ∂f/∂u of every input component at z (0 for free ones up to rounding).
    mu: Vec<f64>,
    /// Equality multipliers at z.
    y: Vec<f64>,
    /// Current inputs of the primal stage; pending exchanges of the pivoting stage.
    u_cur: Vec<f64>,
    pending: Vec<Option<Bound>>,
    /// Position of each input's diagonal in P (for its curvature), if stored.
    diag_pos: Vec<Option<usize>>,
    /// The active set this solve started from (to count what entered and left it).
    start_bound: Vec<Bound>,
    /// Time in the value passes around the kernel solves of this solve (ns).
    values_ns: u64,
}

/// The structure-exploiting QP backend for the MPC (see the module documentation).
pub struct FastQp {
    settings: FastQpSettings,
    layout: StageLayout,
    setup: Option<Setup>,
    stats: QpStats,
    profile: SolveProfile,
    y_eq: Vec<f64>,
    w_bound: Vec<f64>,
}

impl FastQp {
    /// A backend for the MPC's layout.
    pub fn new(settings: FastQpSettings) -> Self {
        Self::with_layout(settings, StageLayout::mpc())
    }

    /// A backend for another multistage layout.
    pub fn with_layout(settings: FastQpSettings, layout: StageLayout) -> Self {
        Self {
            settings,
            layout,
            setup: None,
            stats: QpStats::default(),
            profile: SolveProfile::default(),
            y_eq: Vec::new(),
            w_bound: Vec::new(),
        }
    }
}

impl Default for FastQp {
    fn default() -> Self {
        Self::new(FastQpSettings::default())
    }
}

impl Setup {
    fn new(structure: Structure, problem: &QpProblem, allow_avx2: bool) -> Self {
        let (n, m, nu, sv) = (structure.n, structure.m, structure.nu, structure.sv);
        let diag_pos = (0..nu)
            .map(|u| problem.p_upper.index_of(sv + u, sv + u))
            .collect();
        Self {
            kernel: Kernel::new(&structure, allow_avx2),
            bound: vec![Bound::Free; nu],
            fixed: vec![false; nu],
            value: vec![0.0; nu],
            zbar: vec![0.0; n],
            grad: vec![0.0; n],
            delta: vec![0.0; n],
            z: vec![0.0; n],
            mu: vec![0.0; nu],
            y: vec![0.0; m],
            u_cur: vec![0.0; nu],
            pending: vec![None; nu],
            diag_pos,
            start_bound: vec![Bound::Free; nu],
            values_ns: 0,
            structure,
        }
    }

    /// Holds the inputs that are not `Free` at their bound.
    fn fix_at_bounds(&mut self, problem: &QpProblem) {
        let sv = self.structure.sv;
        for (u, bound) in self.bound.iter().enumerate() {
            let (fixed, value) = match bound {
                Bound::Free => (false, 0.0),
                Bound::Lower | Bound::Pinned => (true, problem.lo[sv + u]),
                Bound::Upper => (true, problem.hi[sv + u]),
            };
            self.fixed[u] = fixed;
            self.value[u] = value;
        }
    }

    /// Solves with the `fixed` inputs at `value`: fills z, grad, mu and y.
    fn solve_fixed(&mut self, problem: &QpProblem) -> Result<(), ()> {
        let s = &self.structure;
        let sv = s.sv;
        let started = Instant::now();
        for u in 0..s.nu {
            self.zbar[sv + u] = if self.fixed[u] { self.value[u] } else { 0.0 };
        }
        simulate(s, problem, &mut self.zbar);
        gradient(s, problem, &self.zbar, &mut self.grad);
        self.values_ns += started.elapsed().as_nanos() as u64;
        self.kernel
            .solve(
                s,
                &self.fixed,
                &problem.p_upper.nzval,
                &problem.a_eq.nzval,
                &self.grad,
                &mut self.delta,
            )
            .map_err(|_| ())?;
        let started = Instant::now();
        for ((z, zb), d) in self.z.iter_mut().zip(&self.zbar).zip(&self.delta) {
            *z = zb + d;
        }
        gradient(s, problem, &self.z, &mut self.grad);
        adjoint(s, problem, &self.grad, &mut self.y, &mut self.mu);
        self.values_ns += started.elapsed().as_nanos() as u64;
        Ok(())
    }

    /// Counts into `entered` and `left` (per input group) the components that reached or left
    /// a bound between the start of this solve and its end (a switch between the two bounds
    /// counts as both; pinned components never change).
    fn count_exchanges(&self, entered: &mut [u32], left: &mut [u32]) {
        let at_bound = |b: Bound| matches!(b, Bound::Lower | Bound::Upper);
        for (u, (&start, &end)) in self.start_bound.iter().zip(&self.bound).enumerate() {
            if start != end {
                let g = self.structure.group_of[u];
                entered[g] += u32::from(at_bound(end));
                left[g] += u32::from(at_bound(start));
            }
        }
    }
}

impl FastQp {
    /// The active-set stages, cheapest first; returns the status, the kernel solves used and how
    /// many of them the primal fallback took.
    fn run(&mut self, problem: &QpProblem) -> (QpStatus, u32, u32) {
        let settings = self.settings;
        let setup = self.setup.as_mut().expect("set up before run");
        let sv = setup.structure.sv;
        let nu = setup.structure.nu;
        let mut curvature: f64 = 0.0;
        for u in 0..nu {
            let (lo, hi) = (problem.lo[sv + u], problem.hi[sv + u]);
            let b = &mut setup.bound[u];
            *b = if lo == hi {
                Bound::Pinned
            } else {
                match *b {
                    Bound::Pinned => Bound::Free,
                    Bound::Lower if !lo.is_finite() => Bound::Free,
                    Bound::Upper if !hi.is_finite() => Bound::Free,
                    other => other,
                }
            };
            if let Some(k) = setup.diag_pos[u] {
                curvature = curvature.max(problem.p_upper.nzval[k].abs());
            }
        }
        // The warm start: the previous solve's active set with this problem's pins.
        setup.start_bound.copy_from_slice(&setup.bound);
        let tol = Tolerances {
            primal: settings.primal_tol,
            dual: settings.dual_tol * curvature.max(1.0),
        };
        let budget = settings.max_iterations;
        let mut solves = 0u32;
        let status = |stage: Stage| match stage {
            Stage::Converged => Some(QpStatus::Solved),
            Stage::Failed => Some(QpStatus::Failed),
            Stage::NotConverged => None,
        };

        // 1. Block pivoting from the previous active set: one kernel solve when it still holds.
        let first = setup.pivoting(
            problem,
            tol,
            settings.max_pivoting_iterations,
            &mut solves,
            budget,
        );
        if let Some(s) = status(first) {
            return (s, solves, 0);
        }
        // 2. The primal active-set method, which always terminates.
        let pivoting = solves;
        let last = setup.primal_active_set(problem, tol, &mut solves, budget);
        (
            status(last).unwrap_or(QpStatus::Failed),
            solves,
            solves - pivoting,
        )
    }
}

impl QpSolver for FastQp {
    fn solve(&mut self, problem: &QpProblem, z_out: &mut [f64]) -> Result<QpStatus, QpError> {
        self.profile.reset();
        let known = matches!(&self.setup, Some(s) if s.structure.matches(problem));
        if known {
            // The pattern is the one validated at setup: only the values need checking.
            validate_values(problem)?;
        } else {
            problem.validate()?;
        }
        let n = problem.num_vars();
        if z_out.len() != n {
            return Err(QpError::Dimension {
                field: "z_out",
                got: z_out.len(),
                expected: n,
            });
        }
        let fresh = !known;
        if fresh {
            let structure = Structure::recognise(&self.layout, problem)?;
            self.setup = Some(Setup::new(structure, problem, self.settings.allow_avx2));
            self.stats.setups_total += 1;
            self.y_eq = vec![0.0; problem.num_eq()];
            self.w_bound = vec![0.0; n];
            let groups = self.layout.groups.len();
            self.profile.entered = vec![0; groups];
            self.profile.left = vec![0; groups];
        }
        let setup = self.setup.as_mut().expect("set up above");
        check_values(&setup.structure, problem)?;
        setup.kernel.counters = Default::default();
        setup.values_ns = 0;
        let started = Instant::now();
        let (status, solves, fallback) = self.run(problem);
        let solve_time_s = started.elapsed().as_secs_f64();
        let setup = self.setup.as_mut().expect("set up above");
        let profile = &mut self.profile;
        setup.count_exchanges(&mut profile.entered, &mut profile.left);
        let k = setup.kernel.counters;
        profile.kernel_solves = solves;
        profile.fallback_solves = fallback;
        profile.symbolic_builds = k.symbolic_builds;
        profile.multiply_adds = k.multiply_adds;
        profile.live_multiply_adds = k.live_multiply_adds;
        profile.symbolic_ns = k.symbolic_ns;
        profile.factor_ns = k.factor_ns;
        profile.sweep_ns = k.sweep_ns;
        profile.values_ns = setup.values_ns;
        let ok = status == QpStatus::Solved && values::all_finite(&setup.z);
        let status = if ok { status } else { QpStatus::Failed };
        let termination = match (ok, solves >= self.settings.max_iterations) {
            (true, _) => QpTermination::Optimal,
            (false, true) => QpTermination::MaxIterations,
            (false, false) => QpTermination::Numerical,
        };
        let mut objective = f64::NAN;
        if ok {
            z_out.copy_from_slice(&setup.z);
            objective = values::objective(problem, &setup.z, &setup.grad);
            self.y_eq.copy_from_slice(&setup.y);
            let sv = setup.structure.sv;
            self.w_bound.fill(0.0);
            for (u, b) in setup.bound.iter().enumerate() {
                if *b != Bound::Free {
                    self.w_bound[sv + u] = -setup.mu[u];
                }
            }
        }
        self.stats = QpStats {
            status,
            termination,
            iterations: solves,
            solve_time_s,
            objective,
            setup: fresh,
            setups_total: self.stats.setups_total,
        };
        Ok(status)
    }

    fn stats(&self) -> &QpStats {
        &self.stats
    }

    fn eq_multipliers(&self) -> &[f64] {
        &self.y_eq
    }

    fn bound_multipliers(&self) -> &[f64] {
        &self.w_bound
    }

    fn profile(&self) -> Option<&SolveProfile> {
        Some(&self.profile)
    }
}

#[cfg(test)]
mod tests;
