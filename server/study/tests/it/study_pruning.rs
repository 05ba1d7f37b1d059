//! Exact pruning: a study with pruning has the same survivors, fronts and hypervolumes per
//! generation as the same study without, bit for bit, whatever the thread count and stops; its
//! pruned rows carry lower bounds of what the flight would have given.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};

use jc_design::Workbench;
use jc_flight::Track;
use jc_store::{EvaluationRow, RunnerLock, Store};
use jc_study::report::{PruningSummary, front};
use jc_study::runner::study_config;
use jc_study::{
    Candidate, Evaluated, Evaluator, Event, FlightEvaluator, Outcome, Overrides, Preset, PruneRule,
    PrunedBound, RunOutcome, StudyConfig, create_study, run_study,
};

/// (generation, index) of an evaluation.
pub(crate) type Slot = (u64, usize);

/// A synthetic "flight" of ten steps whose objectives grow linearly to their final values, so
/// that its running bound at step k is k/10 of them (≤ them bit for bit: k/10 ≤ 1 and
/// rounding is monotone). The objectives are those of a trade-off with an infeasible region.
struct Growing;

impl Growing {
    fn outcome(c: &Candidate) -> Outcome {
        let x: Vec<f64> = c.weights.0.iter().map(|w| w.log10()).collect();
        if x[1] > 0.7 {
            return Outcome::infeasible(x[1] - 0.7, "w_l");
        }
        // A steep bowl: a mutation of a converged parent is often worse in both objectives
        // than the whole population, which is what pruning against the parents catches.
        let bowl: f64 = x[2..].iter().map(|v| v * v).sum::<f64>() * 3.0;
        let offset = 0.05 * (c.cluster % 3) as f64;
        let f1 = ((x[0] + 1.0) / 2.0).powi(2) + bowl + offset;
        let f2 = ((x[0] - 1.0) / 2.0).powi(2) + bowl + offset;
        Outcome::feasible(f1, 1000.0 * f2)
    }
}

impl Evaluator for Growing {
    fn evaluate(&self, c: &Candidate) -> Evaluated {
        Self::outcome(c).into()
    }

    fn evaluate_pruned(&self, c: &Candidate, rule: &PruneRule) -> Evaluated {
        let full = Self::outcome(c);
        let Some(f) = full.objectives else {
            return full.into();
        };
        for k in 1..=10 {
            let s = k as f64 / 10.0;
            let bound = [f[0] * s, f[1] * s];
            if rule.cannot_survive(bound) {
                return Outcome::pruned(
                    PrunedBound {
                        mse_total_m2: bound[0],
                        energy_j: bound[1],
                        flown_s: k as f64,
                    },
                    1.0 - s,
                    "pruned",
                )
                .into();
            }
        }
        full.into()
    }
}

fn synthetic_config(seed: u64, pruning: bool) -> StudyConfig {
    StudyConfig::from_preset(
        Preset::Paper50,
        &Overrides {
            k: Some(6),
            population: Some(10),
            generations: Some(6),
            design_count: Some(60),
            track: Some("short".into()),
            seed: Some(seed),
            pruning: Some(pruning),
            ..Overrides::default()
        },
    )
    .unwrap()
}

/// Runs study `id` of `path` to its end on `threads` threads; `stop_after` interrupts the run
/// after that many evaluations stored (then it is resumed until it finishes).
pub(crate) fn run(
    path: &Path,
    id: i64,
    evaluator: &impl Evaluator,
    threads: usize,
    stop_after: Option<usize>,
) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    let mut stops = 0;
    loop {
        let interrupt = AtomicBool::new(false);
        let mut seen = 0;
        let outcome = pool.install(|| {
            let mut store = Store::open(path).unwrap();
            let lock = RunnerLock::acquire(path).unwrap();
            run_study(&mut store, &lock, id, evaluator, &interrupt, &mut |e| {
                if let Event::Evaluated { .. } = e {
                    seen += 1;
                    if stop_after.is_some_and(|n| seen >= n) && stops < 3 {
                        interrupt.store(true, Ordering::SeqCst);
                    }
                }
            })
            .unwrap()
        });
        if outcome == RunOutcome::Finished {
            return;
        }
        stops += 1;
    }
}

/// What must not change with pruning: per closed generation the survivors (as slots, best
/// first), the hypervolume's bits and the front size; the reference point; the study's front.
#[derive(Debug, PartialEq)]
pub(crate) struct Selection {
    pub(crate) generations: Vec<(Vec<Slot>, u64, usize)>,
    reference: Option<[u64; 2]>,
    front: Vec<(Slot, [u64; 2])>,
}

pub(crate) fn selection(path: &Path, id: i64) -> (Selection, Vec<EvaluationRow>) {
    let store = Store::open_read_only(path).unwrap();
    let rows = store.evaluations(id).unwrap();
    let slot_of: BTreeMap<i64, Slot> = rows
        .iter()
        .map(|r| (r.id, (r.generation, r.index)))
        .collect();
    let generations = store
        .generations(id)
        .unwrap()
        .into_iter()
        .map(|g| {
            let slots = g
                .population
                .iter()
                .map(|m| slot_of[&m.evaluation_id])
                .collect();
            (slots, g.hypervolume.to_bits(), g.front_size)
        })
        .collect();
    let reference = store
        .study(id)
        .unwrap()
        .reference_point
        .map(|r| r.map(f64::to_bits));
    let front = front(&rows)
        .into_iter()
        .map(|i| {
            let r = &rows[i];
            (
                (r.generation, r.index),
                r.objectives.unwrap().map(f64::to_bits),
            )
        })
        .collect();
    (
        Selection {
            generations,
            reference,
            front,
        },
        rows,
    )
}

/// Compares a pruned study with the same study unpruned; returns how many rows were pruned.
pub(crate) fn assert_same_selection(pruned: (&Path, i64), full: (&Path, i64)) -> usize {
    let (with, rows) = selection(pruned.0, pruned.1);
    let (without, full_rows) = selection(full.0, full.1);
    assert_eq!(with, without, "pruning changed the selection");
    assert_eq!(rows.len(), full_rows.len());
    let survivors: std::collections::BTreeSet<Slot> = with
        .generations
        .iter()
        .flat_map(|g| g.0.iter().copied())
        .collect();
    let mut count = 0;
    for (p, f) in rows.iter().zip(&full_rows) {
        assert_eq!((p.generation, p.index), (f.generation, f.index));
        assert_eq!(p.genes_json, f.genes_json);
        assert!(f.pruned.is_none(), "the unpruned study pruned a flight");
        match &p.pruned {
            None => {
                assert_eq!(
                    p.objectives.map(|o| o.map(f64::to_bits)),
                    f.objectives.map(|o| o.map(f64::to_bits))
                );
                assert_eq!(p.violation.to_bits(), f.violation.to_bits());
                assert_eq!(p.feasible, f.feasible);
            }
            Some(b) => {
                count += 1;
                assert!(
                    p.generation > 0,
                    "the initial population has no parents to prune against"
                );
                assert!(!p.feasible && p.objectives.is_none() && p.violation > 0.0);
                assert!(!survivors.contains(&(p.generation, p.index)));
                // The bound is below what the flight gives when flown in full (or it fails).
                if let Some(o) = f.objectives {
                    assert!(
                        b.mse_total_m2 <= o[0] && b.energy_j <= o[1],
                        "{b:?} vs {o:?}"
                    );
                }
            }
        }
    }
    count
}

pub(crate) fn new_study(dir: &Path, name: &str, config: &StudyConfig) -> (std::path::PathBuf, i64) {
    let path = dir.join(name);
    let mut store = Store::open(&path).unwrap();
    let id = create_study(&mut store, config, &Workbench::builtin()).unwrap();
    (path, id)
}

#[test]
fn synthetic_studies_select_the_same_with_pruning_whatever_the_threads_and_stops() {
    let dir = tempfile::tempdir().unwrap();
    let mut pruned_total = 0;
    for seed in [1, 2, 3, 4] {
        let (full_db, full_id) = new_study(
            dir.path(),
            &format!("full-{seed}.db"),
            &synthetic_config(seed, false),
        );
        run(&full_db, full_id, &Growing, 1, None);
        for (threads, stop_after) in [(1, None), (3, None), (2, Some(7))] {
            let name = format!("pruned-{seed}-{threads}-{stop_after:?}.db");
            let (db, id) = new_study(dir.path(), &name, &synthetic_config(seed, true));
            run(&db, id, &Growing, threads, stop_after);
            let n = assert_same_selection((&db, id), (&full_db, full_id));
            pruned_total += n;
            // The pruned rows themselves are the same in every run of the study.
            let rows = |p: &Path, i| -> Vec<(Slot, Option<[u64; 3]>)> {
                Store::open_read_only(p)
                    .unwrap()
                    .evaluations(i)
                    .unwrap()
                    .iter()
                    .map(|r| {
                        let b = r
                            .pruned
                            .map(|b| [b.mse_total_m2, b.energy_j, b.flown_s].map(f64::to_bits));
                        ((r.generation, r.index), b)
                    })
                    .collect()
            };
            let first = format!("pruned-{seed}-1-None.db");
            assert_eq!(rows(&db, id), rows(&dir.path().join(first), 1));
            // The summary counts them, and the time they did not fly (10 s "track" per flight
            // here is not the synthetic one's: the config's track is `short`, 15 s).
            let store = Store::open_read_only(&db).unwrap();
            let cfg = study_config(&store.study(id).unwrap()).unwrap();
            let all = store.evaluations(id).unwrap();
            let s = PruningSummary::of(&cfg, &all);
            assert!(s.enabled);
            assert_eq!(s.pruned, n);
            let track_s = cfg.track.end_time_s();
            let expected: f64 = all
                .iter()
                .filter_map(|r| r.pruned)
                .map(|b| track_s - b.flown_s)
                .sum();
            assert!((s.flight_time_saved_s - expected).abs() < 1e-9, "{s:?}");
        }
    }
    // At least one per seed on average (each seed's three runs prune the same rows); 18 when
    // written, out of 60 offspring per study.
    assert!(pruned_total >= 4 * 3, "only {pruned_total} pruned");
}

#[test]
fn studies_without_the_setting_do_not_prune() {
    // A configuration stored before pruning existed has no `pruning` key: it reads as off, and
    // a study with pruning off writes no key, so its stored configuration is unchanged.
    let off = synthetic_config(1, false);
    let json = serde_json::to_string(&off).unwrap();
    assert!(!json.contains("pruning"), "{json}");
    let back: StudyConfig = serde_json::from_str(&json).unwrap();
    assert!(!back.pruning);
    let on = serde_json::to_string(&synthetic_config(1, true)).unwrap();
    assert!(on.contains("\"pruning\":true"));
    assert!(
        StudyConfig::from_preset(Preset::Paper50, &Overrides::default())
            .unwrap()
            .pruning
    );
}

/// `track` cut to its first `waypoints` waypoints, written as a JSON track file.
fn cut_track(dir: &Path, track: &str, waypoints: usize) -> String {
    let mut spec = Track::builtin(track).unwrap().spec().clone();
    spec.waypoints.truncate(waypoints);
    spec.name = format!("{track}-cut");
    let path = dir.join(format!("{track}-cut.json"));
    std::fs::write(&path, serde_json::to_string(&spec).unwrap()).unwrap();
    path.display().to_string()
}

fn flight_config(
    track: &str,
    seed: u64,
    population: usize,
    generations: usize,
    pruning: bool,
) -> StudyConfig {
    StudyConfig::from_preset(
        Preset::Paper50,
        &Overrides {
            k: Some(4),
            population: Some(population),
            generations: Some(generations),
            design_count: Some(40),
            track: Some(track.into()),
            seed: Some(seed),
            mpc_period_s: Some(0.01),
            pruning: Some(pruning),
            ..Overrides::default()
        },
    )
    .unwrap()
}

/// Real flights on both tracks cut short (their first three waypoints: hover, then the climb).
/// `short` seed 2 prunes one of its 12 offspring; the `gates` case is there for the other track.
#[test]
fn flown_studies_select_the_same_with_pruning() {
    let dir = tempfile::tempdir().unwrap();
    let mut pruned = 0;
    for (track, seed, population, generations) in [("short", 2, 6, 2), ("gates", 3, 4, 1)] {
        let file = cut_track(dir.path(), track, 3);
        let full_cfg = flight_config(&file, seed, population, generations, false);
        let evaluator = FlightEvaluator::new(&full_cfg, &Workbench::builtin()).unwrap();
        let (full_db, full_id) = new_study(dir.path(), &format!("{track}-full.db"), &full_cfg);
        run(&full_db, full_id, &evaluator, 2, None);
        let cfg = flight_config(&file, seed, population, generations, true);
        let (db, id) = new_study(dir.path(), &format!("{track}-pruned.db"), &cfg);
        run(&db, id, &evaluator, 2, None);
        let n = assert_same_selection((&db, id), (&full_db, full_id));
        eprintln!("{track} seed {seed}: {n} pruned");
        pruned += n;
    }
    assert!(pruned > 0, "no flight was pruned: the test proves nothing");
}

#[test]
fn a_study_that_pruned_nothing_saved_plus_zero_seconds() {
    // Summed from an empty list, f64's `Sum` gives −0.0, which `study show` printed as
    // "-0.0 s of flight time saved".
    let s = PruningSummary::of(&synthetic_config(1, true), &[]);
    assert_eq!(s.pruned, 0);
    assert!(
        s.flight_time_saved_s == 0.0 && s.flight_time_saved_s.is_sign_positive(),
        "{s:?}"
    );
    assert!(
        s.flight_time_s == 0.0 && s.flight_time_s.is_sign_positive(),
        "{s:?}"
    );
}
