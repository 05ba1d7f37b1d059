//! What the fast backend computes from the sparse problem's values: the states the dynamics give
//! for chosen inputs, the adjoint (multipliers) of the dynamics, gradient and objective, and the
//! checks that the values fit the recognised structure.

use super::layout::Structure;
use crate::qp::{QpError, QpProblem};

/// Fills the states of `z` from x_0 = b_0 and x_{k+1} = c_k + A_k x_k + B_k u (−A, −B stored),
/// with the inputs already in `z`: row by row of x_{k+1}, its sum in a register, the terms in
/// their order in `a` and then `b` (`Structure::dynamics`).
pub(super) fn simulate(s: &Structure, problem: &QpProblem, z: &mut [f64]) {
    let nx = s.nx;
    let a_nz = &problem.a_eq.nzval;
    let b = &problem.b_eq;
    // The terms are read without bounds checks: their positions are in A_eq's pattern and their
    // variables in z (`Structure::recognise`).
    assert!(a_nz.len() == s.a_entries() && z.len() == s.n && b.len() == s.m);
    z[..nx].copy_from_slice(&b[..nx]);
    for k in 0..s.stages {
        let (rowptr, terms) = (&s.dynamics_rowptr[k], &s.dynamics[k]);
        for r in 0..nx {
            let mut acc = b[(k + 1) * nx + r];
            for &(pos, v) in &terms[rowptr[r] as usize..rowptr[r + 1] as usize] {
                // SAFETY: pos < a_nz.len() and v < z.len() (asserted above, with `recognise`).
                let (a, x) = unsafe {
                    (
                        *a_nz.get_unchecked(pos as usize),
                        *z.get_unchecked(v as usize),
                    )
                };
                acc -= a * x;
            }
            z[(k + 1) * nx + r] = acc;
        }
    }
}

/// Costates from the states' stationarity, backwards (y_k = −∇_{x_k} f − (−A_k)ᵀ y_{k+1}), and
/// the reduced gradient of every input: mu = ∇_u f + (−B)ᵀ y. Each entry's sum is kept in a
/// register, its terms in their order in `a` (`Structure::adjoint`) and, for mu, stage by stage
/// in their order in `b` (`Structure::inputs`).
pub(super) fn adjoint(
    s: &Structure,
    problem: &QpProblem,
    grad: &[f64],
    y: &mut [f64],
    mu: &mut [f64],
) {
    let (nx, sv) = (s.nx, s.sv);
    let a_nz = &problem.a_eq.nzval;
    let big_n = s.stages;
    // The terms are read without bounds checks: their positions are in A_eq's pattern and their
    // costates in y (rows of x_1 … x_N, `Structure::recognise`).
    assert!(a_nz.len() == s.a_entries() && grad.len() == s.n);
    assert!(y.len() == s.m && s.m == (big_n + 1) * nx && mu.len() == s.nu);
    for r in 0..nx {
        y[big_n * nx + r] = -grad[big_n * nx + r];
    }
    for k in (0..big_n).rev() {
        let (colptr, terms) = (&s.adjoint_colptr[k], &s.adjoint[k]);
        for c in 0..nx {
            let mut acc = -grad[k * nx + c];
            for &(pos, at) in &terms[colptr[c] as usize..colptr[c + 1] as usize] {
                // SAFETY: pos < a_nz.len() and at < y.len() (asserted above, with `recognise`).
                let (a, v) = unsafe {
                    (
                        *a_nz.get_unchecked(pos as usize),
                        *y.get_unchecked(at as usize),
                    )
                };
                acc -= a * v;
            }
            y[k * nx + c] = acc;
        }
    }
    let (colptr, terms) = (&s.inputs_colptr, &s.inputs);
    for (u, out) in mu.iter_mut().enumerate() {
        let mut acc = grad[sv + u];
        for &(pos, at) in &terms[colptr[u] as usize..colptr[u + 1] as usize] {
            // SAFETY: as above.
            let (a, v) = unsafe {
                (
                    *a_nz.get_unchecked(pos as usize),
                    *y.get_unchecked(at as usize),
                )
            };
            acc += a * v;
        }
        *out = acc;
    }
}

/// grad = P z + q.
pub(super) fn gradient(problem: &QpProblem, z: &[f64], grad: &mut [f64]) {
    grad.copy_from_slice(&problem.q);
    problem.p_upper.sym_upper_mul_add(z, grad);
}

/// ½ zᵀPz + qᵀz = ½ zᵀ(grad + q) with grad = Pz + q.
pub(super) fn objective(problem: &QpProblem, z: &[f64], grad: &[f64]) -> f64 {
    0.5 * z
        .iter()
        .zip(grad)
        .zip(&problem.q)
        .map(|((z, g), q)| z * (g + q))
        .sum::<f64>()
}

/// Lengths, finiteness and bound order of a problem whose sparsity pattern is known to be valid.
pub(super) fn validate_values(problem: &QpProblem) -> Result<(), QpError> {
    let n = problem.num_vars();
    let m = problem.num_eq();
    for (field, got, expected) in [
        ("q", problem.q.len(), n),
        ("b_eq", problem.b_eq.len(), m),
        ("lo", problem.lo.len(), n),
        ("hi", problem.hi.len(), n),
        (
            "p_upper nzval",
            problem.p_upper.nzval.len(),
            problem.p_upper.rowval.len(),
        ),
        (
            "a_eq nzval",
            problem.a_eq.nzval.len(),
            problem.a_eq.rowval.len(),
        ),
    ] {
        if got != expected {
            return Err(QpError::Dimension {
                field,
                got,
                expected,
            });
        }
    }
    for (field, v) in [
        ("p_upper", &problem.p_upper.nzval),
        ("a_eq", &problem.a_eq.nzval),
        ("q", &problem.q),
        ("b_eq", &problem.b_eq),
    ] {
        if let Some(index) = v.iter().position(|x| !x.is_finite()) {
            return Err(QpError::NonFinite {
                field,
                index,
                value: v[index],
            });
        }
    }
    problem.validate_bounds()
}

/// Checks the values the structure relies on: unit identities and free states.
pub(super) fn check_values(s: &Structure, problem: &QpProblem) -> Result<(), QpError> {
    for (c, &pos) in s.ident.iter().enumerate() {
        let v = problem.a_eq.nzval[pos as usize];
        if v != 1.0 {
            return Err(QpError::Structure {
                field: "a_eq",
                message: format!("FastQp needs coefficient 1 for state variable {c}, got {v}"),
            });
        }
    }
    for c in 0..s.sv {
        if problem.lo[c] != f64::NEG_INFINITY || problem.hi[c] != f64::INFINITY {
            return Err(QpError::Structure {
                field: "lo/hi",
                message: format!(
                    "FastQp supports bounds on inputs only; state variable {c} has some"
                ),
            });
        }
    }
    Ok(())
}
