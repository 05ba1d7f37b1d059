//! What the fast backend computes from the sparse problem's values: the states the dynamics give
//! for chosen inputs, the adjoint (multipliers) of the dynamics, gradient and objective, and the
//! checks that the values fit the recognised structure.

use super::layout::Structure;
use crate::qp::{QpError, QpProblem};

/// Fills the states of `z` from x_0 = b_0 and x_{k+1} = c_k + A_k x_k + B_k u (−A, −B stored),
/// with the inputs already in `z`.
pub(super) fn simulate(s: &Structure, problem: &QpProblem, z: &mut [f64]) {
    let (nx, sv) = (s.nx, s.sv);
    let a_nz = &problem.a_eq.nzval;
    let b = &problem.b_eq;
    z[..nx].copy_from_slice(&b[..nx]);
    for k in 0..s.stages {
        let (now, next) = z.split_at_mut((k + 1) * nx);
        let (next_x, inputs) = next.split_at_mut(sv - (k + 1) * nx);
        let next_x = &mut next_x[..nx];
        next_x.copy_from_slice(&b[(k + 1) * nx..(k + 2) * nx]);
        for e in &s.a[k] {
            next_x[e.row as usize] -= a_nz[e.pos as usize] * now[k * nx + e.col as usize];
        }
        for e in &s.b[k] {
            next_x[e.row as usize] -= a_nz[e.pos as usize] * inputs[e.col as usize];
        }
    }
}

/// Costates from the states' stationarity, backwards (y_k = −∇_{x_k} f − (−A_k)ᵀ y_{k+1}), and
/// the reduced gradient of every input: mu = ∇_u f + (−B)ᵀ y.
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
    for r in 0..nx {
        y[big_n * nx + r] = -grad[big_n * nx + r];
    }
    for k in (0..big_n).rev() {
        let (now, next) = y.split_at_mut((k + 1) * nx);
        let now = &mut now[k * nx..];
        for r in 0..nx {
            now[r] = -grad[k * nx + r];
        }
        for e in &s.a[k] {
            now[e.col as usize] -= a_nz[e.pos as usize] * next[e.row as usize];
        }
    }
    mu.copy_from_slice(&grad[sv..]);
    for k in 0..big_n {
        for e in &s.b[k] {
            mu[e.col as usize] += a_nz[e.pos as usize] * y[(k + 1) * nx + e.row as usize];
        }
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
