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

/// grad = P z + q, with P's upper triangle traversed as `CscMatrix::sym_upper_mul_add` does
/// (column by column, each column's entries in order: P_rc z_c into grad_r, and P_rc z_r into
/// grad_c when r ≠ c), so every entry receives the same additions in the same order. Column c
/// is the last to add into grad_c before later columns' entries of row c do, so grad_c is
/// summed in a register over its column; P's pattern is read without bounds checks.
pub(super) fn gradient(s: &Structure, problem: &QpProblem, z: &[f64], grad: &mut [f64]) {
    let p = &problem.p_upper;
    let n = s.n;
    // The pattern is the one `QpProblem::validate` accepted when the structure was recognised
    // (`Structure::matches`): columns in order within nzval, rows below n.
    assert!(p.ncols == n && z.len() == n && grad.len() == n && p.colptr.len() == n + 1);
    assert!(p.colptr[n] == p.nzval.len() && p.rowval.len() == p.nzval.len());
    grad.copy_from_slice(&problem.q);
    for c in 0..n {
        let zc = z[c];
        let mut acc = grad[c];
        for k in p.colptr[c]..p.colptr[c + 1] {
            // SAFETY: k < nzval.len() = rowval.len() (colptr is non-decreasing up to
            // colptr[n] = nzval.len()) and r < n = z.len() = grad.len() (validated pattern).
            unsafe {
                let r = *p.rowval.get_unchecked(k);
                let v = *p.nzval.get_unchecked(k);
                if r == c {
                    acc += v * zc;
                } else {
                    *grad.get_unchecked_mut(r) += v * zc;
                    acc += v * *z.get_unchecked(r);
                }
            }
        }
        grad[c] = acc;
    }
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
        if !all_finite(v)
            && let Some(index) = v.iter().position(|x| !x.is_finite())
        {
            return Err(QpError::NonFinite {
                field,
                index,
                value: v[index],
            });
        }
    }
    if bounds_in_order(&problem.lo, &problem.hi) {
        Ok(())
    } else {
        // Some bound is wrong: the problem's own check names it.
        problem.validate_bounds()
    }
}

/// True when every value is finite, found without a branch per value: x · 0 is ±0 for a finite
/// x and NaN otherwise, and four lanes of such sums stay 0 only if all are (the first non-finite
/// value is then looked up by the caller).
pub(super) fn all_finite(v: &[f64]) -> bool {
    let mut acc = [0.0f64; 4];
    let mut chunks = v.chunks_exact(4);
    for c in &mut chunks {
        for l in 0..4 {
            acc[l] += c[l] * 0.0;
        }
    }
    for (l, x) in chunks.remainder().iter().enumerate() {
        acc[l] += x * 0.0;
    }
    acc.iter().all(|a| *a == 0.0)
}

/// True when `QpProblem::validate_bounds` would pass (lo not NaN or +∞, hi not NaN or −∞,
/// lo ≤ hi), found without a branch per bound.
fn bounds_in_order(lo: &[f64], hi: &[f64]) -> bool {
    lo.iter().zip(hi).fold(true, |ok, (&l, &h)| {
        ok & (l <= h) & (l != f64::INFINITY) & (h != f64::NEG_INFINITY)
    })
}

/// Checks the values the structure relies on: unit identities and free states.
pub(super) fn check_values(s: &Structure, problem: &QpProblem) -> Result<(), QpError> {
    let a_nz = &problem.a_eq.nzval;
    // Branch-free scans first; the loops below name the first offending value.
    let ones = s
        .ident
        .iter()
        .fold(true, |ok, &pos| ok & (a_nz[pos as usize] == 1.0));
    let (lo, hi) = (&problem.lo[..s.sv], &problem.hi[..s.sv]);
    let free = lo.iter().zip(hi).fold(true, |ok, (&l, &h)| {
        ok & (l == f64::NEG_INFINITY) & (h == f64::INFINITY)
    });
    if ones && free {
        return Ok(());
    }
    for (c, &pos) in s.ident.iter().enumerate() {
        let v = a_nz[pos as usize];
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
