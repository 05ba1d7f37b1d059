//! Persisted studies with a cheap synthetic evaluator: the runner reproduces the in-memory
//! NSGA-II exactly, and results do not depend on thread count, stops or lost rows, nor on
//! the database behind the persistence interface (SQLite or memory).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use jc_optimize::{Evaluation, Genome, hypervolume_2d, non_dominated, run_with_observer};
use jc_store::{RunnerLock, Store};
use jc_study::persist::{
    EvaluationRecords, ExecutorRecords, PersistError, PersistResult, RunnerLease, StressRecords,
    StudyRecords, StudyStore,
};
use jc_study::records::{
    ClusteringRow, EvaluationRow, ExecutorRow, GenerationRow, NewClustering, NewDesignSet,
    NewEvaluation, NewGeneration, NewStudy, SlurmTaskRow, SlurmTaskState, StudyProgress, StudyRow,
    StudyState,
};
use jc_study::runner::{representatives, study_config};
use jc_study::{
    Candidate, Evaluated, Evaluator, Event, Outcome, Overrides, Preset, RunOutcome, StudyConfig,
    StudyError, create_study, run_study,
};

/// A deterministic two-objective stand-in for a flight: a trade-off along log10(w_x), a bowl in
/// the other weights, a per-cluster offset, and an infeasible region (log10 w_l > 0.6).
struct Synthetic {
    calls: AtomicUsize,
    /// Wall time each evaluation takes, so that stops land in the middle of a generation.
    delay: std::time::Duration,
}

impl Synthetic {
    fn new() -> Self {
        Self {
            calls: AtomicUsize::new(0),
            delay: std::time::Duration::ZERO,
        }
    }

    fn outcome(c: &Candidate) -> Outcome {
        let x: Vec<f64> = c.weights.0.iter().map(|w| w.log10()).collect();
        if x[1] > 0.6 {
            return Outcome::infeasible(x[1] - 0.6, "synthetic: w_l too high");
        }
        let bowl: f64 = x[2..].iter().map(|v| v * v).sum::<f64>() * 0.05;
        let offset = 0.02 * (c.cluster % 4) as f64;
        let f1 = ((x[0] + 1.0) / 2.0).powi(2) + bowl + offset;
        let f2 = ((x[0] - 1.0) / 2.0).powi(2) + bowl + offset + 0.1 * x[1].abs();
        Outcome::feasible(f1, 1000.0 * f2)
    }
}

impl Evaluator for Synthetic {
    fn evaluate(&self, c: &Candidate) -> Evaluated {
        self.calls.fetch_add(1, Ordering::SeqCst);
        std::thread::sleep(self.delay);
        Self::outcome(c).into()
    }
}

fn config(seed: u64, population: usize, generations: usize) -> StudyConfig {
    StudyConfig::from_preset(
        Preset::Paper50,
        &Overrides {
            k: Some(10),
            population: Some(population),
            generations: Some(generations),
            design_count: Some(200),
            track: Some("short".into()),
            seed: Some(seed),
            ..Overrides::default()
        },
    )
    .unwrap()
}

fn new_db(dir: &Path, name: &str, config: &StudyConfig) -> (PathBuf, i64) {
    let path = dir.join(name);
    let mut store = Store::open(&path).unwrap();
    let id = create_study(&mut store, config, &jc_design::Workbench::builtin()).unwrap();
    (path, id)
}

/// Runs a study to its end (or stop) on a rayon pool of `threads`.
fn run_on(
    path: &Path,
    id: i64,
    evaluator: &Synthetic,
    threads: usize,
    interrupt: &AtomicBool,
    observer: &mut (dyn FnMut(&Event) + Send),
) -> Result<RunOutcome, StudyError> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let mut store = Store::open(path).unwrap();
        let lock = RunnerLock::acquire(path).unwrap();
        run_study(&mut store, &lock, id, evaluator, interrupt, observer)
    })
}

fn finish(path: &Path, id: i64, threads: usize) -> usize {
    let evaluator = Synthetic::new();
    let outcome = run_on(
        path,
        id,
        &evaluator,
        threads,
        &AtomicBool::new(false),
        &mut |_| {},
    )
    .unwrap();
    assert_eq!(outcome, RunOutcome::Finished);
    evaluator.calls.load(Ordering::SeqCst)
}

/// What must be identical between two runs of a study: per (generation, index) the genes,
/// objectives (bit patterns), feasibility and violation; per generation the population as
/// (generation, index) slots and the hypervolume; the reference point.
/// (generation, index) of an evaluation.
type Slot = (u64, usize);
/// Genes, objective bits, feasible, violation bits.
type Stored = (String, Option<[u64; 2]>, bool, u64);

#[derive(Debug, PartialEq)]
struct Results {
    evaluations: BTreeMap<Slot, Stored>,
    generations: Vec<(u64, Vec<Slot>, u64)>,
    reference: Option<[u64; 2]>,
}

fn results(path: &Path, id: i64) -> Results {
    results_in(&Store::open_read_only(path).unwrap(), id)
}

fn results_in(store: &dyn StudyStore, id: i64) -> Results {
    let rows = store.evaluations(id).unwrap();
    let slot: BTreeMap<i64, (u64, usize)> = rows
        .iter()
        .map(|r| (r.id, (r.generation, r.index)))
        .collect();
    let evaluations = rows
        .iter()
        .map(|r| {
            (
                (r.generation, r.index),
                (
                    r.genes_json.clone(),
                    r.objectives.map(|o| o.map(f64::to_bits)),
                    r.feasible,
                    r.violation.to_bits(),
                ),
            )
        })
        .collect();
    let generations = store
        .generations(id)
        .unwrap()
        .into_iter()
        .map(|g| {
            (
                g.generation,
                g.population
                    .iter()
                    .map(|m| slot[&m.evaluation_id])
                    .collect(),
                g.hypervolume.to_bits(),
            )
        })
        .collect();
    let reference = store
        .study(id)
        .unwrap()
        .reference_point
        .map(|p| p.map(f64::to_bits));
    Results {
        evaluations,
        generations,
        reference,
    }
}

#[test]
fn the_runner_is_the_in_memory_nsga2() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = config(11, 8, 5);
    let (path, id) = new_db(dir.path(), "a.db", &cfg);
    assert_eq!(
        finish(&path, id, 2),
        cfg.total_evaluations(),
        "each evaluation runs exactly once"
    );

    let store = Store::open_read_only(&path).unwrap();
    let study = store.study(id).unwrap();
    assert_eq!(study.state, StudyState::Finished);
    let reps = representatives(&store, &study).unwrap();
    assert_eq!(reps.len(), 10);
    let rows = store.evaluations(id).unwrap();
    assert_eq!(rows.len(), 8 * 6);
    let by_id: BTreeMap<i64, &EvaluationRow> = rows.iter().map(|r| (r.id, r)).collect();

    // The same optimisation in memory, from the library's plain generation loop.
    let problem = |g: &Genome| {
        let o = Synthetic::outcome(&Candidate::from_genome(g, &reps).unwrap());
        match o.objectives {
            Some(f) => Evaluation::feasible(f.to_vec()),
            None => Evaluation::infeasible(o.violation),
        }
    };
    let mut expected: Vec<Vec<(Genome, Evaluation)>> = Vec::new();
    run_with_observer(problem, cfg.space(), cfg.nsga2.clone(), |_, pop| {
        expected.push(
            pop.iter()
                .map(|i| (i.genome.clone(), i.evaluation.clone()))
                .collect(),
        );
    })
    .unwrap();
    let generations = store.generations(id).unwrap();
    assert_eq!(generations.len(), expected.len());
    for (g, want) in generations.iter().zip(&expected) {
        let got: Vec<(String, Option<[f64; 2]>, f64)> = g
            .population
            .iter()
            .map(|m| {
                let r = by_id[&m.evaluation_id];
                (r.genes_json.clone(), r.objectives, r.violation)
            })
            .collect();
        let want: Vec<(String, Option<[f64; 2]>, f64)> = want
            .iter()
            .map(|(genome, e)| {
                (
                    serde_json::to_string(&genome.values).unwrap(),
                    e.is_feasible().then(|| [e.objectives[0], e.objectives[1]]),
                    e.violation,
                )
            })
            .collect();
        assert_eq!(got, want, "generation {} population", g.generation);
    }
}

#[test]
fn thread_count_does_not_change_the_results() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = config(5, 6, 4);
    let (one, id1) = new_db(dir.path(), "one.db", &cfg);
    let (three, id3) = new_db(dir.path(), "three.db", &cfg);
    finish(&one, id1, 1);
    finish(&three, id3, 3);
    let (a, b) = (results(&one, id1), results(&three, id3));
    assert_eq!(a.evaluations.len(), 30);
    assert_eq!(a.generations.len(), 5);
    assert_eq!(a, b);
}

#[test]
fn stops_anywhere_resume_to_the_uninterrupted_results() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = config(7, 6, 4);
    let (reference, rid) = new_db(dir.path(), "reference.db", &cfg);
    finish(&reference, rid, 2);
    let want = results(&reference, rid);

    let (path, id) = new_db(dir.path(), "stopped.db", &cfg);
    let evaluator = Synthetic {
        delay: std::time::Duration::from_millis(20),
        ..Synthetic::new()
    };
    // Each run stops after a few evaluations of its own: by Ctrl-C (the interrupt flag) or by
    // the database flag, as `study stop` from another terminal sets it.
    let mut stops = 0;
    let mut done_before = 0;
    for (after, by_flag) in [(2, false), (4, false), (3, true), (1, false)] {
        let stop_at = done_before + after;
        let interrupt = AtomicBool::new(false);
        let flagger = Store::open(&path).unwrap();
        let flag = &interrupt;
        let mut observer = move |e: &Event| {
            if let Event::Evaluated {
                evaluations_done, ..
            } = e
                && *evaluations_done >= stop_at
            {
                if by_flag {
                    flagger.request_stop(id).unwrap();
                } else {
                    flag.store(true, Ordering::SeqCst);
                }
            }
        };
        let outcome = run_on(&path, id, &evaluator, 2, &interrupt, &mut observer).unwrap();
        assert_eq!(outcome, RunOutcome::Stopped, "stop at {stop_at}");
        stops += 1;
        let store = Store::open_read_only(&path).unwrap();
        assert_eq!(store.study(id).unwrap().state, StudyState::Stopped);
        let done = store.progress(id).unwrap().evaluations;
        // Evaluations already running when the stop comes finish and are kept.
        assert!(
            done >= stop_at && done < cfg.total_evaluations(),
            "stopped at {done}, asked {stop_at}"
        );
        done_before = done;
    }
    assert_eq!(stops, 4);
    let outcome = run_on(
        &path,
        id,
        &evaluator,
        2,
        &AtomicBool::new(false),
        &mut |_| {},
    )
    .unwrap();
    assert_eq!(outcome, RunOutcome::Finished);
    assert_eq!(
        evaluator.calls.load(Ordering::SeqCst),
        cfg.total_evaluations(),
        "no evaluation lost or run twice across four stops"
    );
    assert_eq!(results(&path, id), want);
}

#[test]
fn resume_reruns_only_missing_rows() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = config(3, 6, 3);
    let (path, id) = new_db(dir.path(), "a.db", &cfg);
    finish(&path, id, 2);
    let want = results(&path, id);
    // What a kill in the middle of generation 2 leaves: two of its rows missing, and
    // generations 2 and 3 never closed (generation 3 never started).
    let raw = rusqlite_like_delete(&path, id);
    assert_eq!(raw, 2 + 6);
    let evaluator = Synthetic::new();
    run_on(
        &path,
        id,
        &evaluator,
        2,
        &AtomicBool::new(false),
        &mut |_| {},
    )
    .unwrap();
    assert_eq!(evaluator.calls.load(Ordering::SeqCst), 2 + 6);
    assert_eq!(results(&path, id), want);
}

/// Deletes evaluations (2, 1), (2, 4) and all of generation 3, and generations >= 2; returns
/// the number of evaluation rows deleted.
fn rusqlite_like_delete(path: &Path, id: i64) -> usize {
    let conn = rusqlite::Connection::open(path).unwrap();
    let n = conn
        .execute(
            "DELETE FROM evaluations WHERE study_id = ?1 AND
             ((generation = 2 AND idx IN (1, 4)) OR generation = 3)",
            [id],
        )
        .unwrap();
    conn.execute(
        "DELETE FROM generations WHERE study_id = ?1 AND generation >= 2",
        [id],
    )
    .unwrap();
    conn.execute("UPDATE studies SET state = 'running' WHERE id = ?1", [id])
        .unwrap();
    n
}

#[test]
fn infeasible_evaluations_hypervolume_and_reference_point() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = config(9, 10, 3);
    let (path, id) = new_db(dir.path(), "a.db", &cfg);
    finish(&path, id, 2);
    let store = Store::open_read_only(&path).unwrap();
    let rows = store.evaluations(id).unwrap();
    let infeasible: Vec<&EvaluationRow> = rows.iter().filter(|r| !r.feasible).collect();
    assert!(
        !infeasible.is_empty(),
        "the synthetic problem has an infeasible region"
    );
    for r in &infeasible {
        assert_eq!(
            r.objectives, None,
            "failed evaluations carry no objective values"
        );
        assert!(r.violation > 0.0);
        assert!(r.diagnostics_json.contains("w_l too high"));
    }
    // Reference: 1.1 × the worst feasible objectives of the initial population.
    let gen0: Vec<[f64; 2]> = rows
        .iter()
        .filter(|r| r.generation == 0)
        .filter_map(|r| r.objectives)
        .collect();
    let worst = |k: usize| gen0.iter().map(|o| o[k]).fold(f64::NEG_INFINITY, f64::max);
    let reference = store.study(id).unwrap().reference_point.unwrap();
    assert_eq!(reference, [worst(0) * 1.1, worst(1) * 1.1]);
    // Each generation's hypervolume is that of its population's feasible non-dominated members.
    let by_id: BTreeMap<i64, &EvaluationRow> = rows.iter().map(|r| (r.id, r)).collect();
    for g in store.generations(id).unwrap() {
        assert_eq!(g.population.len(), 10);
        let points: Vec<Vec<f64>> = g
            .population
            .iter()
            .filter_map(|m| by_id[&m.evaluation_id].objectives.map(|o| o.to_vec()))
            .collect();
        let front: Vec<Vec<f64>> = non_dominated(&points)
            .into_iter()
            .map(|i| points[i].clone())
            .collect();
        assert_eq!(g.front_size, front.len());
        let hv = hypervolume_2d(&front, reference).unwrap();
        assert_eq!(g.hypervolume, hv, "generation {}", g.generation);
        assert!(hv > 0.0);
    }
    // Every population is a subset of all evaluations, so the study's front bounds them all.
    let all: Vec<Vec<f64>> = rows
        .iter()
        .filter_map(|r| r.objectives.map(|o| o.to_vec()))
        .collect();
    let all_front: Vec<Vec<f64>> = non_dominated(&all)
        .into_iter()
        .map(|i| all[i].clone())
        .collect();
    let all_hv = hypervolume_2d(&all_front, reference).unwrap();
    for g in store.generations(id).unwrap() {
        assert!(g.hypervolume <= all_hv);
    }
    assert_eq!(study_config(&store.study(id).unwrap()).unwrap(), cfg);
}

#[test]
fn tampered_rows_are_detected_and_the_study_marked_failed() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = config(2, 4, 1);
    let (path, id) = new_db(dir.path(), "a.db", &cfg);
    finish(&path, id, 1);
    let conn = rusqlite::Connection::open(&path).unwrap();
    conn.execute(
        "UPDATE evaluations SET genes_json = '[]' WHERE study_id = ?1 AND generation = 1 AND idx = 0",
        [id],
    )
    .unwrap();
    conn.execute("UPDATE studies SET state = 'stopped' WHERE id = ?1", [id])
        .unwrap();
    drop(conn);
    let err = run_on(
        &path,
        id,
        &Synthetic::new(),
        1,
        &AtomicBool::new(false),
        &mut |_| {},
    )
    .unwrap_err();
    assert!(matches!(err, StudyError::Inconsistent { .. }), "{err:?}");
    assert!(err.to_string().contains("index 0"), "{err}");
    let store = Store::open_read_only(&path).unwrap();
    let study = store.study(id).unwrap();
    assert_eq!(study.state, StudyState::Failed);
    assert!(study.error.unwrap().contains("genes"));
}

struct Panicking;

impl Evaluator for Panicking {
    fn evaluate(&self, c: &Candidate) -> Evaluated {
        if c.cluster % 2 == 1 {
            panic!("synthetic bug in cluster {}", c.cluster);
        }
        Synthetic::outcome(c).into()
    }
}

#[test]
fn a_panicking_evaluation_fails_the_study_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = config(4, 10, 1);
    let (path, id) = new_db(dir.path(), "a.db", &cfg);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let err = pool
        .install(|| {
            let mut store = Store::open(&path).unwrap();
            let lock = RunnerLock::acquire(&path).unwrap();
            run_study(
                &mut store,
                &lock,
                id,
                &Panicking,
                &AtomicBool::new(false),
                &mut |_| {},
            )
        })
        .unwrap_err();
    assert!(matches!(err, StudyError::Panicked { .. }), "{err:?}");
    assert!(err.to_string().contains("synthetic bug"), "{err}");
    let store = Store::open_read_only(&path).unwrap();
    assert_eq!(store.study(id).unwrap().state, StudyState::Failed);
    // What finished before the panic is kept (and is all feasible or cleanly infeasible).
    for r in store.evaluations(id).unwrap() {
        assert_eq!(r.cluster % 2, 0);
    }
}

#[test]
fn a_finished_study_is_not_rerun_and_the_lock_must_match() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = config(6, 4, 1);
    let (path, id) = new_db(dir.path(), "a.db", &cfg);
    finish(&path, id, 1);
    assert_eq!(finish(&path, id, 1), 0);
    let (other, _) = new_db(dir.path(), "b.db", &cfg);
    let mut store = Store::open(&path).unwrap();
    let wrong = RunnerLock::acquire(&other).unwrap();
    let err = run_study(
        &mut store,
        &wrong,
        id,
        &Synthetic::new(),
        &AtomicBool::new(false),
        &mut |_| {},
    )
    .unwrap_err();
    assert!(err.to_string().contains("runner lock"), "{err}");
}

/// The persistence interface held in memory: what the runner needs from a database and
/// nothing of SQLite. Slurm task records are not kept (the local executor never asks).
#[derive(Default)]
struct MemoryStore(Mutex<Memory>);

#[derive(Default)]
struct Memory {
    studies: Vec<StudyRow>,
    clusterings: Vec<ClusteringRow>,
    evaluations: Vec<EvaluationRow>,
    generations: Vec<GenerationRow>,
    logs: BTreeMap<i64, (String, Vec<u8>)>,
    executors: BTreeMap<i64, ExecutorRow>,
}

#[derive(Debug)]
struct MemoryError(String);

impl std::fmt::Display for MemoryError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for MemoryError {}

fn missing(what: String) -> PersistError {
    PersistError::new(MemoryError(what))
}

/// A fixed clock: the runner never reads the timestamps.
const NOW: &str = "2026-01-01T00:00:00.000Z";

impl MemoryStore {
    fn with<T>(&self, f: impl FnOnce(&mut Memory) -> PersistResult<T>) -> PersistResult<T> {
        f(&mut self.0.lock().unwrap())
    }

    fn with_study<T>(&self, id: i64, f: impl FnOnce(&mut StudyRow) -> T) -> PersistResult<T> {
        self.with(|m| {
            m.studies
                .iter_mut()
                .find(|s| s.id == id)
                .map(f)
                .ok_or_else(|| missing(format!("no study {id}")))
        })
    }
}

impl StudyRecords for MemoryStore {
    fn create_study(
        &mut self,
        design_set: &NewDesignSet,
        clustering: &NewClustering,
        study: &NewStudy,
    ) -> PersistResult<i64> {
        self.with(|m| {
            let clustering_id = m.clusterings.len() as i64 + 1;
            m.clusterings.push(ClusteringRow {
                id: clustering_id,
                design_set_id: clustering_id,
                design_settings_json: design_set.settings_json.clone(),
                design_count: design_set.design_count,
                design_hash: design_set.content_hash.clone(),
                settings_json: clustering.settings_json.clone(),
                cluster_count: clustering.cluster_count,
                content_hash: clustering.content_hash.clone(),
                representatives_json: clustering.representatives_json.clone(),
            });
            let id = m.studies.len() as i64 + 1;
            m.studies.push(StudyRow {
                id,
                name: study.name.clone(),
                preset: study.preset.clone(),
                config_json: study.config_json.clone(),
                seed: study.seed,
                state: StudyState::Queued,
                stop_requested: false,
                clustering_id,
                population_size: study.population_size,
                generations: study.generations,
                robot_json: Some(study.robot_json.clone()),
                reference_point: None,
                runner_pid: None,
                error: None,
                created_at: NOW.into(),
                updated_at: NOW.into(),
                finish_reason: None,
                note: String::new(),
            });
            Ok(id)
        })
    }
    fn study(&self, id: i64) -> PersistResult<StudyRow> {
        self.with_study(id, |s| s.clone())
    }
    fn mark_running(&self, id: i64, pid: u32) -> PersistResult<()> {
        self.with_study(id, |s| {
            s.state = StudyState::Running;
            s.stop_requested = false;
            s.error = None;
            s.finish_reason = None;
            s.runner_pid = Some(pid);
        })
    }
    fn set_state(&self, id: i64, state: StudyState, error: Option<&str>) -> PersistResult<()> {
        self.with_study(id, |s| {
            s.state = state;
            s.error = error.map(String::from);
        })
    }
    fn set_finish_reason(&self, id: i64, reason: &str) -> PersistResult<()> {
        self.with_study(id, |s| s.finish_reason = Some(reason.into()))
    }
    fn stop_requested(&self, id: i64) -> PersistResult<bool> {
        self.with_study(id, |s| s.stop_requested)
    }
    fn fix_reference_point(&self, id: i64, point: [f64; 2]) -> PersistResult<[f64; 2]> {
        self.with_study(id, |s| *s.reference_point.get_or_insert(point))
    }
    fn progress(&self, id: i64) -> PersistResult<StudyProgress> {
        self.with(|m| {
            let generations: Vec<&GenerationRow> =
                m.generations.iter().filter(|g| g.study_id == id).collect();
            Ok(StudyProgress {
                evaluations: m.evaluations.iter().filter(|e| e.study_id == id).count(),
                generations_closed: generations.len(),
                hypervolume: generations.last().map(|g| g.hypervolume),
            })
        })
    }
    fn clustering(&self, id: i64) -> PersistResult<ClusteringRow> {
        self.with(|m| {
            m.clusterings
                .iter()
                .find(|c| c.id == id)
                .cloned()
                .ok_or_else(|| missing(format!("no clustering {id}")))
        })
    }
}

impl EvaluationRecords for MemoryStore {
    fn insert_evaluation(&mut self, e: &NewEvaluation) -> PersistResult<i64> {
        e.check().map_err(|reason| missing(reason))?;
        self.with(|m| {
            if m.evaluations
                .iter()
                .any(|r| (r.study_id, r.generation, r.index) == (e.study_id, e.generation, e.index))
            {
                return Err(missing(format!("duplicate {} {}", e.generation, e.index)));
            }
            let id = m.evaluations.len() as i64 + 1;
            m.evaluations.push(EvaluationRow {
                id,
                study_id: e.study_id,
                generation: e.generation,
                index: e.index,
                genes_json: e.genes_json.clone(),
                design_id: e.design_id,
                cluster: e.cluster,
                weights: e.weights,
                objectives: e.objectives,
                feasible: e.objectives.is_some(),
                violation: e.violation,
                diagnostics_json: e.diagnostics_json.clone(),
                wall_s: e.wall_s,
                finished_at: NOW.into(),
                pruned: e.pruned,
                scenarios: e.scenarios.clone(),
            });
            Ok(id)
        })
    }
    fn evaluations(&self, study: i64) -> PersistResult<Vec<EvaluationRow>> {
        self.with(|m| {
            let mut rows: Vec<EvaluationRow> = m
                .evaluations
                .iter()
                .filter(|e| e.study_id == study)
                .cloned()
                .collect();
            rows.sort_by_key(|r| (r.generation, r.index));
            Ok(rows)
        })
    }
    fn generation_evaluations(
        &self,
        study: i64,
        generation: u64,
    ) -> PersistResult<Vec<EvaluationRow>> {
        let mut rows = self.evaluations(study)?;
        rows.retain(|r| r.generation == generation);
        Ok(rows)
    }
    fn evaluation(&self, id: i64) -> PersistResult<EvaluationRow> {
        self.with(|m| {
            m.evaluations
                .iter()
                .find(|e| e.id == id)
                .cloned()
                .ok_or_else(|| missing(format!("no evaluation {id}")))
        })
    }
    fn close_generation(&self, g: &NewGeneration) -> PersistResult<bool> {
        self.with(|m| {
            if m.generations
                .iter()
                .any(|r| (r.study_id, r.generation) == (g.study_id, g.generation))
            {
                return Ok(false);
            }
            m.generations.push(GenerationRow {
                study_id: g.study_id,
                generation: g.generation,
                population: g.population.clone(),
                rng: g.rng.clone(),
                hypervolume: g.hypervolume,
                front_size: g.front_size,
                closed_at: NOW.into(),
            });
            m.generations.sort_by_key(|r| (r.study_id, r.generation));
            Ok(true)
        })
    }
    fn generations(&self, study: i64) -> PersistResult<Vec<GenerationRow>> {
        self.with(|m| {
            Ok(m.generations
                .iter()
                .filter(|g| g.study_id == study)
                .cloned()
                .collect())
        })
    }
    fn put_flight_log(&self, evaluation: i64, format: &str, data: &[u8]) -> PersistResult<()> {
        self.with(|m| {
            m.logs.insert(evaluation, (format.into(), data.to_vec()));
            Ok(())
        })
    }
    fn flight_log(&self, evaluation: i64) -> PersistResult<Option<(String, Vec<u8>)>> {
        self.with(|m| Ok(m.logs.get(&evaluation).cloned()))
    }
}

impl ExecutorRecords for MemoryStore {
    fn set_executor(&self, study: i64, executor: &ExecutorRow) -> PersistResult<()> {
        self.with(|m| {
            m.executors.insert(study, executor.clone());
            Ok(())
        })
    }
    fn executor(&self, study: i64) -> PersistResult<Option<ExecutorRow>> {
        self.with(|m| Ok(m.executors.get(&study).cloned()))
    }
    fn define_slurm_tasks(&mut self, _: i64, _: u64, _: &[(u32, Vec<usize>)]) -> PersistResult<()> {
        Err(missing("no Slurm tasks in memory".into()))
    }
    fn record_slurm_submission(&mut self, _: i64, _: u64, _: &[u32], _: &str) -> PersistResult<()> {
        Err(missing("no Slurm tasks in memory".into()))
    }
    fn update_slurm_task(
        &self,
        _: i64,
        _: u64,
        _: u32,
        _: SlurmTaskState,
        _: Option<&str>,
        _: bool,
    ) -> PersistResult<()> {
        Err(missing("no Slurm tasks in memory".into()))
    }
    fn slurm_tasks(&self, _: i64, _: Option<u64>) -> PersistResult<Vec<SlurmTaskRow>> {
        Ok(Vec::new())
    }
}

/// Keeps no stress results (the trait's defaults).
impl StressRecords for MemoryStore {}

impl StudyStore for MemoryStore {
    fn location(&self) -> &Path {
        Path::new(":memory:")
    }
}

/// The memory store's lease: it is the only runner by construction.
struct MemoryLease;

impl RunnerLease for MemoryLease {
    fn covers(&self, location: &Path) -> bool {
        location == Path::new(":memory:")
    }
    fn describe(&self) -> String {
        "the in-memory lease".into()
    }
}

#[test]
fn the_runner_needs_only_the_persistence_interface() {
    let cfg = config(9, 6, 3);
    let mut memory = MemoryStore::default();
    let id = create_study(&mut memory, &cfg, &jc_design::Workbench::builtin()).unwrap();
    let evaluator = Synthetic::new();
    let outcome = run_study(
        &mut memory,
        &MemoryLease,
        id,
        &evaluator,
        &AtomicBool::new(false),
        &mut |_| {},
    )
    .unwrap();
    assert_eq!(outcome, RunOutcome::Finished);
    assert_eq!(memory.study(id).unwrap().state, StudyState::Finished);
    // A lease of another database is refused before anything runs.
    let dir = tempfile::tempdir().unwrap();
    let other = RunnerLock::acquire(&dir.path().join("other.db")).unwrap();
    let err = run_study(
        &mut memory,
        &other,
        id,
        &evaluator,
        &AtomicBool::new(false),
        &mut |_| {},
    )
    .unwrap_err();
    assert!(
        err.to_string()
            .contains("is not the one of database :memory:"),
        "{err}"
    );

    // The same study on SQLite: every stored value identical, bit for bit.
    let (path, sqlite_id) = new_db(dir.path(), "a.db", &cfg);
    finish(&path, sqlite_id, 2);
    let want = results(&path, sqlite_id);
    assert_eq!(want.evaluations.len(), cfg.total_evaluations());
    assert_eq!(results_in(&memory, id), want);
}
