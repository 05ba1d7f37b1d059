//! Hypervolume and IGD against hand-computed values, an exact grid count and the
//! analytic ZDT1 hypervolume.

use jc_optimize::problems::Zdt;
use jc_optimize::{OptimizeError, hypervolume_2d, igd};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn pts(v: &[[f64; 2]]) -> Vec<Vec<f64>> {
    v.iter().map(|p| p.to_vec()).collect()
}

#[test]
fn hypervolume_hand_computed() {
    // Strips: (2-0)(2-1) + (2-0.5)(1-0.5) + (2-1)(0.5-0) = 2 + 0.75 + 0.5.
    let base = pts(&[[0.0, 1.0], [0.5, 0.5], [1.0, 0.0]]);
    assert_eq!(hypervolume_2d(&base, [2.0, 2.0]).unwrap(), 3.25);
    // Input order, exact duplicates and dominated points change nothing.
    let messy = pts(&[
        [1.0, 0.0],
        [0.5, 0.5],
        [0.0, 1.0],
        [0.5, 0.5],
        [1.0, 0.0],
        [1.5, 1.5],
        [0.5, 1.0],
    ]);
    assert_eq!(hypervolume_2d(&messy, [2.0, 2.0]).unwrap(), 3.25);
    // A single point: its box to the reference.
    assert_eq!(
        hypervolume_2d(&pts(&[[1.0, 1.5]]), [2.0, 2.0]).unwrap(),
        0.5
    );
    // Empty set.
    assert_eq!(hypervolume_2d(&[], [2.0, 2.0]).unwrap(), 0.0);
}

#[test]
fn hypervolume_ignores_points_outside_the_reference_box() {
    // (3,0) and (0,3) lie beyond the reference, (2,1) and (1,2) on its boundary: all add
    // nothing, and an infinite coordinate is simply outside.
    let outside = pts(&[
        [3.0, 0.0],
        [0.0, 3.0],
        [2.0, 1.0],
        [1.0, 2.0],
        [f64::INFINITY, 0.0],
    ]);
    assert_eq!(hypervolume_2d(&outside, [2.0, 2.0]).unwrap(), 0.0);
    let mut mixed = outside.clone();
    mixed.push(vec![1.0, 1.0]);
    assert_eq!(hypervolume_2d(&mixed, [2.0, 2.0]).unwrap(), 1.0);
    // A point far below the box in one objective still counts for the part inside.
    assert_eq!(
        hypervolume_2d(&pts(&[[-1.0, 1.0]]), [2.0, 2.0]).unwrap(),
        3.0
    );
}

#[test]
fn hypervolume_equals_exact_grid_count() {
    // Integer points and reference: the dominated area is exactly the number of unit cells
    // [a, a+1] x [b, b+1] (inside the box) whose lower corner some point weakly dominates.
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    for case in 0..300 {
        let n = rng.random_range(0..25);
        let r = [
            rng.random_range(1..12) as f64,
            rng.random_range(1..12) as f64,
        ];
        let points: Vec<Vec<f64>> = (0..n)
            .map(|_| {
                vec![
                    rng.random_range(-2..14) as f64,
                    rng.random_range(-2..14) as f64,
                ]
            })
            .collect();
        let mut cells = 0.0;
        for a in -2..(r[0] as i64) {
            for b in -2..(r[1] as i64) {
                if points.iter().any(|p| p[0] <= a as f64 && p[1] <= b as f64) {
                    cells += 1.0;
                }
            }
        }
        // No coordinate is below -2, so the cells counted cover the whole dominated region.
        let hv = hypervolume_2d(&points, r).unwrap();
        assert_eq!(hv, cells, "case {case}: {points:?} ref {r:?}");
    }
}

#[test]
fn hypervolume_of_zdt1_front_approaches_the_analytic_value() {
    // Area under the box (1.1, 1.1) dominated by f2 = 1 - sqrt(f1), f1 in [0, 1]:
    // int_0^1 (0.1 + sqrt f1) df1 + 0.1 * 1.1 = 0.1 + 2/3 + 0.11.
    let analytic = 0.1 + 2.0 / 3.0 + 0.11;
    let dense = hypervolume_2d(&Zdt::Zdt1.pareto_front(200_000), [1.1, 1.1]).unwrap();
    // Staircase error ~ (front length) x (spacing) / 2, about 5e-6 here.
    assert!((dense - analytic).abs() < 2e-5, "{dense} vs {analytic}");
    // docs/optimization.md: a 100-point sampled front gives 0.8714.
    let coarse = hypervolume_2d(&Zdt::Zdt1.pareto_front(100), [1.1, 1.1]).unwrap();
    assert!((coarse - 0.8714).abs() < 5e-5, "{coarse}");
}

#[test]
fn hypervolume_rejects_malformed_input() {
    assert!(matches!(
        hypervolume_2d(&[vec![0.0, 1.0, 2.0]], [2.0, 2.0]),
        Err(OptimizeError::Point {
            what: "points",
            index: 0,
            ..
        })
    ));
    assert!(matches!(
        hypervolume_2d(&pts(&[[0.0, 0.0], [f64::NAN, 0.0]]), [2.0, 2.0]),
        Err(OptimizeError::Point {
            what: "points",
            index: 1,
            ..
        })
    ));
    assert!(hypervolume_2d(&[], [f64::NAN, 2.0]).is_err());
}

#[test]
fn igd_hand_computed_and_errors() {
    let front = pts(&[[0.0, 0.0]]);
    let reference = pts(&[[3.0, 4.0], [0.0, 1.0]]);
    // Distances 5 and 1.
    assert_eq!(igd(&front, &reference).unwrap(), 3.0);
    // The nearest front point counts: (0,1) is matched exactly, (3,4) by (3,3.5) at 0.5.
    let two = pts(&[[0.0, 1.0], [3.0, 3.5]]);
    assert_eq!(igd(&two, &reference).unwrap(), 0.25);
    assert_eq!(igd(&reference, &reference).unwrap(), 0.0);
    let err = igd(&[], &reference).unwrap_err();
    assert!(err.to_string().contains("front"), "{err}");
    assert!(igd(&front, &[]).is_err());
    assert!(igd(&front, &[vec![1.0]]).is_err());
    assert!(igd(&pts(&[[f64::INFINITY, 0.0]]), &reference).is_err());
}
