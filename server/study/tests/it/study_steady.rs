//! Steady-state studies (`mode = steady-state`): the budget is flown and every row stored, the
//! (μ + 1) reduction keeps μ members, a stopped and resumed study equals an uninterrupted one
//! row for row given the same completion order (one slot), and old configurations read back
//! identical.

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};

use jc_design::Workbench;
use jc_optimize::hypervolume::hypervolume_2d;
use jc_optimize::pareto::non_dominated;
use jc_store::{RunnerLock, Store};
use jc_study::{
    Candidate, Evaluated, Evaluator, Event, FlightEvaluator, Outcome, Overrides, Preset,
    RunOutcome, StudyConfig, StudyMode, create_study, run_study,
};

/// A cheap trade-off with an infeasible region (no flight).
struct Bowl;

impl Evaluator for Bowl {
    fn evaluate(&self, c: &Candidate) -> Evaluated {
        let x: Vec<f64> = c.weights.0.iter().map(|w| w.log10()).collect();
        if x[1] > 0.7 {
            return Outcome::infeasible(x[1] - 0.7, "w_l").into();
        }
        let bowl: f64 = x[2..].iter().map(|v| v * v).sum::<f64>();
        let offset = 0.05 * (c.cluster % 3) as f64;
        let f1 = ((x[0] + 1.0) / 2.0).powi(2) + bowl + offset;
        let f2 = ((x[0] - 1.0) / 2.0).powi(2) + bowl + offset;
        Outcome::feasible(f1, 1000.0 * f2).into()
    }
}

fn config(mode: StudyMode, k: usize, population: usize, generations: usize) -> StudyConfig {
    StudyConfig::from_preset(
        Preset::Paper50,
        &Overrides {
            k: Some(k),
            population: Some(population),
            generations: Some(generations),
            design_count: Some(50),
            track: Some("short".into()),
            seed: Some(2),
            mode: Some(mode),
            ..Overrides::default()
        },
    )
    .unwrap()
}

/// Runs study `id` to its end on one thread; with `stop_every`, the run is interrupted after
/// that many evaluations stored by each run (and resumed) until it finishes. Returns the runs.
fn run(path: &Path, id: i64, evaluator: &impl Evaluator, stop_every: Option<usize>) -> usize {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let mut runs = 0;
    loop {
        runs += 1;
        assert!(runs < 100, "the study does not finish");
        let interrupt = AtomicBool::new(false);
        let mut seen = 0;
        let outcome = pool.install(|| {
            let mut store = Store::open(path).unwrap();
            let lock = RunnerLock::acquire(path).unwrap();
            run_study(&mut store, &lock, id, evaluator, &interrupt, &mut |e| {
                if let Event::Evaluated { .. } = e {
                    seen += 1;
                    if stop_every.is_some_and(|n| seen >= n) {
                        interrupt.store(true, Ordering::SeqCst);
                    }
                }
            })
            .unwrap()
        });
        if outcome == RunOutcome::Finished {
            return runs;
        }
    }
}

/// Every row in id (integration) order as (generation, index, genes, objective bits,
/// violation bits), and every closed generation as (population ids as (generation, index),
/// hypervolume bits, front size).
type Rows = Vec<(u64, usize, String, Option<[u64; 2]>, u64)>;
type Gens = Vec<(Vec<(u64, usize)>, u64, usize)>;

fn snapshot(path: &Path, id: i64) -> (Rows, Gens) {
    let store = Store::open_read_only(path).unwrap();
    let mut rows = store.evaluations(id).unwrap();
    rows.sort_by_key(|r| r.id);
    let slot = |eid: i64| {
        let r = rows.iter().find(|r| r.id == eid).unwrap();
        (r.generation, r.index)
    };
    let gens = store
        .generations(id)
        .unwrap()
        .iter()
        .map(|g| {
            (
                g.population.iter().map(|m| slot(m.evaluation_id)).collect(),
                g.hypervolume.to_bits(),
                g.front_size,
            )
        })
        .collect();
    let rows = rows
        .iter()
        .map(|r| {
            (
                r.generation,
                r.index,
                r.genes_json.clone(),
                r.objectives.map(|o| o.map(f64::to_bits)),
                r.violation.to_bits(),
            )
        })
        .collect();
    (rows, gens)
}

fn new_study(dir: &Path, name: &str, config: &StudyConfig) -> (std::path::PathBuf, i64) {
    let path = dir.join(name);
    let mut store = Store::open(&path).unwrap();
    let id = create_study(&mut store, config, &Workbench::builtin()).unwrap();
    (path, id)
}

#[test]
fn steady_state_flies_the_budget_and_resumes_row_for_row() {
    let dir = tempfile::tempdir().unwrap();
    let (mu, generations) = (6usize, 5usize);
    let cfg = config(StudyMode::SteadyState, 5, mu, generations);
    assert!(!cfg.pruning, "steady-state turns pruning off");
    let (a, ia) = new_study(dir.path(), "a.db", &cfg);
    assert_eq!(run(&a, ia, &Bowl, None), 1);
    let (rows, gens) = snapshot(&a, ia);
    // The budget of the generational study, every row stored once, children in birth order
    // (one slot: child k is bred after child k − 1 is integrated).
    assert_eq!(rows.len(), mu * (generations + 1));
    let slots: Vec<(u64, usize)> = rows.iter().map(|r| (r.0, r.1)).collect();
    let expected: Vec<(u64, usize)> = (0..mu * (generations + 1))
        .map(|b| ((b / mu) as u64, b % mu))
        .collect();
    assert_eq!(slots, expected);
    // One closed generation-equivalent per μ integrations, each with μ distinct members.
    assert_eq!(gens.len(), generations + 1);
    for (population, _, _) in &gens {
        assert_eq!(population.len(), mu);
        let mut sorted = population.clone();
        sorted.sort();
        sorted.dedup();
        assert_eq!(sorted.len(), mu);
    }
    // Each stored hypervolume is the one of its population's feasible points, recomputed
    // here from the rows and the reference point.
    let store = Store::open_read_only(&a).unwrap();
    let reference = store.study(ia).unwrap().reference_point.unwrap();
    for (population, hv_bits, front_size) in &gens {
        let points: Vec<Vec<f64>> = population
            .iter()
            .filter_map(|(g, i)| rows.iter().find(|r| r.0 == *g && r.1 == *i))
            .filter_map(|r| r.3.map(|o| o.iter().map(|b| f64::from_bits(*b)).collect()))
            .collect();
        let front: Vec<Vec<f64>> = non_dominated(&points)
            .into_iter()
            .map(|i| points[i].clone())
            .collect();
        assert_eq!(front.len(), *front_size);
        let hv = hypervolume_2d(&front, reference).unwrap();
        assert!((hv - f64::from_bits(*hv_bits)).abs() <= 1e-12 * hv.max(1.0));
    }
    // The (μ + 1) reduction replaced members: the last population holds children.
    assert!(gens.last().unwrap().0.iter().any(|(g, _)| *g > 0));
    // Every child was recorded at submission with the genes it was stored with.
    let subs = store.submissions(ia).unwrap();
    assert_eq!(subs.len(), mu * generations);
    for (k, genes) in &subs {
        let b = mu + *k as usize;
        assert_eq!(&rows[b].2, genes);
    }
    drop(store);

    // Interrupted every 4 evaluations (inside the initial population and between children),
    // then resumed: the same rows in the same integration order, the same populations.
    let (b, ib) = new_study(dir.path(), "b.db", &cfg);
    let runs = run(&b, ib, &Bowl, Some(4));
    assert!(runs >= 8, "{runs} runs: the interruption did not happen");
    assert_eq!(snapshot(&b, ib), (rows.clone(), gens.clone()));

    // Not the generational study: the same seed breeds other children.
    let (c, ic) = new_study(
        dir.path(),
        "c.db",
        &config(StudyMode::Generational, 5, mu, generations),
    );
    run(&c, ic, &Bowl, None);
    let (gen_rows, _) = snapshot(&c, ic);
    assert_eq!(gen_rows.len(), rows.len());
    assert_eq!(gen_rows[..mu], rows[..mu], "the same initial population");
    assert_ne!(gen_rows[mu..], rows[mu..]);
}

#[test]
fn a_tiny_steady_state_flight_study_resumes_to_the_uninterrupted_rows() {
    // Real flights on `short` (K 3, population 4, 1 generation-equivalent, 50 designs).
    let dir = tempfile::tempdir().unwrap();
    let cfg = config(StudyMode::SteadyState, 3, 4, 1);
    let evaluator = FlightEvaluator::new(&cfg, &Workbench::builtin()).unwrap();
    let (a, ia) = new_study(dir.path(), "a.db", &cfg);
    run(&a, ia, &evaluator, None);
    let (b, ib) = new_study(dir.path(), "b.db", &cfg);
    let runs = run(&b, ib, &evaluator, Some(3));
    assert!(runs >= 3);
    let (rows, gens) = snapshot(&a, ia);
    assert_eq!(rows.len(), 8);
    assert_eq!(gens.len(), 2);
    assert_eq!(snapshot(&b, ib), (rows, gens));
}

#[test]
fn mode_round_trips_and_old_configurations_read_back_identical() {
    let generational = config(StudyMode::Generational, 3, 4, 1);
    let json = serde_json::to_string(&generational).unwrap();
    assert!(!json.contains("\"mode\""), "generational writes no mode");
    let back: StudyConfig = serde_json::from_str(&json).unwrap();
    assert_eq!(back, generational);
    assert_eq!(serde_json::to_string(&back).unwrap(), json);

    let steady = config(StudyMode::SteadyState, 3, 4, 1);
    let json = serde_json::to_string(&steady).unwrap();
    assert!(json.contains("\"mode\":\"steady-state\""));
    let back: StudyConfig = serde_json::from_str(&json).unwrap();
    assert_eq!(back.mode, StudyMode::SteadyState);
    assert_eq!(back, steady);

    let bad = json.replace("\"steady-state\"", "\"steady\"");
    assert!(serde_json::from_str::<StudyConfig>(&bad).is_err());
    let err = "steady".parse::<StudyMode>().unwrap_err().to_string();
    assert!(err.contains("mode"), "{err}");

    // Steady-state with pruning asked for is refused, naming the field.
    let err = StudyConfig::from_preset(
        Preset::Paper50,
        &Overrides {
            k: Some(3),
            population: Some(4),
            generations: Some(1),
            design_count: Some(50),
            track: Some("short".into()),
            mode: Some(StudyMode::SteadyState),
            pruning: Some(true),
            ..Overrides::default()
        },
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("pruning"), "{err}");
}
