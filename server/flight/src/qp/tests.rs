//! The clarabel backend on analytic and random problems, judged by the KKT check.

use super::*;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn solve(problem: &QpProblem) -> (ClarabelQp, QpStatus, Vec<f64>) {
    let mut s = ClarabelQp::default();
    let mut z = vec![0.0; problem.num_vars()];
    let st = s.solve(problem, &mut z).unwrap();
    (s, st, z)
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
    // Settings are plain serde data.
    let set = ClarabelQpSettings::default();
    let back: ClarabelQpSettings =
        serde_json::from_str(&serde_json::to_string(&set).unwrap()).unwrap();
    assert_eq!(back, set);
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
    let lower = CscMatrix::from_triplets(2, 2, &[(0, 0, 1.0), (1, 0, 0.5), (1, 1, 1.0)]).unwrap();
    prob.p_upper = lower;
    let e = s.solve(&prob, &mut z).unwrap_err();
    assert!(e.to_string().contains("below the diagonal"), "{e}");
}

/// Zero rows in A_eq (b = 0) and variables pinned at both bounds still solve; the MPC's
/// fixed pattern may leave such rows.
#[test]
fn empty_rows_and_pins() {
    let p = CscMatrix::from_triplets(3, 3, &[(0, 0, 2.0), (0, 1, 0.5), (1, 1, 1.0), (2, 2, 1.0)])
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
