//! The reference QP backend: clarabel's interior-point solver on the sparse formulation, with the
//! bounds turned into cone constraints and one set-up solver kept per structure.

use clarabel::algebra::CscMatrix as ClCsc;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use serde::{Deserialize, Serialize};

use super::lru::Lru;
use super::{CscMatrix, QpError, QpProblem, QpSolver, QpStats, QpStatus, QpTermination};

/// Tolerances and limits of the clarabel backend.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ClarabelQpSettings {
    /// Absolute duality-gap tolerance.
    pub tol_gap_abs: f64,
    /// Relative duality-gap tolerance.
    pub tol_gap_rel: f64,
    /// Primal/dual feasibility tolerance (relative).
    pub tol_feas: f64,
    /// Iteration limit.
    pub max_iter: u32,
    /// Time limit per solve (s); `None` for no limit.
    pub time_limit_s: Option<f64>,
    /// Distinct structures kept set up at once (the MPC alternates between two).
    pub max_cached: usize,
}

impl Default for ClarabelQpSettings {
    fn default() -> Self {
        // 1e-9 (clarabel's default is 1e-8) leaves margin for 1e-6 relative agreement of MPC
        // commands between backends and runs.
        Self {
            tol_gap_abs: 1e-9,
            tol_gap_rel: 1e-9,
            tol_feas: 1e-9,
            max_iter: 200,
            time_limit_s: None,
            max_cached: 4,
        }
    }
}

/// How a variable's bounds become constraint rows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum BoundKind {
    Free,
    Lower,
    Upper,
    Box,
    Fixed,
}

fn bound_kind(lo: f64, hi: f64) -> BoundKind {
    match (lo.is_finite(), hi.is_finite()) {
        (true, true) if lo == hi => BoundKind::Fixed,
        (true, true) => BoundKind::Box,
        (true, false) => BoundKind::Lower,
        (false, true) => BoundKind::Upper,
        (false, false) => BoundKind::Free,
    }
}

/// Right-hand side b of the combined system A z + s = b.
fn fill_rhs(
    problem: &QpProblem,
    fixed_row: &[usize],
    upper_row: &[usize],
    lower_row: &[usize],
    b: &mut [f64],
) {
    b[..problem.num_eq()].copy_from_slice(&problem.b_eq);
    for i in 0..problem.num_vars() {
        if fixed_row[i] != usize::MAX {
            b[fixed_row[i]] = problem.lo[i];
        }
        if upper_row[i] != usize::MAX {
            b[upper_row[i]] = problem.hi[i];
        }
        if lower_row[i] != usize::MAX {
            b[lower_row[i]] = -problem.lo[i];
        }
    }
}

/// One set-up clarabel instance for one structure.
struct Instance {
    p_pattern: CscMatrix,
    a_pattern: CscMatrix,
    kinds: Vec<BoundKind>,
    solver: DefaultSolver<f64>,
    /// Combined constraint values, rebuilt in place before each solve.
    a_nz: Vec<f64>,
    b: Vec<f64>,
    /// Position in `a_nz` of each A_eq entry.
    eq_pos: Vec<usize>,
    /// Constraint row of each variable's fixed / upper / lower bound (usize::MAX if none).
    fixed_row: Vec<usize>,
    upper_row: Vec<usize>,
    lower_row: Vec<usize>,
}

impl Instance {
    fn matches(&self, problem: &QpProblem) -> bool {
        self.p_pattern.same_pattern(&problem.p_upper)
            && self.a_pattern.same_pattern(&problem.a_eq)
            && self
                .kinds
                .iter()
                .zip(problem.lo.iter().zip(&problem.hi))
                .all(|(&k, (&lo, &hi))| k == bound_kind(lo, hi))
    }

    /// Writes the values of the combined constraint system Az + s = b for `problem`.
    fn fill(&mut self, problem: &QpProblem) {
        for (k, &pos) in self.eq_pos.iter().enumerate() {
            self.a_nz[pos] = problem.a_eq.nzval[k];
        }
        fill_rhs(
            problem,
            &self.fixed_row,
            &self.upper_row,
            &self.lower_row,
            &mut self.b,
        );
    }

    fn build(problem: &QpProblem, settings: DefaultSettings<f64>) -> Result<Instance, QpError> {
        let n = problem.num_vars();
        let m = problem.num_eq();
        let kinds: Vec<BoundKind> = problem
            .lo
            .iter()
            .zip(&problem.hi)
            .map(|(&lo, &hi)| bound_kind(lo, hi))
            .collect();
        // Row layout: [equalities | fixed variables] as a zero cone, then [upper | lower] bounds
        // as a nonnegative cone; within a column the rows come out sorted.
        let n_fixed = kinds.iter().filter(|&&k| k == BoundKind::Fixed).count();
        let has_upper = |k: BoundKind| matches!(k, BoundKind::Upper | BoundKind::Box);
        let has_lower = |k: BoundKind| matches!(k, BoundKind::Lower | BoundKind::Box);
        let n_upper = kinds.iter().filter(|&&k| has_upper(k)).count();
        let n_lower = kinds.iter().filter(|&&k| has_lower(k)).count();
        let rows = m + n_fixed + n_upper + n_lower;
        let mut fixed_row = vec![usize::MAX; n];
        let mut upper_row = vec![usize::MAX; n];
        let mut lower_row = vec![usize::MAX; n];
        let (mut f, mut u, mut l) = (m, m + n_fixed, m + n_fixed + n_upper);
        for (i, &k) in kinds.iter().enumerate() {
            if k == BoundKind::Fixed {
                fixed_row[i] = f;
                f += 1;
            }
            if has_upper(k) {
                upper_row[i] = u;
                u += 1;
            }
            if has_lower(k) {
                lower_row[i] = l;
                l += 1;
            }
        }
        let mut colptr = Vec::with_capacity(n + 1);
        let mut rowval = Vec::new();
        let mut nzval = Vec::new();
        let mut eq_pos = Vec::with_capacity(problem.a_eq.nnz());
        colptr.push(0);
        for c in 0..n {
            for k in problem.a_eq.colptr[c]..problem.a_eq.colptr[c + 1] {
                eq_pos.push(rowval.len());
                rowval.push(problem.a_eq.rowval[k]);
                nzval.push(problem.a_eq.nzval[k]);
            }
            for (row, val) in [
                (fixed_row[c], 1.0),
                (upper_row[c], 1.0),
                (lower_row[c], -1.0),
            ] {
                if row != usize::MAX {
                    rowval.push(row);
                    nzval.push(val);
                }
            }
            colptr.push(rowval.len());
        }
        let a = ClCsc::new(rows, n, colptr, rowval, nzval.clone());
        let mut cones = Vec::with_capacity(2);
        if m + n_fixed > 0 {
            cones.push(SupportedConeT::ZeroConeT(m + n_fixed));
        }
        if n_upper + n_lower > 0 {
            cones.push(SupportedConeT::NonnegativeConeT(n_upper + n_lower));
        }
        let mut b = vec![0.0; rows];
        fill_rhs(problem, &fixed_row, &upper_row, &lower_row, &mut b);
        Ok(Instance {
            p_pattern: problem.p_upper.clone(),
            a_pattern: problem.a_eq.clone(),
            kinds,
            solver: DefaultSolver::new(
                &to_clarabel(&problem.p_upper),
                &problem.q,
                &a,
                &b,
                &cones,
                settings,
            )
            .map_err(|e| QpError::Backend(e.to_string()))?,
            a_nz: nzval,
            b,
            eq_pos,
            fixed_row,
            upper_row,
            lower_row,
        })
    }
}

/// The default QP backend: clarabel's interior-point solver, one set-up instance per structure.
pub struct ClarabelQp {
    settings: ClarabelQpSettings,
    instances: Lru<Instance>,
    stats: QpStats,
    y_eq: Vec<f64>,
    w_bound: Vec<f64>,
}

impl ClarabelQp {
    /// A backend with the given settings; nothing is set up until the first solve.
    pub fn new(settings: ClarabelQpSettings) -> ClarabelQp {
        ClarabelQp {
            settings,
            instances: Lru::new(settings.max_cached),
            stats: QpStats::default(),
            y_eq: Vec::new(),
            w_bound: Vec::new(),
        }
    }

    fn clarabel_settings(&self) -> DefaultSettings<f64> {
        DefaultSettingsBuilder::default()
            .verbose(false)
            // Presolve and dropping zeros change the structure and forbid in-place updates.
            .presolve_enable(false)
            .input_sparse_dropzeros(false)
            .tol_gap_abs(self.settings.tol_gap_abs)
            .tol_gap_rel(self.settings.tol_gap_rel)
            .tol_feas(self.settings.tol_feas)
            .max_iter(self.settings.max_iter)
            .time_limit(self.settings.time_limit_s.unwrap_or(f64::INFINITY))
            .build()
            .expect("all clarabel settings fields have defaults")
    }
}

impl Default for ClarabelQp {
    fn default() -> Self {
        Self::new(ClarabelQpSettings::default())
    }
}

impl QpSolver for ClarabelQp {
    fn solve(&mut self, problem: &QpProblem, z_out: &mut [f64]) -> Result<QpStatus, QpError> {
        problem.validate()?;
        let n = problem.num_vars();
        if z_out.len() != n {
            return Err(QpError::Dimension {
                field: "z_out",
                got: z_out.len(),
                expected: n,
            });
        }
        let found = self.instances.find(|i| i.matches(problem));
        let setup = found.is_none();
        let idx = match found {
            Some(k) => {
                let inst = self.instances.get_mut(k);
                inst.fill(problem);
                let s = &mut inst.solver;
                let upd = s
                    .update_P(&problem.p_upper.nzval)
                    .and_then(|_| s.update_q(&problem.q))
                    .and_then(|_| s.update_A(&inst.a_nz))
                    .and_then(|_| s.update_b(&inst.b));
                upd.map_err(|e| QpError::Backend(e.to_string()))?;
                k
            }
            None => {
                let inst = Instance::build(problem, self.clarabel_settings())?;
                self.stats.setups_total += 1;
                self.instances.insert(inst)
            }
        };
        let inst = self.instances.get_mut(idx);
        inst.solver.solve();
        let sol = &inst.solver.solution;
        let (status, termination) = match sol.status {
            SolverStatus::Solved => (QpStatus::Solved, QpTermination::Optimal),
            SolverStatus::AlmostSolved => (QpStatus::Inaccurate, QpTermination::ReducedAccuracy),
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
                (QpStatus::Failed, QpTermination::PrimalInfeasible)
            }
            SolverStatus::DualInfeasible | SolverStatus::AlmostDualInfeasible => {
                (QpStatus::Failed, QpTermination::DualInfeasible)
            }
            SolverStatus::MaxIterations => (QpStatus::Failed, QpTermination::MaxIterations),
            SolverStatus::MaxTime => (QpStatus::Failed, QpTermination::MaxTime),
            _ => (QpStatus::Failed, QpTermination::Numerical),
        };
        let ok = status != QpStatus::Failed && sol.x.iter().all(|x| x.is_finite());
        let status = if ok { status } else { QpStatus::Failed };
        self.stats = QpStats {
            status,
            termination,
            iterations: sol.iterations,
            solve_time_s: sol.solve_time,
            objective: if ok { sol.obj_val } else { f64::NAN },
            setup,
            setups_total: self.stats.setups_total,
        };
        if ok {
            z_out.copy_from_slice(&sol.x);
            let m = problem.num_eq();
            self.y_eq.resize(m, 0.0);
            self.y_eq.copy_from_slice(&sol.z[..m]);
            self.w_bound.resize(n, 0.0);
            for i in 0..n {
                let mut w = 0.0;
                if inst.fixed_row[i] != usize::MAX {
                    w += sol.z[inst.fixed_row[i]];
                }
                if inst.upper_row[i] != usize::MAX {
                    w += sol.z[inst.upper_row[i]];
                }
                if inst.lower_row[i] != usize::MAX {
                    w -= sol.z[inst.lower_row[i]];
                }
                self.w_bound[i] = w;
            }
        }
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
}

/// clarabel's own CSC type (copies: only done when a structure is set up).
fn to_clarabel(m: &CscMatrix) -> ClCsc<f64> {
    ClCsc::new(
        m.nrows,
        m.ncols,
        m.colptr.clone(),
        m.rowval.clone(),
        m.nzval.clone(),
    )
}
