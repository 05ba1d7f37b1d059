//! Exact pruning of robust evaluations (`docs/optimization.md`, "Exact pruning of robust
//! evaluations"): a robust study with pruning selects the same survivors and front as without,
//! every pruned evaluation flown in full is beaten by every parent, and its rows are the same
//! whatever the thread count and stops. Real flights of 3 `lab` scenarios on the `short` track.

use std::collections::BTreeMap;
use std::path::Path;

use jc_design::Workbench;
use jc_store::{EvaluationRow, Store};
use jc_study::robust::{SetSource, request};
use jc_study::{FlightEvaluator, Overrides, Preset, StudyConfig};

use crate::study_pruning::{assert_same_selection, new_study, run};

fn config(statistic: &str, seed: u64, pruning: bool) -> StudyConfig {
    let robust = request(
        Some("lab"),
        Some(3),
        Some(1),
        Some(statistic),
        None,
        SetSource::BuiltinOrFile,
    )
    .unwrap();
    StudyConfig::from_preset(
        Preset::Paper50,
        &Overrides {
            k: Some(10),
            population: Some(4),
            generations: Some(GENERATIONS),
            design_count: Some(200),
            track: Some("short".into()),
            seed: Some(seed),
            mpc_period_s: Some(0.01),
            pruning: Some(pruning),
            robust,
            ..Overrides::default()
        },
    )
    .unwrap()
}

const GENERATIONS: usize = 4;

/// Everything stored of an evaluation but its wall time and date, floats as bits.
fn comparable(rows: &[EvaluationRow]) -> Vec<String> {
    rows.iter()
        .map(|r| {
            let mut r = r.clone();
            r.id = 0;
            r.wall_s = 0.0;
            r.finished_at.clear();
            // Debug of f64 prints the shortest string that round-trips: equal strings are
            // equal bits.
            format!("{r:?}")
        })
        .collect()
}

fn rows(path: &Path, id: i64) -> Vec<EvaluationRow> {
    Store::open_read_only(path)
        .unwrap()
        .evaluations(id)
        .unwrap()
}

/// The objectives of generation `g`'s survivors (the parents of generation g + 1's offspring).
fn parents(
    path: &Path,
    id: i64,
    by_id: &BTreeMap<i64, &EvaluationRow>,
) -> Vec<Vec<Option<[f64; 2]>>> {
    Store::open_read_only(path)
        .unwrap()
        .generations(id)
        .unwrap()
        .iter()
        .map(|g| {
            g.population
                .iter()
                .map(|m| by_id[&m.evaluation_id].objectives)
                .collect()
        })
        .collect()
}

#[test]
fn robust_studies_select_the_same_with_pruning_whatever_the_threads_and_stops() {
    let dir = tempfile::tempdir().unwrap();
    let mut pruned_total = 0;
    // Seed 2 prunes one offspring of generation 4 in scenario 1 (of 20 evaluations).
    for (statistic, seed) in [("worst", 2)] {
        let full_cfg = config(statistic, seed, false);
        let evaluator = FlightEvaluator::new(&full_cfg, &Workbench::builtin()).unwrap();
        let (full_db, full_id) = new_study(dir.path(), &format!("{statistic}-full.db"), &full_cfg);
        run(&full_db, full_id, &evaluator, 2, None);
        let cfg = config(statistic, seed, true);
        let (db, id) = new_study(dir.path(), &format!("{statistic}-pruned.db"), &cfg);
        run(&db, id, &evaluator, 2, None);
        // (a) The same survivors, hypervolumes and front; every row not pruned bit for bit
        // the unpruned study's (assert_same_selection), its scenarios too.
        let n = assert_same_selection((&db, id), (&full_db, full_id));
        let pruned_rows = rows(&db, id);
        let full_rows = rows(&full_db, full_id);
        for (p, f) in pruned_rows.iter().zip(&full_rows) {
            match &p.pruned {
                None => assert_eq!(p.scenarios, f.scenarios),
                Some(b) => {
                    // The scenarios done before the stop are the unpruned ones; the one in
                    // flight (if any) is the last, stored as pruned.
                    let k = p.scenarios.len();
                    assert!(k >= 1 && k <= 3, "{k} scenarios");
                    assert_eq!(p.scenarios[..k - 1], f.scenarios[..k - 1]);
                    let last = &p.scenarios[k - 1];
                    let reason = p.diagnostics_json.clone();
                    assert!(reason.contains("is dominated by every parent"), "{reason}");
                    if last
                        .failure_reason
                        .as_deref()
                        .is_some_and(|r| r.starts_with("pruned"))
                    {
                        assert!(!last.feasible && last.violation > 0.0);
                    } else {
                        assert_eq!(*last, f.scenarios[k - 1]);
                    }
                    assert!(b.flown_s > 0.0 && b.flown_s < 3.0 * cfg.track.end_time_s());
                }
            }
        }
        // (b) Each pruned evaluation flown without pruning (the unpruned study's row of the same
        // genome: evaluations are deterministic) is infeasible or strictly dominated by every
        // one of the μ = 4 parents it was bred from.
        let by_id: BTreeMap<i64, &EvaluationRow> = pruned_rows.iter().map(|r| (r.id, r)).collect();
        let parents = parents(&db, id, &by_id);
        for (p, f) in pruned_rows.iter().zip(&full_rows) {
            if p.pruned.is_none() {
                continue;
            }
            assert_eq!(p.genes_json, f.genes_json);
            let Some(o) = f.objectives else { continue };
            let of = &parents[p.generation as usize - 1];
            let dominating = of
                .iter()
                .flatten()
                .filter(|d| d[0] <= o[0] && d[1] <= o[1] && (d[0] < o[0] || d[1] < o[1]))
                .count();
            assert!(dominating >= 4, "{o:?} dominated by {dominating} of {of:?}");
        }
        // (c) 1 thread gives the same rows as 2, pruned ones included, (d) in a run interrupted
        // (after 3, then 3 more, … stored evaluations) and resumed: one run for both, to keep
        // the test short.
        let want = comparable(&pruned_rows);
        for (threads, stop_after) in [(1, Some(3))] {
            let name = format!("{statistic}-pruned-{threads}-{stop_after:?}.db");
            let (other, other_id) = new_study(dir.path(), &name, &cfg);
            run(&other, other_id, &evaluator, threads, stop_after);
            assert_eq!(comparable(&rows(&other, other_id)), want, "{name}");
        }
        eprintln!(
            "{statistic} seed {seed}: {n} of {} pruned",
            pruned_rows.len()
        );
        pruned_total += n;
    }
    assert!(
        pruned_total > 0,
        "nothing was pruned: the test proves nothing"
    );
}
