//! ZDT benchmark: wall time per NSGA-II run and median indicators over many seeds, for
//! both mutation configurations (paper/Deb: every offspring considered; pymoo: 90 %).
//!
//! `cargo bench -p jc-optimize --bench zdt [-- SEEDS]` (default 30 seeds).

use jc_optimize::problems::Zdt;
use jc_optimize::{Nsga2Settings, hypervolume_2d, igd, non_dominated, run};
use rayon::prelude::*;
use std::time::Instant;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

fn main() {
    let seeds: u64 = std::env::args()
        .skip(1)
        .find_map(|a| a.parse().ok())
        .unwrap_or(30);
    for individual_probability in [1.0, 0.9] {
        for problem in Zdt::ALL {
            let true_front = problem.pareto_front(1000);
            let start = Instant::now();
            let runs: Vec<(f64, f64)> = (1..=seeds)
                .into_par_iter()
                .map(|seed| {
                    let settings = Nsga2Settings {
                        seed,
                        mutation_individual_probability: individual_probability,
                        ..Default::default()
                    };
                    let result =
                        run(|g| problem.evaluate(g).unwrap(), problem.space(), settings).unwrap();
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
                        igd(&front, &true_front).unwrap(),
                        hypervolume_2d(&front, [1.1, 1.1]).unwrap(),
                    )
                })
                .collect();
            let elapsed = start.elapsed().as_secs_f64();
            println!(
                "{} individual mutation p {individual_probability}: {seeds} seeds, median IGD {:.5}, median HV {:.4}, {:.3} s/run (wall, {} threads)",
                problem.name(),
                median(runs.iter().map(|r| r.0).collect()),
                median(runs.iter().map(|r| r.1).collect()),
                elapsed / seeds as f64,
                rayon::current_num_threads()
            );
        }
    }
}
