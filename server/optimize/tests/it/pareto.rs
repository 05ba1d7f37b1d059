//! Non-dominated sorting, constrained sorting and `non_dominated` checked against
//! brute-force definitions on random point sets full of ties and exact duplicates.

use jc_optimize::{
    Evaluation, constrained_dominates, constrained_non_dominated_sort, crowding_distance,
    dominates, fast_non_dominated_sort, non_dominated,
};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Brute-force fronts straight from the definition: front k is the set of points not
/// dominated by any point left after removing fronts 0..k.
fn brute_force_fronts(n: usize, dom: impl Fn(usize, usize) -> bool) -> Vec<Vec<usize>> {
    let mut left: Vec<usize> = (0..n).collect();
    let mut fronts = Vec::new();
    while !left.is_empty() {
        let front: Vec<usize> = left
            .iter()
            .copied()
            .filter(|&i| !left.iter().any(|&j| dom(j, i)))
            .collect();
        left.retain(|i| !front.contains(i));
        fronts.push(front);
    }
    fronts
}

/// Random points on a coarse integer grid (many ties) with some exact copies.
fn random_points(rng: &mut ChaCha8Rng) -> Vec<Vec<f64>> {
    let n = rng.random_range(0..40);
    let dim = rng.random_range(1..5);
    let levels = rng.random_range(1..6);
    let mut points: Vec<Vec<f64>> = Vec::with_capacity(n);
    for _ in 0..n {
        if !points.is_empty() && rng.random_bool(0.25) {
            let k = rng.random_range(0..points.len());
            points.push(points[k].clone());
        } else {
            points.push(
                (0..dim)
                    .map(|_| rng.random_range(0..levels) as f64)
                    .collect(),
            );
        }
    }
    points
}

#[test]
fn fast_sort_equals_brute_force_with_ties_and_duplicates() {
    let mut rng = ChaCha8Rng::seed_from_u64(2024);
    let mut saw_duplicate_in_front = false;
    for case in 0..2000 {
        let points = random_points(&mut rng);
        let fast = fast_non_dominated_sort(&points);
        let brute = brute_force_fronts(points.len(), |i, j| dominates(&points[i], &points[j]));
        assert_eq!(fast, brute, "case {case}: points {points:?}");
        // Every index appears exactly once.
        let mut all: Vec<usize> = fast.concat();
        all.sort_unstable();
        assert_eq!(all, (0..points.len()).collect::<Vec<_>>(), "case {case}");
        // Exact duplicates always share a front.
        for f in &fast {
            for &i in f {
                for j in 0..points.len() {
                    if i != j && points[i] == points[j] {
                        assert!(f.contains(&j), "case {case}: duplicates {i},{j} split");
                        saw_duplicate_in_front = true;
                    }
                }
            }
        }
        let nd = non_dominated(&points);
        let expected_first = brute.first().cloned().unwrap_or_default();
        assert_eq!(nd, expected_first, "case {case}: non_dominated");
    }
    assert!(
        saw_duplicate_in_front,
        "the generator must exercise duplicates"
    );
}

#[test]
fn two_objective_fast_path_equals_brute_force() {
    // non_dominated has a sort-and-sweep path for 2 objectives; check it on large sets
    // with heavy ties and duplicates, and with infinite coordinates.
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for case in 0..300 {
        let n = rng.random_range(0..200);
        let levels = rng.random_range(1..12);
        let points: Vec<Vec<f64>> = (0..n)
            .map(|_| {
                (0..2)
                    .map(|_| match rng.random_range(0..levels + 2) {
                        l if l == levels => f64::INFINITY,
                        l if l == levels + 1 => -0.0,
                        l => l as f64,
                    })
                    .collect()
            })
            .collect();
        let brute: Vec<usize> = (0..n)
            .filter(|&i| !points.iter().any(|q| dominates(q, &points[i])))
            .collect();
        assert_eq!(non_dominated(&points), brute, "case {case}: {points:?}");
    }
}

#[test]
fn constrained_sort_equals_brute_force() {
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    for case in 0..1000 {
        let points = random_points(&mut rng);
        let evaluations: Vec<Evaluation> = points
            .iter()
            .map(|p| {
                if rng.random_bool(0.4) {
                    // Coarse violations so that equal-violation ties happen.
                    Evaluation::infeasible(rng.random_range(1..4) as f64 * 0.5)
                } else {
                    Evaluation::feasible(p.clone())
                }
            })
            .collect();
        let fast = constrained_non_dominated_sort(&evaluations);
        let brute = brute_force_fronts(evaluations.len(), |i, j| {
            constrained_dominates(&evaluations[i], &evaluations[j])
        });
        assert_eq!(fast, brute, "case {case}");
        // All feasible fronts come before all infeasible ones, and infeasible fronts are
        // the distinct violation levels in increasing order.
        let kinds: Vec<bool> = fast
            .iter()
            .map(|f| evaluations[f[0]].is_feasible())
            .collect();
        assert!(kinds.windows(2).all(|w| w[0] || !w[1]), "case {case}");
        let infeasible_levels: Vec<f64> = fast
            .iter()
            .filter(|f| !evaluations[f[0]].is_feasible())
            .map(|f| {
                let v = evaluations[f[0]].violation;
                assert!(f.iter().all(|&i| evaluations[i].violation == v));
                v
            })
            .collect();
        assert!(
            infeasible_levels.windows(2).all(|w| w[0] < w[1]),
            "case {case}"
        );
    }
}

#[test]
fn crowding_is_infinite_at_boundaries_and_matches_definition() {
    // Brute-force crowding on random 2-D fronts of distinct points: for each objective,
    // the sum of the normalised gap between the neighbours above and below.
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for case in 0..200 {
        let n = rng.random_range(3..30);
        let mut xs: Vec<f64> = (0..n).map(|_| rng.random::<f64>()).collect();
        xs.sort_by(f64::total_cmp);
        xs.dedup();
        // A strictly decreasing curve keeps the set mutually non-dominated.
        let pts: Vec<Vec<f64>> = xs.iter().map(|&x| vec![x, (1.0 - x).powi(2)]).collect();
        let front: Vec<usize> = (0..pts.len()).rev().collect();
        let d = crowding_distance(&pts, &front);
        let m = pts.len();
        let r0 = pts[m - 1][0] - pts[0][0];
        let r1 = pts[0][1] - pts[m - 1][1];
        for (pos, &i) in front.iter().enumerate() {
            if i == 0 || i == m - 1 {
                assert!(d[pos].is_infinite(), "case {case}");
            } else {
                let expected =
                    (pts[i + 1][0] - pts[i - 1][0]) / r0 + (pts[i - 1][1] - pts[i + 1][1]) / r1;
                // Same arithmetic in a different order: a few ulps.
                assert!((d[pos] - expected).abs() < 1e-12, "case {case}");
            }
        }
    }
}
