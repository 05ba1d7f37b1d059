//! An independent optimality check: KKT residuals of a candidate solution, used by the tests and
//! benches to judge either backend without trusting its own status.

use serde::{Deserialize, Serialize};

use super::{QpError, QpProblem};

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
