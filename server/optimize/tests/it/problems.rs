//! ZDT objectives cross-checked against pymoo, and the analytic fronts against the
//! problems' definitions.

use jc_optimize::problems::{ZDT6_MIN_F1, Zdt};
use jc_optimize::{Gene, GeneValue, Genome, non_dominated};
use jc_testkit::Python;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::BTreeMap;

fn random_x(problem: Zdt, rng: &mut ChaCha8Rng) -> Vec<f64> {
    problem
        .space()
        .genes
        .iter()
        .map(|g| match *g {
            Gene::Real { low, high } => low + (high - low) * rng.random::<f64>(),
            Gene::Categorical { .. } => unreachable!("ZDT spaces are real"),
        })
        .collect()
}

#[test]
fn zdt_objectives_match_pymoo() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut request: BTreeMap<&str, Vec<Vec<f64>>> = BTreeMap::new();
    for problem in Zdt::ALL {
        let mut xs: Vec<Vec<f64>> = (0..50).map(|_| random_x(problem, &mut rng)).collect();
        // Also points on the Pareto set (g = 1): x_i = 0 for i >= 2.
        for k in 0..5 {
            let mut x = vec![0.0; problem.n_variables()];
            x[0] = k as f64 / 4.0;
            xs.push(x);
        }
        request.insert(problem.name(), xs);
    }
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/zdt_pymoo.py");
    let reply = Python::new(script, "pymoo 0.6.2")
        .stdin(serde_json::to_string(&request).unwrap())
        .json();
    let answer: BTreeMap<String, Vec<Vec<f64>>> = serde_json::from_value(reply).unwrap();
    for problem in Zdt::ALL {
        let expected = &answer[problem.name()];
        let xs = &request[problem.name()];
        assert_eq!(expected.len(), xs.len());
        for (x, f) in xs.iter().zip(expected) {
            let ours = problem.objectives(x).unwrap();
            let genome = Genome {
                values: x.iter().map(|&v| GeneValue::Real(v)).collect(),
            };
            assert_eq!(problem.evaluate(&genome).unwrap().objectives, ours.to_vec());
            for k in 0..2 {
                // Same formulas, different operation order (numpy vs scalar): 1e-12 relative.
                assert!(
                    (ours[k] - f[k]).abs() <= 1e-12 * (1.0 + f[k].abs()),
                    "{} f{} at {x:?}: ours {} pymoo {}",
                    problem.name(),
                    k + 1,
                    ours[k],
                    f[k]
                );
            }
        }
    }
}

#[test]
fn fronts_lie_on_the_problems_at_g_equal_one() {
    for problem in Zdt::ALL {
        let front = problem.pareto_front(1000);
        assert!(
            front.len() >= 1000,
            "{}: {} points",
            problem.name(),
            front.len()
        );
        // The front is mutually non-dominated.
        assert_eq!(
            non_dominated(&front).len(),
            front.len(),
            "{}",
            problem.name()
        );
        // Each front point is attained by x1 = f1^-1 (identity except ZDT6) and the rest at
        // the g-minimum (0 for all ZDT problems).
        for p in front.iter().step_by(97) {
            let mut x = vec![0.0; problem.n_variables()];
            x[0] = if problem == Zdt::Zdt6 {
                // Invert f1 = 1 - exp(-4x) sin^6(6 pi x) by bisection on its increasing
                // branch, from the sampled argmin (near 0.0821) to x = 1/6 where f1 = 1.
                let f1 = |x: f64| {
                    problem
                        .objectives(&[x, 0., 0., 0., 0., 0., 0., 0., 0., 0.])
                        .unwrap()[0]
                };
                let argmin = (0..=200_000)
                    .map(|i| 0.07 + 0.02 * i as f64 / 200_000.0)
                    .min_by(|a, b| f1(*a).total_cmp(&f1(*b)))
                    .unwrap();
                let (mut lo, mut hi) = (argmin, 1.0 / 6.0);
                for _ in 0..100 {
                    let mid = 0.5 * (lo + hi);
                    if f1(mid) < p[0] { lo = mid } else { hi = mid }
                }
                0.5 * (lo + hi)
            } else {
                p[0]
            };
            let f = problem.objectives(&x).unwrap();
            assert!(
                (f[0] - p[0]).abs() < 1e-9 && (f[1] - p[1]).abs() < 1e-9,
                "{}: {f:?} vs {p:?}",
                problem.name()
            );
        }
    }
}

#[test]
fn zdt3_front_has_the_five_published_pieces() {
    // Piece bounds in f1 as tabulated by pymoo (and Zitzler et al.).
    let published = [
        (0.0, 0.0830015349),
        (0.182228780, 0.2577623634),
        (0.4093136748, 0.4538821041),
        (0.6183967944, 0.6525117038),
        (0.8233317983, 0.8518328654),
    ];
    let front = Zdt::Zdt3.pareto_front(1000);
    // Split where consecutive f1 samples jump by more than a few sample spacings (5e-5).
    let mut pieces: Vec<(f64, f64)> = vec![(front[0][0], front[0][0])];
    for w in front.windows(2) {
        if w[1][0] - w[0][0] > 1e-3 {
            pieces.push((w[1][0], w[1][0]));
        } else {
            pieces.last_mut().unwrap().1 = w[1][0];
        }
    }
    assert_eq!(pieces.len(), 5, "{pieces:?}");
    for ((lo, hi), (plo, phi)) in pieces.iter().zip(published) {
        // Sampling step 1/19999 = 5e-5, so the ends are found to within one step.
        assert!(
            (lo - plo).abs() < 1e-4 && (hi - phi).abs() < 1e-4,
            "{lo}..{hi} vs {plo}..{phi}"
        );
    }
}

#[test]
fn zdt6_min_f1_is_the_minimum_of_f1() {
    let f1 = |x: f64| 1.0 - (-4.0 * x).exp() * (6.0 * std::f64::consts::PI * x).sin().powi(6);
    let min = (0..=1_000_000)
        .map(|i| f1(i as f64 / 1e6))
        .fold(f64::INFINITY, f64::min);
    // Grid step 1e-6 near a smooth minimum: error ~ curvature x step^2, far below 1e-9.
    assert!((min - ZDT6_MIN_F1).abs() < 1e-9, "{min}");
}

#[test]
fn wrong_length_is_an_error_not_a_panic() {
    assert!(Zdt::Zdt1.objectives(&[0.5; 3]).is_err());
    let bad = Genome {
        values: vec![GeneValue::Category(0); 30],
    };
    assert!(Zdt::Zdt1.evaluate(&bad).is_err());
}
