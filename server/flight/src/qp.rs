//! Convex QPs for the MPC behind a small trait, with a clarabel backend.
//!
//! Problem: minimise ½ zᵀPz + qᵀz subject to A_eq z = b_eq and lo ≤ z ≤ hi (±∞ allowed; lo = hi
//! pins a variable). P (upper triangle) and A_eq are CSC matrices whose sparsity pattern stays
//! fixed between solves (structural zeros are kept), so a backend sets up once and then only
//! updates values.
//!
//! Multiplier convention (used by [`kkt_residuals`]): stationarity reads
//! P z + q + A_eqᵀ y + w = 0, with y the equality multipliers and w the bound multipliers,
//! w_i ≥ 0 when z_i sits at its upper bound, w_i ≤ 0 at its lower bound, 0 when inactive.

use clarabel::algebra::CscMatrix as ClCsc;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use serde::{Deserialize, Serialize};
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

/// Compressed sparse column matrix, 0-based, row indices sorted within each column.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CscMatrix {
    /// Number of rows.
    pub nrows: usize,
    /// Number of columns.
    pub ncols: usize,
    /// Column start offsets into `rowval`/`nzval` (length ncols + 1).
    pub colptr: Vec<usize>,
    /// Row index of each stored entry.
    pub rowval: Vec<usize>,
    /// Value of each stored entry (zeros allowed and kept).
    pub nzval: Vec<f64>,
}

impl CscMatrix {
    /// An `nrows × ncols` matrix with no stored entries.
    pub fn empty(nrows: usize, ncols: usize) -> CscMatrix {
        CscMatrix {
            nrows,
            ncols,
            colptr: vec![0; ncols + 1],
            rowval: Vec::new(),
            nzval: Vec::new(),
        }
    }

    /// Builds from (row, col, value) triplets; duplicates are summed, explicit zeros are kept as
    /// structural entries.
    pub fn from_triplets(
        nrows: usize,
        ncols: usize,
        entries: &[(usize, usize, f64)],
    ) -> Result<CscMatrix, QpError> {
        for &(r, c, _) in entries {
            if r >= nrows || c >= ncols {
                return Err(QpError::Structure {
                    field: "triplets",
                    message: format!("entry ({r}, {c}) outside a {nrows}×{ncols} matrix"),
                });
            }
        }
        let mut sorted: Vec<(usize, usize, f64)> = entries.to_vec();
        sorted.sort_by_key(|&(r, c, _)| (c, r));
        let mut colptr = vec![0usize; ncols + 1];
        let mut rowval = Vec::with_capacity(sorted.len());
        let mut nzval: Vec<f64> = Vec::with_capacity(sorted.len());
        let mut last: Option<(usize, usize)> = None;
        for (r, c, v) in sorted {
            if last == Some((r, c)) {
                *nzval.last_mut().expect("a previous entry exists") += v;
                continue;
            }
            rowval.push(r);
            nzval.push(v);
            colptr[c + 1] += 1;
            last = Some((r, c));
        }
        for c in 0..ncols {
            colptr[c + 1] += colptr[c];
        }
        Ok(CscMatrix {
            nrows,
            ncols,
            colptr,
            rowval,
            nzval,
        })
    }

    /// Number of stored entries.
    pub fn nnz(&self) -> usize {
        self.rowval.len()
    }

    /// Position in `nzval` of entry (row, col), if it is stored.
    pub fn index_of(&self, row: usize, col: usize) -> Option<usize> {
        if col >= self.ncols {
            return None;
        }
        let (a, b) = (self.colptr[col], self.colptr[col + 1]);
        self.rowval[a..b].binary_search(&row).ok().map(|k| a + k)
    }

    /// True when both matrices have the same shape and stored positions.
    pub fn same_pattern(&self, other: &CscMatrix) -> bool {
        self.nrows == other.nrows
            && self.ncols == other.ncols
            && self.colptr == other.colptr
            && self.rowval == other.rowval
    }

    /// Checks shape, ordering and finiteness; `field` names the matrix in errors.
    pub fn validate(&self, field: &'static str) -> Result<(), QpError> {
        let bad = |message: String| QpError::Structure { field, message };
        if self.colptr.len() != self.ncols + 1 {
            return Err(bad(format!(
                "colptr has {} entries for {} columns",
                self.colptr.len(),
                self.ncols
            )));
        }
        if self.colptr[0] != 0 || self.colptr[self.ncols] != self.rowval.len() {
            return Err(bad("colptr must start at 0 and end at nnz".into()));
        }
        if self.rowval.len() != self.nzval.len() {
            return Err(bad(format!(
                "{} row indices but {} values",
                self.rowval.len(),
                self.nzval.len()
            )));
        }
        for c in 0..self.ncols {
            let (a, b) = (self.colptr[c], self.colptr[c + 1]);
            if a > b {
                return Err(bad(format!("colptr decreases at column {c}")));
            }
            for k in a..b {
                if self.rowval[k] >= self.nrows {
                    return Err(bad(format!(
                        "row {} in column {c} outside {} rows",
                        self.rowval[k], self.nrows
                    )));
                }
                if k > a && self.rowval[k] <= self.rowval[k - 1] {
                    return Err(bad(format!("rows in column {c} not strictly increasing")));
                }
            }
        }
        if let Some(k) = self.nzval.iter().position(|v| !v.is_finite()) {
            return Err(QpError::NonFinite {
                field,
                index: k,
                value: self.nzval[k],
            });
        }
        Ok(())
    }

    /// y += A·x.
    pub fn mul_add(&self, x: &[f64], y: &mut [f64]) {
        for (span, xc) in self.colptr.windows(2).zip(x) {
            for k in span[0]..span[1] {
                y[self.rowval[k]] += self.nzval[k] * xc;
            }
        }
    }

    /// y += Aᵀ·x.
    pub fn tr_mul_add(&self, x: &[f64], y: &mut [f64]) {
        for (span, yc) in self.colptr.windows(2).zip(y.iter_mut()) {
            for k in span[0]..span[1] {
                *yc += self.nzval[k] * x[self.rowval[k]];
            }
        }
    }

    /// y += S·x for the symmetric S whose upper triangle this matrix stores.
    pub fn sym_upper_mul_add(&self, x: &[f64], y: &mut [f64]) {
        for c in 0..self.ncols {
            for k in self.colptr[c]..self.colptr[c + 1] {
                let r = self.rowval[k];
                y[r] += self.nzval[k] * x[c];
                if r != c {
                    y[c] += self.nzval[k] * x[r];
                }
            }
        }
    }

    fn to_clarabel(&self) -> ClCsc<f64> {
        ClCsc::new(
            self.nrows,
            self.ncols,
            self.colptr.clone(),
            self.rowval.clone(),
            self.nzval.clone(),
        )
    }
}

/// A QP instance: ½ zᵀPz + qᵀz, A_eq z = b_eq, lo ≤ z ≤ hi.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct QpProblem {
    /// Upper triangle (with diagonal) of the symmetric positive semidefinite P, n × n.
    pub p_upper: CscMatrix,
    /// Linear cost, length n.
    pub q: Vec<f64>,
    /// Equality matrix, m × n (m may be 0).
    pub a_eq: CscMatrix,
    /// Equality right-hand side, length m.
    pub b_eq: Vec<f64>,
    /// Lower bounds, length n (−∞ allowed; `null` in JSON).
    #[serde(with = "lower_bounds")]
    pub lo: Vec<f64>,
    /// Upper bounds, length n (+∞ allowed; `null` in JSON).
    #[serde(with = "upper_bounds")]
    pub hi: Vec<f64>,
}

/// Infinite bounds as `null`, since JSON has no infinity.
fn bounds_to_options<S: serde::Serializer>(v: &[f64], s: S) -> Result<S::Ok, S::Error> {
    let opts: Vec<Option<f64>> = v.iter().map(|x| x.is_finite().then_some(*x)).collect();
    opts.serialize(s)
}

mod lower_bounds {
    use serde::{Deserialize, Deserializer, Serializer};
    pub fn serialize<S: Serializer>(v: &[f64], s: S) -> Result<S::Ok, S::Error> {
        super::bounds_to_options(v, s)
    }
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
        let opts = Vec::<Option<f64>>::deserialize(d)?;
        Ok(opts
            .into_iter()
            .map(|x| x.unwrap_or(f64::NEG_INFINITY))
            .collect())
    }
}

mod upper_bounds {
    use serde::{Deserialize, Deserializer, Serializer};
    pub fn serialize<S: Serializer>(v: &[f64], s: S) -> Result<S::Ok, S::Error> {
        super::bounds_to_options(v, s)
    }
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
        let opts = Vec::<Option<f64>>::deserialize(d)?;
        Ok(opts
            .into_iter()
            .map(|x| x.unwrap_or(f64::INFINITY))
            .collect())
    }
}

impl QpProblem {
    /// A problem with the given matrices, zero vectors and no bounds.
    pub fn new(p_upper: CscMatrix, a_eq: CscMatrix) -> QpProblem {
        let n = p_upper.ncols;
        let m = a_eq.nrows;
        QpProblem {
            p_upper,
            q: vec![0.0; n],
            a_eq,
            b_eq: vec![0.0; m],
            lo: vec![f64::NEG_INFINITY; n],
            hi: vec![f64::INFINITY; n],
        }
    }

    /// Checks that no bound is NaN or on the wrong infinity and that lo ≤ hi.
    pub fn validate_bounds(&self) -> Result<(), QpError> {
        for i in 0..self.lo.len().min(self.hi.len()) {
            let (lo, hi) = (self.lo[i], self.hi[i]);
            if lo.is_nan() || lo == f64::INFINITY {
                return Err(QpError::NonFinite {
                    field: "lo",
                    index: i,
                    value: lo,
                });
            }
            if hi.is_nan() || hi == f64::NEG_INFINITY {
                return Err(QpError::NonFinite {
                    field: "hi",
                    index: i,
                    value: hi,
                });
            }
            if lo > hi {
                return Err(QpError::Bounds { index: i, lo, hi });
            }
        }
        Ok(())
    }

    /// Number of variables n.
    pub fn num_vars(&self) -> usize {
        self.p_upper.ncols
    }

    /// Number of equality rows m.
    pub fn num_eq(&self) -> usize {
        self.a_eq.nrows
    }

    /// Checks sizes, CSC structure, upper-triangularity of P, finiteness and lo ≤ hi.
    pub fn validate(&self) -> Result<(), QpError> {
        let n = self.num_vars();
        let dim = |field, got, expected| {
            if got == expected {
                Ok(())
            } else {
                Err(QpError::Dimension {
                    field,
                    got,
                    expected,
                })
            }
        };
        dim("p_upper rows", self.p_upper.nrows, n)?;
        dim("a_eq columns", self.a_eq.ncols, n)?;
        dim("q", self.q.len(), n)?;
        dim("b_eq", self.b_eq.len(), self.num_eq())?;
        dim("lo", self.lo.len(), n)?;
        dim("hi", self.hi.len(), n)?;
        self.p_upper.validate("p_upper")?;
        self.a_eq.validate("a_eq")?;
        for c in 0..n {
            for k in self.p_upper.colptr[c]..self.p_upper.colptr[c + 1] {
                if self.p_upper.rowval[k] > c {
                    return Err(QpError::Structure {
                        field: "p_upper",
                        message: format!(
                            "entry ({}, {c}) is below the diagonal; store the upper triangle only",
                            self.p_upper.rowval[k]
                        ),
                    });
                }
            }
        }
        let finite = |field, v: &[f64]| match v.iter().position(|x| !x.is_finite()) {
            Some(index) => Err(QpError::NonFinite {
                field,
                index,
                value: v[index],
            }),
            None => Ok(()),
        };
        finite("q", &self.q)?;
        finite("b_eq", &self.b_eq)?;
        self.validate_bounds()
    }

    /// Objective value ½ zᵀPz + qᵀz.
    pub fn objective(&self, z: &[f64]) -> f64 {
        let mut pz = vec![0.0; self.num_vars()];
        self.p_upper.sym_upper_mul_add(z, &mut pz);
        z.iter()
            .zip(&pz)
            .zip(&self.q)
            .map(|((zi, pzi), qi)| zi * (0.5 * pzi + qi))
            .sum()
    }
}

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
    last_used: u64,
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

    fn build(
        problem: &QpProblem,
        settings: DefaultSettings<f64>,
        tick: u64,
    ) -> Result<Instance, QpError> {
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
                &problem.p_upper.to_clarabel(),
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
            last_used: tick,
        })
    }
}

/// The default QP backend: clarabel's interior-point solver, one set-up instance per structure.
pub struct ClarabelQp {
    settings: ClarabelQpSettings,
    instances: Vec<Instance>,
    stats: QpStats,
    y_eq: Vec<f64>,
    w_bound: Vec<f64>,
    tick: u64,
}

impl ClarabelQp {
    /// A backend with the given settings; nothing is set up until the first solve.
    pub fn new(settings: ClarabelQpSettings) -> ClarabelQp {
        ClarabelQp {
            settings,
            instances: Vec::new(),
            stats: QpStats::default(),
            y_eq: Vec::new(),
            w_bound: Vec::new(),
            tick: 0,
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
        self.tick += 1;
        let found = self.instances.iter().position(|i| i.matches(problem));
        let setup = found.is_none();
        let idx = match found {
            Some(k) => {
                let inst = &mut self.instances[k];
                inst.fill(problem);
                let s = &mut inst.solver;
                let upd = s
                    .update_P(&problem.p_upper.nzval)
                    .and_then(|_| s.update_q(&problem.q))
                    .and_then(|_| s.update_A(&inst.a_nz))
                    .and_then(|_| s.update_b(&inst.b));
                upd.map_err(|e| QpError::Backend(e.to_string()))?;
                inst.last_used = self.tick;
                k
            }
            None => {
                let inst = Instance::build(problem, self.clarabel_settings(), self.tick)?;
                self.stats.setups_total += 1;
                if self.instances.len() >= self.settings.max_cached.max(1) {
                    let oldest = (0..self.instances.len())
                        .min_by_key(|&k| self.instances[k].last_used)
                        .expect("cache is not empty");
                    self.instances.swap_remove(oldest);
                }
                self.instances.push(inst);
                self.instances.len() - 1
            }
        };
        let inst = &mut self.instances[idx];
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

/// Largest violations of the KKT conditions at (z, y, w); all zero at an exact optimum.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct KktResiduals {
    /// max |A_eq z − b_eq|.
    pub eq_primal: f64,
    /// max violation of lo ≤ z ≤ hi.
    pub bound_primal: f64,
    /// max |P z + q + A_eqᵀ y + w|.
    pub stationarity: f64,
    /// max wrong-signed bound multiplier (w_i > 0 needs a finite hi_i, w_i < 0 a finite lo_i).
    pub dual_sign: f64,
    /// max of w_i⁺·(hi_i − z_i) and w_i⁻·(z_i − lo_i).
    pub complementarity: f64,
}

impl KktResiduals {
    /// The largest of the five residuals.
    pub fn max(&self) -> f64 {
        self.eq_primal
            .max(self.bound_primal)
            .max(self.stationarity)
            .max(self.dual_sign)
            .max(self.complementarity)
    }
}

/// KKT residuals of `problem` at primal `z`, equality multipliers `y_eq` and bound multipliers
/// `w_bound` (convention in the module doc).
pub fn kkt_residuals(
    problem: &QpProblem,
    z: &[f64],
    y_eq: &[f64],
    w_bound: &[f64],
) -> Result<KktResiduals, QpError> {
    problem.validate()?;
    let n = problem.num_vars();
    let m = problem.num_eq();
    for (field, got, expected) in [
        ("z", z.len(), n),
        ("y_eq", y_eq.len(), m),
        ("w_bound", w_bound.len(), n),
    ] {
        if got != expected {
            return Err(QpError::Dimension {
                field,
                got,
                expected,
            });
        }
    }
    let mut r = KktResiduals::default();
    let mut az = problem.b_eq.iter().map(|b| -b).collect::<Vec<f64>>();
    problem.a_eq.mul_add(z, &mut az);
    r.eq_primal = az.iter().fold(0.0, |a, x| a.max(x.abs()));
    let mut grad = problem.q.clone();
    problem.p_upper.sym_upper_mul_add(z, &mut grad);
    problem.a_eq.tr_mul_add(y_eq, &mut grad);
    for i in 0..n {
        let (lo, hi, zi, wi) = (problem.lo[i], problem.hi[i], z[i], w_bound[i]);
        r.stationarity = r.stationarity.max((grad[i] + wi).abs());
        r.bound_primal = r.bound_primal.max(lo - zi).max(zi - hi);
        if wi > 0.0 {
            if hi.is_finite() {
                r.complementarity = r.complementarity.max(wi * (hi - zi).abs());
            } else {
                r.dual_sign = r.dual_sign.max(wi);
            }
        } else if wi < 0.0 {
            if lo.is_finite() {
                r.complementarity = r.complementarity.max(-wi * (zi - lo).abs());
            } else {
                r.dual_sign = r.dual_sign.max(-wi);
            }
        }
    }
    Ok(r)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn solve(problem: &QpProblem) -> (ClarabelQp, QpStatus, Vec<f64>) {
        let mut s = ClarabelQp::default();
        let mut z = vec![0.0; problem.num_vars()];
        let st = s.solve(problem, &mut z).unwrap();
        (s, st, z)
    }

    #[test]
    fn csc_helpers() {
        let a =
            CscMatrix::from_triplets(3, 2, &[(2, 0, 1.0), (0, 0, 2.0), (1, 1, 0.0), (2, 0, 0.5)])
                .unwrap();
        assert_eq!(a.colptr, vec![0, 2, 3]);
        assert_eq!(a.rowval, vec![0, 2, 1]);
        assert_eq!(a.nzval, vec![2.0, 1.5, 0.0], "duplicates summed, zero kept");
        assert_eq!(a.index_of(2, 0), Some(1));
        assert_eq!(a.index_of(1, 0), None);
        assert_eq!(a.index_of(1, 1), Some(2));
        let mut y = vec![0.0; 3];
        a.mul_add(&[1.0, 2.0], &mut y);
        assert_eq!(y, vec![2.0, 0.0, 1.5]);
        let mut x = vec![0.0; 2];
        a.tr_mul_add(&[1.0, 1.0, 2.0], &mut x);
        assert_eq!(x, vec![5.0, 0.0]);
        assert!(CscMatrix::from_triplets(2, 2, &[(2, 0, 1.0)]).is_err());
        let mut bad = a.clone();
        bad.rowval.swap(0, 1);
        assert!(matches!(
            bad.validate("a"),
            Err(QpError::Structure { field: "a", .. })
        ));
    }

    /// min ½(z0² + z1²) − z0 − z1 s.t. z0 + z1 = 1, z1 ≤ 0.2 ⇒ z = (0.8, 0.2), y = 0.2, w1 = 0.6:
    /// stationarity z0 − 1 + y = 0, z1 − 1 + y + w1 = 0.
    #[test]
    fn analytic_qp() {
        let p = CscMatrix::from_triplets(2, 2, &[(0, 0, 1.0), (1, 1, 1.0)]).unwrap();
        let a = CscMatrix::from_triplets(1, 2, &[(0, 0, 1.0), (0, 1, 1.0)]).unwrap();
        let mut prob = QpProblem::new(p, a);
        prob.q = vec![-1.0, -1.0];
        prob.b_eq = vec![1.0];
        prob.hi[1] = 0.2;
        let (s, st, z) = solve(&prob);
        assert_eq!(st, QpStatus::Solved);
        // Interior-point accuracy at tolerance 1e-9.
        assert!(
            (z[0] - 0.8).abs() < 1e-7 && (z[1] - 0.2).abs() < 1e-7,
            "{z:?}"
        );
        assert!(
            (s.eq_multipliers()[0] - 0.2).abs() < 1e-7,
            "{:?}",
            s.eq_multipliers()
        );
        let w = s.bound_multipliers();
        assert!(w[0].abs() < 1e-7 && (w[1] - 0.6).abs() < 1e-7, "{w:?}");
        assert!((s.stats().objective - (0.5 * (0.64 + 0.04) - 1.0)).abs() < 1e-7);
        assert!((prob.objective(&z) - s.stats().objective).abs() < 1e-7);
        assert!(s.stats().setup && s.stats().iterations > 0);
        // Settings and problems are plain serde data.
        let set = ClarabelQpSettings::default();
        let back: ClarabelQpSettings =
            serde_json::from_str(&serde_json::to_string(&set).unwrap()).unwrap();
        assert_eq!(back, set);
        let back: QpProblem = serde_json::from_str(&serde_json::to_string(&prob).unwrap()).unwrap();
        assert_eq!(back, prob, "±∞ bounds survive JSON as null");
    }

    fn random_problem(rng: &mut ChaCha8Rng, n: usize, m: usize) -> QpProblem {
        // Banded P, strictly diagonally dominant (off-diagonals in [−1, 1], diagonal 2·bw + 1),
        // hence positive definite.
        let bw = 3;
        let mut trip = Vec::new();
        for c in 0..n {
            for r in c.saturating_sub(bw)..c {
                trip.push((r, c, rng.random_range(-1.0..1.0)));
            }
            trip.push((c, c, 2.0 * bw as f64 + 1.0));
        }
        let p = CscMatrix::from_triplets(n, n, &trip).unwrap();
        let mut atrip = Vec::new();
        for r in 0..m {
            for c in 0..n {
                if rng.random_range(0.0..1.0) < 0.3 {
                    atrip.push((r, c, rng.random_range(-1.0..1.0)));
                }
            }
            atrip.push((r, r, 1.0 + rng.random_range(0.0..1.0)));
        }
        let a = CscMatrix::from_triplets(m, n, &atrip).unwrap();
        let mut prob = QpProblem::new(p, a);
        prob.q = (0..n).map(|_| rng.random_range(-10.0..10.0)).collect();
        prob.b_eq = (0..m).map(|_| rng.random_range(-0.5..0.5)).collect();
        for i in 0..n {
            match i % 4 {
                0 => {
                    prob.lo[i] = -0.3;
                    prob.hi[i] = 0.3;
                }
                1 => prob.lo[i] = -0.2,
                2 => prob.hi[i] = 0.25,
                _ => {}
            }
        }
        prob
    }

    #[test]
    fn random_qp_satisfies_kkt_with_active_bounds() {
        let mut rng = ChaCha8Rng::seed_from_u64(42);
        for trial in 0..5 {
            let prob = random_problem(&mut rng, 40, 10);
            let (s, st, z) = solve(&prob);
            assert_eq!(st, QpStatus::Solved, "trial {trial}");
            let r = kkt_residuals(&prob, &z, s.eq_multipliers(), s.bound_multipliers()).unwrap();
            println!(
                "trial {trial}: KKT {r:?}, iterations {}",
                s.stats().iterations
            );
            // Scale: |q| ≤ 10, |P| ≤ 13, multipliers O(10); 1e-7 is ~1e-9 relative.
            assert!(r.max() < 1e-7, "trial {trial}: {r:?}");
            let active = (0..40)
                .filter(|&i| {
                    (prob.hi[i].is_finite() && (prob.hi[i] - z[i]).abs() < 1e-6)
                        || (prob.lo[i].is_finite() && (z[i] - prob.lo[i]).abs() < 1e-6)
                })
                .count();
            assert!(active >= 3, "trial {trial}: only {active} active bounds");
            // Perturbing the KKT point is detected (the residual check can fail).
            let mut z2 = z.clone();
            z2[5] += 1e-3;
            let r2 = kkt_residuals(&prob, &z2, s.eq_multipliers(), s.bound_multipliers()).unwrap();
            assert!(r2.max() > 1e-4);
        }
    }

    #[test]
    fn value_updates_reuse_the_setup_and_match_fresh_solves() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut prob = random_problem(&mut rng, 30, 8);
        let mut warm = ClarabelQp::default();
        let mut z = vec![0.0; 30];
        assert_eq!(warm.solve(&prob, &mut z).unwrap(), QpStatus::Solved);
        for step in 0..4 {
            // New values on the same pattern, including a structural zero that becomes nonzero.
            for v in prob.a_eq.nzval.iter_mut() {
                *v *= 1.0 + 0.1 * rng.random_range(-1.0..1.0);
            }
            prob.a_eq.nzval[step] = 0.0;
            for v in prob.q.iter_mut() {
                *v += rng.random_range(-1.0..1.0);
            }
            let d = prob.p_upper.index_of(3, 3).unwrap();
            prob.p_upper.nzval[d] += 1.0;
            prob.lo[0] = -0.1 * (step as f64 + 1.0);
            let st = warm.solve(&prob, &mut z).unwrap();
            assert_eq!(st, QpStatus::Solved);
            assert!(!warm.stats().setup, "same structure must reuse the setup");
            let (_, _, zf) = solve(&prob);
            let diff = z
                .iter()
                .zip(&zf)
                .fold(0.0f64, |a, (x, y)| a.max((x - y).abs()));
            // Both at tolerance 1e-9 of O(1) solutions.
            assert!(diff < 1e-7, "step {step}: {diff}");
        }
        assert_eq!(warm.stats().setups_total, 1);
        // Pinning a variable (lo = hi) is a new structure; toggling back reuses the first one.
        let free_lo = prob.lo[1];
        prob.lo[1] = 0.05;
        prob.hi[1] = 0.05;
        assert_eq!(warm.solve(&prob, &mut z).unwrap(), QpStatus::Solved);
        assert!(warm.stats().setup);
        assert!((z[1] - 0.05).abs() < 1e-9, "pinned value {}", z[1]);
        let r = kkt_residuals(&prob, &z, warm.eq_multipliers(), warm.bound_multipliers()).unwrap();
        assert!(r.max() < 1e-7, "{r:?}");
        prob.lo[1] = free_lo;
        prob.hi[1] = f64::INFINITY;
        assert_eq!(warm.solve(&prob, &mut z).unwrap(), QpStatus::Solved);
        assert!(!warm.stats().setup);
        prob.lo[1] = 0.07;
        prob.hi[1] = 0.07;
        assert_eq!(warm.solve(&prob, &mut z).unwrap(), QpStatus::Solved);
        assert!(!warm.stats().setup && (z[1] - 0.07).abs() < 1e-9);
        assert_eq!(warm.stats().setups_total, 2);
    }

    #[test]
    fn infeasible_and_unbounded_fail_cleanly() {
        // z0 + z1 = 5 with 0 ≤ z ≤ 1.
        let p = CscMatrix::from_triplets(2, 2, &[(0, 0, 1.0), (1, 1, 1.0)]).unwrap();
        let a = CscMatrix::from_triplets(1, 2, &[(0, 0, 1.0), (0, 1, 1.0)]).unwrap();
        let mut prob = QpProblem::new(p, a);
        prob.b_eq = vec![5.0];
        prob.lo = vec![0.0, 0.0];
        prob.hi = vec![1.0, 1.0];
        let mut s = ClarabelQp::default();
        let mut z = vec![123.0, 456.0];
        assert_eq!(s.solve(&prob, &mut z).unwrap(), QpStatus::Failed);
        assert_eq!(s.stats().termination, QpTermination::PrimalInfeasible);
        assert_eq!(z, vec![123.0, 456.0], "z_out untouched on failure");
        // Unbounded: linear cost on a free direction with zero curvature.
        let p = CscMatrix::from_triplets(2, 2, &[(0, 0, 1.0), (1, 1, 0.0)]).unwrap();
        let mut prob = QpProblem::new(p, CscMatrix::empty(0, 2));
        prob.q = vec![0.0, 1.0];
        assert_eq!(s.solve(&prob, &mut z).unwrap(), QpStatus::Failed);
        assert_eq!(s.stats().termination, QpTermination::DualInfeasible);
    }

    #[test]
    fn malformed_input_is_an_error() {
        let p = CscMatrix::from_triplets(2, 2, &[(0, 0, 1.0), (1, 1, 1.0)]).unwrap();
        let mut prob = QpProblem::new(p, CscMatrix::empty(0, 2));
        let mut s = ClarabelQp::default();
        let mut z = vec![0.0; 2];
        prob.q[1] = f64::NAN;
        assert!(matches!(
            s.solve(&prob, &mut z),
            Err(QpError::NonFinite {
                field: "q",
                index: 1,
                ..
            })
        ));
        prob.q[1] = 0.0;
        prob.lo[0] = 1.0;
        prob.hi[0] = 0.0;
        assert!(matches!(
            s.solve(&prob, &mut z),
            Err(QpError::Bounds { index: 0, .. })
        ));
        prob.lo[0] = f64::NEG_INFINITY;
        prob.hi[0] = f64::INFINITY;
        assert!(matches!(
            s.solve(&prob, &mut [0.0; 3]),
            Err(QpError::Dimension { field: "z_out", .. })
        ));
        let lower =
            CscMatrix::from_triplets(2, 2, &[(0, 0, 1.0), (1, 0, 0.5), (1, 1, 1.0)]).unwrap();
        prob.p_upper = lower;
        let e = s.solve(&prob, &mut z).unwrap_err();
        assert!(e.to_string().contains("below the diagonal"), "{e}");
    }

    /// Zero rows in A_eq (b = 0) and variables pinned at both bounds still solve; the MPC's
    /// fixed pattern may leave such rows.
    #[test]
    fn empty_rows_and_pins() {
        let p =
            CscMatrix::from_triplets(3, 3, &[(0, 0, 2.0), (0, 1, 0.5), (1, 1, 1.0), (2, 2, 1.0)])
                .unwrap();
        let a = CscMatrix::from_triplets(2, 3, &[(0, 0, 1.0), (0, 2, 1.0), (1, 1, 0.0)]).unwrap();
        let mut prob = QpProblem::new(p, a);
        prob.q = vec![1.0, -2.0, 0.5];
        prob.b_eq = vec![1.0, 0.0];
        prob.lo[2] = 0.4;
        prob.hi[2] = 0.4;
        let (s, st, z) = solve(&prob);
        assert_eq!(st, QpStatus::Solved);
        // z2 = 0.4, z0 = 0.6, z1 minimises ½z1² + 0.5·0.6·z1 − 2z1 ⇒ z1 = 2 − 0.3 = 1.7.
        assert!(
            (z[0] - 0.6).abs() < 1e-7 && (z[1] - 1.7).abs() < 1e-7 && (z[2] - 0.4).abs() < 1e-9,
            "{z:?}"
        );
        let r = kkt_residuals(&prob, &z, s.eq_multipliers(), s.bound_multipliers()).unwrap();
        assert!(r.max() < 1e-7, "{r:?}");
    }
}
