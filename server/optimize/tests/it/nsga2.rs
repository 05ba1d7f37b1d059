//! NSGA-II ask/tell behaviour: validation, Latin hypercube, categorical handling,
//! survival, duplicate elimination, determinism and bit-identical resume.

use jc_optimize::problems::Zdt;
use jc_optimize::{
    Evaluation, Gene, GeneValue, Genome, Individual, Nsga2, Nsga2Settings, OptimizeError,
    SearchSpace, igd, non_dominated, run,
};

fn settings(population_size: usize, seed: u64) -> Nsga2Settings {
    Nsga2Settings {
        population_size,
        seed,
        ..Default::default()
    }
}

fn evaluate_all(genomes: Vec<Genome>, f: impl Fn(&Genome) -> Evaluation) -> Vec<Individual> {
    genomes
        .into_iter()
        .map(|genome| {
            let evaluation = f(&genome);
            Individual { genome, evaluation }
        })
        .collect()
}

#[test]
fn population_size_must_be_even_and_at_least_four() {
    let space = SearchSpace::uniform_real(3, 0.0, 1.0);
    for bad in [0, 1, 2, 3, 5, 99] {
        let err = Nsga2::new(space.clone(), settings(bad, 0)).unwrap_err();
        assert_eq!(err, OptimizeError::PopulationSize { value: bad });
        let message = err.to_string();
        assert!(
            message.contains(&format!("population_size = {bad}")) && message.contains("even"),
            "{message}"
        );
    }
    assert!(Nsga2::new(space, settings(4, 0)).is_ok());
}

#[test]
fn other_settings_and_genes_are_validated() {
    let space = SearchSpace::uniform_real(3, 0.0, 1.0);
    let cases: Vec<(Nsga2Settings, &str)> = vec![
        (
            Nsga2Settings {
                crossover_probability: 1.5,
                ..Default::default()
            },
            "crossover_probability",
        ),
        (
            Nsga2Settings {
                mutation_probability: Some(-0.1),
                ..Default::default()
            },
            "mutation_probability",
        ),
        (
            Nsga2Settings {
                mutation_individual_probability: f64::NAN,
                ..Default::default()
            },
            "mutation_individual_probability",
        ),
        (
            Nsga2Settings {
                sbx_eta: -1.0,
                ..Default::default()
            },
            "sbx_eta",
        ),
        (
            Nsga2Settings {
                mutation_eta: f64::INFINITY,
                ..Default::default()
            },
            "mutation_eta",
        ),
    ];
    for (s, field) in cases {
        let message = Nsga2::new(space.clone(), s).unwrap_err().to_string();
        assert!(message.contains(field), "{message}");
    }
    let bad_spaces = [
        (SearchSpace::new(vec![]), "no genes"),
        (
            SearchSpace::new(vec![
                Gene::Real {
                    low: 0.0,
                    high: 1.0,
                },
                Gene::Categorical { choices: 0 },
            ]),
            "gene 1",
        ),
        (
            SearchSpace::new(vec![Gene::Real {
                low: 1.0,
                high: 1.0,
            }]),
            "gene 0",
        ),
        (
            SearchSpace::new(vec![Gene::Real {
                low: 0.0,
                high: f64::NAN,
            }]),
            "gene 0",
        ),
    ];
    for (space, needle) in bad_spaces {
        let message = Nsga2::new(space, Nsga2Settings::default())
            .unwrap_err()
            .to_string();
        assert!(message.contains(needle), "{message}");
    }
}

#[test]
fn settings_deserialize_with_defaults_and_reject_unknown_fields() {
    let s: Nsga2Settings = serde_json::from_str(r#"{"population_size": 40, "seed": 7}"#).unwrap();
    assert_eq!(
        s,
        Nsga2Settings {
            population_size: 40,
            seed: 7,
            ..Default::default()
        }
    );
    assert_eq!(
        (s.crossover_probability, s.sbx_eta, s.mutation_eta),
        (0.9, 15.0, 20.0)
    );
    assert!(serde_json::from_str::<Nsga2Settings>(r#"{"populaton_size": 40}"#).is_err());
    // The mutation probability defaults to 1 / number of genes (the paper's 1/9 = 11 %).
    let nine = SearchSpace::uniform_real(9, -1.0, 1.0);
    assert_eq!(
        Nsga2::new(nine, s).unwrap().mutation_probability(),
        1.0 / 9.0
    );
}

#[test]
fn latin_hypercube_strata_and_balanced_categories() {
    let space = SearchSpace::new(vec![
        Gene::Categorical { choices: 7 },
        Gene::Real {
            low: -1.0,
            high: 1.0,
        },
        Gene::Categorical { choices: 50 },
        Gene::Real {
            low: 10.0,
            high: 30.0,
        },
    ]);
    let n = 24;
    let nsga2 = Nsga2::new(space.clone(), settings(n, 3)).unwrap();
    let population = nsga2.initial_population();
    assert_eq!(population.len(), n);
    for (i, g) in population.iter().enumerate() {
        space.check_genome(g, "initial", i).unwrap();
    }
    for (gene, (low, high)) in [(1, (-1.0, 1.0)), (3, (10.0, 30.0))] {
        // Exactly one sample per stratum of width (high - low) / n.
        let mut strata: Vec<usize> = population
            .iter()
            .map(|g| (((g.real(gene).unwrap() - low) / (high - low)) * n as f64).floor() as usize)
            .collect();
        strata.sort_unstable();
        assert_eq!(strata, (0..n).collect::<Vec<_>>(), "gene {gene}");
    }
    // 24 samples of 7 levels: every level 3 or 4 times.
    let mut counts = [0usize; 7];
    for g in &population {
        counts[g.category(0).unwrap()] += 1;
    }
    assert!(counts.iter().all(|&c| c == 3 || c == 4), "{counts:?}");
    // Fewer samples than levels: all distinct, and not a fixed stride (random subset).
    let mut levels: Vec<usize> = population.iter().map(|g| g.category(2).unwrap()).collect();
    levels.sort_unstable();
    levels.dedup();
    assert_eq!(levels.len(), n);
    assert!(levels.iter().any(|l| l % 2 == 1) && levels.iter().any(|l| l % 2 == 0));
    // Same seed, same sample; another seed, another sample.
    assert_eq!(population, nsga2.initial_population());
    let other = Nsga2::new(space, settings(n, 4))
        .unwrap()
        .initial_population();
    assert_ne!(population, other);
}

/// One categorical gene (10 levels) and one real gene; objectives depend on both.
fn mixed_space() -> SearchSpace {
    SearchSpace::new(vec![
        Gene::Categorical { choices: 10 },
        Gene::Real {
            low: 0.0,
            high: 1.0,
        },
    ])
}

fn mixed_eval(g: &Genome) -> Evaluation {
    let c = g.category(0).unwrap();
    let x = g.real(1).unwrap();
    // Only level 3 reaches the true front; its neighbours in index order are worst, so a
    // search that treats the index as a number gains nothing from them.
    let offset = match c {
        3 => 0.0,
        2 | 4 => 1.0,
        _ => 0.3,
    };
    Evaluation::feasible(vec![x + offset, 1.0 - x + offset])
}

#[test]
fn categorical_genes_are_swapped_never_averaged() {
    let space = mixed_space();
    let s = Nsga2Settings {
        population_size: 40,
        mutation_probability: Some(0.0),
        crossover_probability: 1.0,
        ..Default::default()
    };
    let nsga2 = Nsga2::new(space, s).unwrap();
    // Half the population at level 1, half at level 9: an arithmetic crossover would
    // produce 5 (or anything between); a uniform swap only 1 or 9.
    let genomes: Vec<Genome> = (0..40)
        .map(|i| Genome {
            values: vec![
                GeneValue::Category(if i % 2 == 0 { 1 } else { 9 }),
                GeneValue::Real(i as f64 / 40.0),
            ],
        })
        .collect();
    let population = evaluate_all(genomes, mixed_eval);
    let mut seen = std::collections::BTreeSet::new();
    for generation in 0..20 {
        for child in nsga2.offspring(&population, generation).unwrap() {
            seen.insert(child.category(0).unwrap());
        }
    }
    assert_eq!(seen.into_iter().collect::<Vec<_>>(), vec![1, 9]);
}

#[test]
fn categorical_mutation_reassigns_uniformly_to_another_level() {
    let s = Nsga2Settings {
        population_size: 100,
        mutation_probability: Some(1.0),
        crossover_probability: 0.0,
        eliminate_duplicates: false,
        ..Default::default()
    };
    let nsga2 = Nsga2::new(mixed_space(), s).unwrap();
    let genomes: Vec<Genome> = (0..100)
        .map(|i| Genome {
            values: vec![GeneValue::Category(3), GeneValue::Real(i as f64 / 100.0)],
        })
        .collect();
    let population = evaluate_all(genomes, mixed_eval);
    let mut counts = [0usize; 10];
    for generation in 0..90 {
        for child in nsga2.offspring(&population, generation).unwrap() {
            counts[child.category(0).unwrap()] += 1;
        }
    }
    assert_eq!(counts[3], 0, "mutation must change the level");
    // 9000 draws over 9 levels: 1000 expected each, sd ~ 31; allow 5 sd.
    for (level, &c) in counts.iter().enumerate().filter(|(l, _)| *l != 3) {
        assert!(
            (c as f64 - 1000.0).abs() < 160.0,
            "level {level}: {c} of 9000"
        );
    }
}

#[test]
fn mixed_space_converges_to_the_right_category() {
    let s = Nsga2Settings {
        population_size: 40,
        generations: 40,
        seed: 1,
        ..Default::default()
    };
    let result = run(mixed_eval, mixed_space(), s).unwrap();
    let objectives: Vec<Vec<f64>> = result
        .population
        .iter()
        .map(|p| p.evaluation.objectives.clone())
        .collect();
    let front = non_dominated(&objectives);
    // Every member of the final population is on the true front f1 + f2 = 1 (level 3),
    // and the front is spread over x: both ends within 0.05 of the extremes.
    assert!(
        result
            .population
            .iter()
            .all(|p| p.genome.category(0) == Some(3))
    );
    assert_eq!(front.len(), 40);
    let xs: Vec<f64> = result
        .population
        .iter()
        .map(|p| p.genome.real(1).unwrap())
        .collect();
    let (lo, hi) = xs
        .iter()
        .fold((1.0f64, 0.0f64), |(a, b), &x| (a.min(x), b.max(x)));
    assert!(lo < 0.05 && hi > 0.95, "spread [{lo}, {hi}]");
}

#[test]
fn constrained_problem_keeps_only_feasible_solutions() {
    // ZDT1 with 10 variables restricted to x1 >= 0.5; infeasible candidates carry no
    // objectives at all (a failed flight has none). True front: f2 = 1 - sqrt(f1), f1 in [0.5, 1].
    let space = SearchSpace::uniform_real(10, 0.0, 1.0);
    let eval = |g: &Genome| {
        let x = g.reals();
        if x[0] < 0.5 {
            return Evaluation::infeasible(0.5 - x[0]);
        }
        let gsum = 1.0 + 9.0 * x[1..].iter().sum::<f64>() / 9.0;
        Evaluation::feasible(vec![x[0], gsum * (1.0 - (x[0] / gsum).sqrt())])
    };
    let s = Nsga2Settings {
        population_size: 60,
        generations: 150,
        seed: 2,
        ..Default::default()
    };
    let result = run(eval, space, s).unwrap();
    assert!(result.population.iter().all(|p| p.evaluation.is_feasible()));
    let objectives: Vec<Vec<f64>> = result
        .population
        .iter()
        .map(|p| p.evaluation.objectives.clone())
        .collect();
    let true_front: Vec<Vec<f64>> = (0..=500)
        .map(|i| {
            let f1 = 0.5 + 0.5 * i as f64 / 500.0;
            vec![f1, 1.0 - f1.sqrt()]
        })
        .collect();
    let value = igd(&objectives, &true_front).unwrap();
    // 60 points evenly spread over a front of length ~0.55 leave ~0.005 to the nearest
    // one; measured 0.0029 (seed 2); 0.01 still needs g within ~1 % of its optimum.
    assert!(value < 0.01, "IGD {value}");
    assert!(objectives.iter().all(|o| o[0] >= 0.5));
}

fn zdt1_individuals(genomes: Vec<Genome>) -> Vec<Individual> {
    evaluate_all(genomes, |g| Zdt::Zdt1.evaluate(g).unwrap())
}

#[test]
fn survival_is_elitist_by_rank_then_crowding_and_feasibility() {
    let space = SearchSpace::uniform_real(1, 0.0, 1.0);
    let nsga2 = Nsga2::new(space, settings(4, 0)).unwrap();
    let ind = |x: f64, e: Evaluation| Individual {
        genome: Genome {
            values: vec![GeneValue::Real(x)],
        },
        evaluation: e,
    };
    let parents = vec![
        ind(0.0, Evaluation::infeasible(0.2)),
        ind(0.1, Evaluation::feasible(vec![2.0, 2.0])),
        ind(0.2, Evaluation::feasible(vec![0.0, 1.0])),
        ind(0.3, Evaluation::infeasible(0.1)),
    ];
    let offspring = vec![
        ind(0.4, Evaluation::feasible(vec![1.0, 0.0])),
        ind(0.5, Evaluation::feasible(vec![0.5, 0.5])),
        ind(0.6, Evaluation::feasible(vec![0.6, 0.6])),
        ind(0.7, Evaluation::feasible(vec![0.45, 0.55])),
    ];
    let survivors = nsga2.survive(parents, offspring).unwrap();
    let xs: Vec<f64> = survivors
        .iter()
        .map(|s| s.genome.real(0).unwrap())
        .collect();
    // Front 0 = {(0,1), (1,0), (0.5,0.5), (0.45,0.55)}: exactly 4, no truncation needed;
    // returned by decreasing crowding: the two boundary points first (index order), then
    // (0.5,0.5) with 0.55 + 0.55 = 1.1 before (0.45,0.55) with 0.5 + 0.5 = 1.0.
    assert_eq!(xs, vec![0.2, 0.4, 0.5, 0.7]);

    // With a duplicate-heavy and infeasible-heavy pool the feasible always go first, and
    // among infeasible the smaller violation.
    let parents = vec![
        ind(0.0, Evaluation::infeasible(0.3)),
        ind(0.1, Evaluation::infeasible(0.1)),
        ind(0.2, Evaluation::infeasible(0.2)),
        ind(0.3, Evaluation::infeasible(0.1)),
    ];
    let offspring = vec![
        ind(0.4, Evaluation::feasible(vec![5.0, 5.0])),
        ind(0.5, Evaluation::infeasible(0.05)),
        ind(0.6, Evaluation::infeasible(0.4)),
        ind(0.7, Evaluation::infeasible(0.1)),
    ];
    let survivors = nsga2.survive(parents, offspring).unwrap();
    let xs: Vec<f64> = survivors
        .iter()
        .map(|s| s.genome.real(0).unwrap())
        .collect();
    // Feasible 0.4, then violation 0.05 (0.5), then two of the three at violation 0.1 in
    // index order (0.1, 0.3).
    assert_eq!(xs, vec![0.4, 0.5, 0.1, 0.3]);
}

#[test]
fn bad_populations_are_rejected_with_the_culprit_named() {
    let nsga2 = Nsga2::new(Zdt::Zdt1.space(), settings(4, 0)).unwrap();
    let mut population = zdt1_individuals(nsga2.initial_population());
    assert!(matches!(
        nsga2.offspring(&population[..3], 0),
        Err(OptimizeError::Length {
            what: "population",
            expected: 4,
            got: 3
        })
    ));
    population[2].evaluation.objectives[1] = f64::NAN;
    let message = nsga2.offspring(&population, 0).unwrap_err().to_string();
    assert!(
        message.contains("population 2") && message.contains("NaN"),
        "{message}"
    );
    population[2].evaluation = Evaluation::feasible(vec![1.0]);
    let message = nsga2.offspring(&population, 0).unwrap_err().to_string();
    assert!(
        message.contains("population 2") && message.contains("objectives"),
        "{message}"
    );
    population[2].evaluation = Evaluation::infeasible(-1.0);
    assert!(
        nsga2
            .offspring(&population, 0)
            .unwrap_err()
            .to_string()
            .contains("violation")
    );
    population[2].evaluation = Evaluation::infeasible(1.0);
    population[1].genome.values[5] = GeneValue::Real(1.5);
    let message = nsga2.offspring(&population, 0).unwrap_err().to_string();
    assert!(
        message.contains("population 1") && message.contains("gene 5"),
        "{message}"
    );
    population[1].genome.values[5] = GeneValue::Category(0);
    assert!(
        nsga2
            .survive(population.clone(), vec![])
            .unwrap_err()
            .to_string()
            .contains("parents 1")
    );
    population[1].genome.values.pop();
    assert!(
        nsga2
            .survive(vec![], population)
            .unwrap_err()
            .to_string()
            .contains("offspring 1")
    );
}

#[test]
fn duplicates_are_eliminated_and_tiny_spaces_do_not_hang() {
    // 2 categorical genes of 10 levels: 100 genomes exist, 20 parents + 20 children fit.
    let space = SearchSpace::new(vec![Gene::Categorical { choices: 10 }; 2]);
    let eval = |g: &Genome| {
        let (a, b) = (g.category(0).unwrap() as f64, g.category(1).unwrap() as f64);
        Evaluation::feasible(vec![a + b, (a - b).abs()])
    };
    let nsga2 = Nsga2::new(space, settings(20, 5)).unwrap();
    let population = evaluate_all(nsga2.initial_population(), eval);
    for generation in 0..10 {
        let children = nsga2.offspring(&population, generation).unwrap();
        let mut all: Vec<Genome> = population.iter().map(|p| p.genome.clone()).collect();
        all.extend(children.iter().cloned());
        // The Latin hypercube may repeat a combination; children must be new.
        for i in population.len()..all.len() {
            for j in 0..i {
                assert_ne!(
                    all[i], all[j],
                    "generation {generation}: {i} duplicates {j}"
                );
            }
        }
    }
    // 1 gene of 3 levels cannot hold 4 + 4 distinct genomes: the duplicate budget runs out
    // and the offspring are still delivered.
    let tiny = Nsga2::new(
        SearchSpace::new(vec![Gene::Categorical { choices: 3 }]),
        settings(4, 0),
    )
    .unwrap();
    let population = evaluate_all(tiny.initial_population(), |g| {
        Evaluation::feasible(vec![g.category(0).unwrap() as f64])
    });
    assert_eq!(tiny.offspring(&population, 0).unwrap().len(), 4);
}

#[test]
fn offspring_depend_only_on_seed_generation_and_population() {
    let nsga2 = Nsga2::new(Zdt::Zdt1.space(), settings(20, 9)).unwrap();
    let population = zdt1_individuals(nsga2.initial_population());
    let a = nsga2.offspring(&population, 3).unwrap();
    // A separately built optimiser (as after a restart) gives the same offspring.
    let again = Nsga2::new(Zdt::Zdt1.space(), settings(20, 9)).unwrap();
    assert_eq!(a, again.offspring(&population, 3).unwrap());
    assert_ne!(a, nsga2.offspring(&population, 4).unwrap());
    let other_seed = Nsga2::new(Zdt::Zdt1.space(), settings(20, 10)).unwrap();
    assert_ne!(a, other_seed.offspring(&population, 3).unwrap());
}

/// Drives NSGA-II by hand, evaluating each batch in reverse order (as a parallel pool
/// finishing out of order would) and putting results back by position.
fn ask_tell(nsga2: &Nsga2, mut population: Vec<Individual>, from: u64, to: u64) -> Vec<Individual> {
    for generation in from..to {
        let children = nsga2.offspring(&population, generation).unwrap();
        let mut evaluated: Vec<Option<Individual>> = vec![None; children.len()];
        for (i, genome) in children.into_iter().enumerate().rev() {
            let evaluation = Zdt::Zdt1.evaluate(&genome).unwrap();
            evaluated[i] = Some(Individual { genome, evaluation });
        }
        population = nsga2
            .survive(population, evaluated.into_iter().flatten().collect())
            .unwrap();
    }
    population
}

#[test]
fn stopped_study_resumes_bit_identically() {
    let s = Nsga2Settings {
        population_size: 20,
        generations: 30,
        seed: 42,
        ..Default::default()
    };
    let reference = run(
        |g| Zdt::Zdt1.evaluate(g).unwrap(),
        Zdt::Zdt1.space(),
        s.clone(),
    )
    .unwrap();

    let nsga2 = Nsga2::new(Zdt::Zdt1.space(), s.clone()).unwrap();
    let initial = nsga2
        .survive(zdt1_individuals(nsga2.initial_population()), vec![])
        .unwrap();
    let halfway = ask_tell(&nsga2, initial, 0, 12);
    // Persist everything a study keeps (optimiser and closed generation), as JSON text.
    let saved = serde_json::to_string(&(&nsga2, 12u64, &halfway)).unwrap();
    let (restored, generation, population): (Nsga2, u64, Vec<Individual>) =
        serde_json::from_str(&saved).unwrap();
    let finished = ask_tell(&restored, population, generation, 30);
    assert_eq!(
        finished, reference.population,
        "resumed run differs from the uninterrupted one"
    );
    assert_eq!(reference.evaluations, 20 * 31);
}

#[test]
fn results_do_not_depend_on_thread_count() {
    let s = Nsga2Settings {
        population_size: 40,
        generations: 25,
        seed: 8,
        ..Default::default()
    };
    let in_pool = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                run(
                    |g| Zdt::Zdt3.evaluate(g).unwrap(),
                    Zdt::Zdt3.space(),
                    s.clone(),
                )
                .unwrap()
            })
    };
    let one = in_pool(1);
    assert_eq!(one, in_pool(2));
    assert_eq!(one, in_pool(3));
}
