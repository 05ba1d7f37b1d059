//! NSGA-II on ZDT1-4 and ZDT6 against pymoo 0.6.2's NSGA-II (population 100, 200
//! generations, 10 seeds; numbers from docs/optimization.md, reproducible with
//! tests/pymoo_reference.py).
//!
//! Contract: our median IGD is within 1.3x of pymoo's median and our median hypervolume
//! (reference (1.1, 1.1)) at most 0.005 below pymoo's. Both indicators are computed on the
//! non-dominated set of the final population; IGD against a dense analytic front (pymoo's
//! own IGD against its 100-point front differs from the dense one by < 5 %, see the
//! helper's output).
//!
//! Configuration: pymoo's, i.e. our defaults (SBX 0.9 / eta 15, PM eta 20, 1/n per gene)
//! except that pymoo's polynomial mutation only considers an offspring with probability
//! 0.9 (`PM(prob=0.9)`), which `mutation_individual_probability` mirrors. With the paper's
//! 1.0 the ZDT1/2/3/6 numbers are the same within noise and ZDT4's median IGD is ~15 %
//! higher (the extra mutation disturbs the multimodal g); see the crate report.
//!
//! Seeds: 10 (as pymoo's table) for ZDT1/2/3/6, whose IGD spread is about +-10 %. ZDT4's
//! IGD is bimodal (converged runs near 0.006, runs left on a local front above 0.012;
//! pymoo's own 10 seeds span [0.0046, 0.0138]), so its 10-seed median moves by +-20 %
//! from one seed set to the next; 100 seeds bring the standard error of the median to
//! about 7 %. Every seed set is fixed, so the test is deterministic.

use jc_optimize::problems::Zdt;
use jc_optimize::{Nsga2Settings, hypervolume_2d, igd, non_dominated, run};
use rayon::prelude::*;

/// Seeds 1..=n per problem (see the module comment for ZDT4).
fn seeds(problem: Zdt) -> u64 {
    if problem == Zdt::Zdt4 { 100 } else { 10 }
}

/// (median IGD, median HV) of pymoo 0.6.2.
fn pymoo_reference(problem: Zdt) -> (f64, f64) {
    match problem {
        Zdt::Zdt1 => (0.00530, 0.8682),
        Zdt::Zdt2 => (0.00539, 0.5346),
        Zdt::Zdt3 => (0.00519, 1.3257),
        Zdt::Zdt4 => (0.00810, 0.8619),
        Zdt::Zdt6 => (0.01829, 0.4799),
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// (IGD, HV) of one seeded run.
fn indicators(problem: Zdt, seed: u64, true_front: &[Vec<f64>]) -> (f64, f64) {
    let settings = Nsga2Settings {
        population_size: 100,
        generations: 200,
        seed,
        mutation_individual_probability: 0.9,
        ..Default::default()
    };
    let result = run(
        |g| problem.evaluate(g).expect("ZDT genome fits its space"),
        problem.space(),
        settings,
    )
    .expect("valid settings");
    assert_eq!(result.evaluations, 100 * 201);
    let objectives: Vec<Vec<f64>> = result
        .population
        .iter()
        .map(|p| p.evaluation.objectives.clone())
        .collect();
    let front: Vec<Vec<f64>> = non_dominated(&objectives)
        .into_iter()
        .map(|i| objectives[i].clone())
        .collect();
    (
        igd(&front, true_front).unwrap(),
        hypervolume_2d(&front, [1.1, 1.1]).unwrap(),
    )
}

fn check(problem: Zdt) {
    let true_front = problem.pareto_front(1000);
    let runs: Vec<(f64, f64)> = (1..=seeds(problem))
        .into_par_iter()
        .map(|s| indicators(problem, s, &true_front))
        .collect();
    let igd_median = median(runs.iter().map(|r| r.0).collect());
    let hv_median = median(runs.iter().map(|r| r.1).collect());
    let (igd_ref, hv_ref) = pymoo_reference(problem);
    println!(
        "{}: {} seeds, median IGD {igd_median:.5} (pymoo {igd_ref:.5}, ratio {:.3}), median HV {hv_median:.4} (pymoo {hv_ref:.4})",
        problem.name(),
        runs.len(),
        igd_median / igd_ref
    );
    assert!(
        igd_median <= 1.3 * igd_ref,
        "{}: median IGD {igd_median} > 1.3 x pymoo {igd_ref}",
        problem.name()
    );
    assert!(
        hv_median >= hv_ref - 0.005,
        "{}: median HV {hv_median} < pymoo {hv_ref} - 0.005",
        problem.name()
    );
}

#[test]
fn zdt1_matches_pymoo() {
    check(Zdt::Zdt1);
}

#[test]
fn zdt2_matches_pymoo() {
    check(Zdt::Zdt2);
}

#[test]
fn zdt3_matches_pymoo() {
    check(Zdt::Zdt3);
}

#[test]
fn zdt4_matches_pymoo() {
    check(Zdt::Zdt4);
}

#[test]
fn zdt6_matches_pymoo() {
    check(Zdt::Zdt6);
}
