//! FastQp on random multistage problems against clarabel, and its handling of bad input.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::layout::{InputGroup, StageLayout};
use super::{FastQp, FastQpSettings};
use crate::qp::{
    ClarabelQp, ClarabelQpSettings, CscMatrix, QpError, QpProblem, QpSolver, QpStatus,
    kkt_residuals,
};

const NX: usize = 4;
const STAGES: usize = 5;

/// Groups like the MPC's: a new input per stage, one held over the tail, a slow one held over
/// three stages and rate-coupled to the next.
fn layout() -> StageLayout {
    let sizes = [2, 2, 2, 1, 1];
    let mut column = (STAGES + 1) * NX;
    let mut groups = Vec::new();
    for size in sizes {
        groups.push(InputGroup { column, size });
        column += size;
    }
    StageLayout {
        nx: NX,
        stages: STAGES,
        groups,
        stage_groups: vec![vec![0, 3], vec![1, 3], vec![2, 3], vec![2, 4], vec![2, 4]],
    }
}

/// A random strictly convex instance of `layout()` with boxes that bind.
fn random_problem(rng: &mut ChaCha8Rng) -> QpProblem {
    let lay = layout();
    let sv = lay.state_vars();
    let n = sv + lay.input_vars();
    let mut a = Vec::new();
    for r in 0..NX {
        a.push((r, r, 1.0));
    }
    let mut b_eq = vec![0.0; sv];
    for v in b_eq.iter_mut().take(NX) {
        *v = rng.random_range(-1.0..1.0);
    }
    for k in 0..STAGES {
        let row = (k + 1) * NX;
        for r in 0..NX {
            a.push((row + r, row + r, 1.0));
            for c in 0..NX {
                if r == c || rng.random_bool(0.5) {
                    let v = if r == c { 1.0 } else { 0.0 } + rng.random_range(-0.3..0.3);
                    a.push((row + r, k * NX + c, -v));
                }
            }
            b_eq[row + r] = rng.random_range(-0.2..0.2);
        }
        for &g in &lay.stage_groups[k] {
            let grp = lay.groups[g];
            for r in 0..NX {
                for j in 0..grp.size {
                    if rng.random_bool(0.7) {
                        a.push((row + r, grp.column + j, -rng.random_range(-1.0..1.0)));
                    }
                }
            }
        }
    }
    let mut p = Vec::new();
    for k in 1..=STAGES {
        for r in 0..NX {
            // Some states carry no weight, as the MPC's thrusts.
            let w = if rng.random_bool(0.25) {
                0.0
            } else {
                rng.random_range(0.5..5.0)
            };
            p.push((k * NX + r, k * NX + r, w + 0.2));
        }
        // A coupling inside one knot's block.
        p.push((k * NX, k * NX + 1, 0.1));
    }
    for g in &lay.groups {
        for j in 0..g.size {
            p.push((g.column + j, g.column + j, rng.random_range(1.0..3.0)));
        }
    }
    // Rate costs between the slow inputs and between the first two.
    let (g0, g1, g3, g4) = (lay.groups[0], lay.groups[1], lay.groups[3], lay.groups[4]);
    p.push((g3.column, g4.column, -0.5));
    p.push((g0.column, g1.column + 1, 0.3));
    let mut prob = QpProblem::new(
        CscMatrix::from_triplets(n, n, &p).unwrap(),
        CscMatrix::from_triplets(sv, n, &a).unwrap(),
    );
    prob.b_eq = b_eq;
    for i in 0..n {
        prob.q[i] = rng.random_range(-3.0..3.0);
    }
    for i in sv..n {
        prob.lo[i] = -rng.random_range(0.05..1.0);
        prob.hi[i] = rng.random_range(0.05..1.0);
    }
    // A pinned component, as the MPC's first throttle between throttle ticks.
    let pin = sv + rng.random_range(0..n - sv);
    prob.hi[pin] = prob.lo[pin];
    prob
}

fn tight_clarabel() -> ClarabelQp {
    ClarabelQp::new(ClarabelQpSettings {
        tol_gap_abs: 1e-12,
        tol_gap_rel: 1e-12,
        tol_feas: 1e-12,
        ..ClarabelQpSettings::default()
    })
}

fn rel_diff(a: &[f64], b: &[f64]) -> f64 {
    let d: f64 = a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum();
    let nb: f64 = b.iter().map(|x| x * x).sum();
    (d / nb).sqrt()
}

#[test]
fn random_multistage_problems_match_clarabel_and_satisfy_kkt() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut fast = FastQp::with_layout(FastQpSettings::default(), layout());
    let (mut with_active, mut worst_d, mut worst_r) = (0, 0.0f64, 0.0f64);
    for trial in 0..60 {
        let p = random_problem(&mut rng);
        let n = p.num_vars();
        let (mut zf, mut zc) = (vec![0.0; n], vec![0.0; n]);
        // One instance for all trials: later solves are warm-started from earlier active sets.
        assert_eq!(fast.solve(&p, &mut zf).unwrap(), QpStatus::Solved);
        let mut clarabel = tight_clarabel();
        assert_eq!(clarabel.solve(&p, &mut zc).unwrap(), QpStatus::Solved);
        // clarabel at 1e-12 agrees with exact solutions of these small QPs to ~1e-9.
        let d = rel_diff(&zf, &zc);
        assert!(d < 1e-7, "trial {trial}: relative difference {d:e}");
        worst_d = worst_d.max(d);
        let r = kkt_residuals(&p, &zf, fast.eq_multipliers(), fast.bound_multipliers()).unwrap();
        // An exact solve up to rounding on O(1) data.
        assert!(r.max() < 1e-11, "trial {trial}: {r:?}");
        worst_r = worst_r.max(r.max());
        let sv = layout().state_vars();
        if (sv..n).any(|i| p.lo[i] != p.hi[i] && (zf[i] == p.lo[i] || zf[i] == p.hi[i])) {
            with_active += 1;
        }
    }
    eprintln!(
        "{with_active} of 60 with active bounds; worst difference {worst_d:.2e}, KKT {worst_r:.2e}"
    );
    // The boxes are drawn so that most instances have bounds active at the optimum.
    assert!(with_active >= 40, "{with_active} of 60 with active bounds");
}

#[test]
fn value_updates_reuse_the_setup() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let base = random_problem(&mut rng);
    let mut fast = FastQp::with_layout(FastQpSettings::default(), layout());
    let mut z = vec![0.0; base.num_vars()];
    for k in 0..10 {
        let mut p = base.clone();
        for v in p.q.iter_mut() {
            *v += 0.1 * k as f64;
        }
        assert_eq!(fast.solve(&p, &mut z).unwrap(), QpStatus::Solved);
        assert_eq!(fast.stats().setup, k == 0);
        assert_eq!(fast.stats().setups_total, 1);
        let mut zc = vec![0.0; p.num_vars()];
        tight_clarabel().solve(&p, &mut zc).unwrap();
        assert!(rel_diff(&z, &zc) < 1e-7);
        // f = ½ zᵀPz + qᵀz reported for the returned point.
        assert!((fast.stats().objective - p.objective(&z)).abs() < 1e-9);
    }
}

#[test]
fn problems_of_another_shape_are_refused() {
    let mut fast = FastQp::with_layout(FastQpSettings::default(), layout());
    let p = CscMatrix::from_triplets(3, 3, &[(0, 0, 1.0), (1, 1, 1.0), (2, 2, 1.0)]).unwrap();
    let prob = QpProblem::new(p, CscMatrix::empty(0, 3));
    let err = fast.solve(&prob, &mut [0.0; 3]).unwrap_err();
    assert!(matches!(err, QpError::Structure { .. }), "{err}");
    assert!(err.to_string().contains("expected"), "{err}");

    // Right sizes, but a cost term coupling a state with an input.
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut prob = random_problem(&mut rng);
    let n = prob.num_vars();
    let mut trip = Vec::new();
    for c in 0..n {
        for k in prob.p_upper.colptr[c]..prob.p_upper.colptr[c + 1] {
            trip.push((prob.p_upper.rowval[k], c, prob.p_upper.nzval[k]));
        }
    }
    trip.push((NX, n - 1, 0.01));
    prob.p_upper = CscMatrix::from_triplets(n, n, &trip).unwrap();
    let err = fast.solve(&prob, &mut vec![0.0; n]).unwrap_err();
    assert!(err.to_string().contains("couples"), "{err}");
}

#[test]
fn bad_values_are_errors_not_panics() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let good = random_problem(&mut rng);
    let n = good.num_vars();
    let mut fast = FastQp::with_layout(FastQpSettings::default(), layout());
    let mut z = vec![0.0; n];
    assert_eq!(fast.solve(&good, &mut z).unwrap(), QpStatus::Solved);

    let mut nan = good.clone();
    nan.q[3] = f64::NAN;
    assert!(matches!(
        fast.solve(&nan, &mut z).unwrap_err(),
        QpError::NonFinite { field: "q", .. }
    ));
    let mut state_bound = good.clone();
    state_bound.lo[2] = -1.0;
    assert!(
        fast.solve(&state_bound, &mut z)
            .unwrap_err()
            .to_string()
            .contains("bounds on inputs only")
    );
    let mut crossed = good.clone();
    let last = n - 1;
    crossed.lo[last] = 1.0;
    crossed.hi[last] = 0.0;
    assert!(matches!(
        fast.solve(&crossed, &mut z).unwrap_err(),
        QpError::Bounds { .. }
    ));
    assert!(matches!(
        fast.solve(&good, &mut [0.0; 2]).unwrap_err(),
        QpError::Dimension { field: "z_out", .. }
    ));
    // A problem that is not strictly convex in its inputs fails cleanly, z left untouched.
    let mut flat = good.clone();
    for v in flat.p_upper.nzval.iter_mut() {
        *v = 0.0;
    }
    flat.lo
        .iter_mut()
        .skip(layout().state_vars())
        .for_each(|v| *v = f64::NEG_INFINITY);
    flat.hi
        .iter_mut()
        .skip(layout().state_vars())
        .for_each(|v| *v = f64::INFINITY);
    z.fill(7.0);
    assert_eq!(fast.solve(&flat, &mut z).unwrap(), QpStatus::Failed);
    assert!(z.iter().all(|&v| v == 7.0));
    // And the solver still works afterwards.
    assert_eq!(fast.solve(&good, &mut z).unwrap(), QpStatus::Solved);
}
