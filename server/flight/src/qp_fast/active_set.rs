//! The active-set stages over the input boxes: block principal pivoting, warm-started from the
//! previous solve, and the primal active-set method it falls back to (which always terminates).

use super::{Bound, Setup};
use crate::qp::QpProblem;

/// Outcome of an active-set stage.
pub(super) enum Stage {
    Converged,
    NotConverged,
    Failed,
}

/// Tolerances of one solve.
#[derive(Clone, Copy)]
pub(super) struct Tolerances {
    pub(super) primal: f64,
    pub(super) dual: f64,
}

impl Tolerances {
    fn primal_at(&self, bound: f64) -> f64 {
        self.primal * (1.0 + bound.abs())
    }
}

impl Setup {
    /// Block principal pivoting (Júdice & Pires 1994) from the active set in `bound`: solve with
    /// that set fixed, collect the infeasible components V (free ones beyond a bound, fixed ones
    /// whose multiplier has the wrong sign) and exchange them all — the primal-dual active-set
    /// step — while |V| keeps falling (allowing `patience` non-improving steps), otherwise
    /// exchange only the last one (Murty's rule, which cannot cycle on the positive definite
    /// reduced Hessian). Converged when V is empty.
    pub(super) fn pivoting(
        &mut self,
        problem: &QpProblem,
        tol: Tolerances,
        max: u32,
        solves: &mut u32,
        budget: u32,
    ) -> Stage {
        let sv = self.structure.sv;
        let nu = self.structure.nu;
        let patience = 3;
        let mut best = usize::MAX;
        let mut left = patience;
        for _ in 0..max {
            if *solves >= budget {
                return Stage::NotConverged;
            }
            *solves += 1;
            self.fix_at_bounds(problem);
            if self.solve_fixed(problem).is_err() {
                return Stage::Failed;
            }
            // The exchange each infeasible component wants.
            let mut count = 0;
            let mut last = None;
            for u in 0..nu {
                let (lo, hi) = (problem.lo[sv + u], problem.hi[sv + u]);
                let (zu, mu) = (self.z[sv + u], self.mu[u]);
                let next = match self.bound[u] {
                    Bound::Lower if mu < -tol.dual => Bound::Free,
                    Bound::Upper if mu > tol.dual => Bound::Free,
                    Bound::Free if zu < lo - tol.primal_at(lo) => Bound::Lower,
                    Bound::Free if zu > hi + tol.primal_at(hi) => Bound::Upper,
                    _ => continue,
                };
                self.pending[u] = Some(next);
                count += 1;
                last = Some(u);
            }
            let Some(last) = last else {
                return Stage::Converged;
            };
            let all = if count < best {
                best = count;
                left = patience;
                true
            } else if left > 0 {
                left -= 1;
                true
            } else {
                false
            };
            for (u, pending) in self.pending.iter_mut().enumerate() {
                if let Some(next) = pending.take()
                    && (all || u == last)
                {
                    self.bound[u] = next;
                }
            }
        }
        Stage::NotConverged
    }

    /// The classical primal active-set method from the projection of the last kernel solution:
    /// every step stays feasible and lowers the objective, so it terminates.
    pub(super) fn primal_active_set(
        &mut self,
        problem: &QpProblem,
        tol: Tolerances,
        solves: &mut u32,
        budget: u32,
    ) -> Stage {
        let nu = self.structure.nu;
        let sv = self.structure.sv;
        for u in 0..nu {
            let (lo, hi) = (problem.lo[sv + u], problem.hi[sv + u]);
            let v = self.z[sv + u].clamp(lo, hi);
            self.u_cur[u] = v;
            if self.bound[u] != Bound::Pinned {
                self.bound[u] = if v == lo {
                    Bound::Lower
                } else if v == hi {
                    Bound::Upper
                } else {
                    Bound::Free
                };
            }
        }
        loop {
            if *solves >= budget {
                return Stage::NotConverged;
            }
            *solves += 1;
            self.fix_at_bounds(problem);
            if self.solve_fixed(problem).is_err() {
                return Stage::Failed;
            }
            let mut alpha = 1.0;
            let mut blocking = None;
            for u in 0..nu {
                if self.bound[u] != Bound::Free {
                    continue;
                }
                let (lo, hi) = (problem.lo[sv + u], problem.hi[sv + u]);
                let p = self.z[sv + u] - self.u_cur[u];
                if p < 0.0 && lo.is_finite() {
                    let a = (lo - self.u_cur[u]) / p;
                    if a < alpha {
                        alpha = a;
                        blocking = Some((u, Bound::Lower));
                    }
                } else if p > 0.0 && hi.is_finite() {
                    let a = (hi - self.u_cur[u]) / p;
                    if a < alpha {
                        alpha = a;
                        blocking = Some((u, Bound::Upper));
                    }
                }
            }
            if let Some((ub, which)) = blocking {
                let alpha = alpha.max(0.0);
                for u in 0..nu {
                    if self.bound[u] == Bound::Free {
                        let p = self.z[sv + u] - self.u_cur[u];
                        self.u_cur[u] += alpha * p;
                    }
                }
                self.bound[ub] = which;
                continue;
            }
            // Full step: z is optimal for this working set; drop the worst wrong-signed bound.
            for u in 0..nu {
                self.u_cur[u] = self.z[sv + u];
            }
            let mut worst = None;
            let mut worst_mu = tol.dual;
            for u in 0..nu {
                let wrong = match self.bound[u] {
                    Bound::Lower => -self.mu[u],
                    Bound::Upper => self.mu[u],
                    _ => continue,
                };
                if wrong > worst_mu {
                    worst_mu = wrong;
                    worst = Some(u);
                }
            }
            match worst {
                Some(u) => self.bound[u] = Bound::Free,
                None => return Stage::Converged,
            }
        }
    }
}
