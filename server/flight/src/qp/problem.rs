//! The QP instance the MPC builds and every backend solves, with its validation.

use super::{CscMatrix, QpError};

/// A QP instance: ½ zᵀPz + qᵀz, A_eq z = b_eq, lo ≤ z ≤ hi.
#[derive(Debug, Clone, PartialEq)]
pub struct QpProblem {
    /// Upper triangle (with diagonal) of the symmetric positive semidefinite P, n × n.
    pub p_upper: CscMatrix,
    /// Linear cost, length n.
    pub q: Vec<f64>,
    /// Equality matrix, m × n (m may be 0).
    pub a_eq: CscMatrix,
    /// Equality right-hand side, length m.
    pub b_eq: Vec<f64>,
    /// Lower bounds, length n (−∞ allowed).
    pub lo: Vec<f64>,
    /// Upper bounds, length n (+∞ allowed).
    pub hi: Vec<f64>,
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
