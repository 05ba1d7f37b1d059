//! Stress results (version 9): stored with their key and read back exactly, a second result
//! under the same key kept out, the key telling draws, α and jet networks apart, malformed
//! records refused before anything is written, rows going with their study, and a version 8
//! database migrating to them.

use jc_store::{
    NewClustering, NewDesignSet, NewEvaluation, NewStressResult, NewStudy, SCHEMA_VERSION, Store,
    StoreError, StressKey,
};
use rusqlite::Connection;

fn study(store: &mut Store, name: &str) -> i64 {
    let design_set = NewDesignSet {
        settings_json: r#"{"count":50,"seed":1}"#.into(),
        design_count: 50,
        content_hash: "ab".repeat(32),
    };
    let clustering = NewClustering {
        settings_json: r#"{"k":3,"seed":1}"#.into(),
        cluster_count: 3,
        content_hash: "cd".repeat(32),
        representatives_json: "[]".into(),
    };
    let study = NewStudy {
        name: name.into(),
        preset: "paper-50".into(),
        config_json: "{}".into(),
        seed: 1,
        population_size: 4,
        generations: 1,
        robot_json: "{}".into(),
    };
    store
        .create_study(&design_set, &clustering, &study)
        .unwrap()
}

fn evaluation(store: &mut Store, study: i64, index: usize) -> i64 {
    store
        .insert_evaluation(&NewEvaluation {
            study_id: study,
            generation: 0,
            index,
            genes_json: "[]".into(),
            design_id: 17,
            cluster: 0,
            weights: [1.0; 8],
            objectives: Some([0.01, 600.0]),
            violation: 0.0,
            diagnostics_json: "{}".into(),
            wall_s: 1.0,
            pruned: None,
            scenarios: Vec::new(),
        })
        .unwrap()
}

/// A result of `evaluation` on 4 scenarios, seed above i64::MAX, α with a long decimal form.
fn result(study: i64, evaluation: i64) -> NewStressResult {
    NewStressResult {
        key: StressKey {
            study_id: study,
            evaluation_id: evaluation,
            set_sha256: "ef".repeat(32),
            scenario_count: 4,
            scenario_seed: u64::MAX - 1,
            alpha: 0.1 + 0.2,
            jet_flown: "lab-nn".into(),
            jet_network_sha256: Some("12".repeat(32)),
        },
        set_name: "lab".into(),
        set_toml: "name = \"lab\"\n# a comment the hash ignores\n".into(),
        jet_asked: "lab-nn".into(),
        jet_network_path: Some("/nets/model_7.pth".into()),
        jet_note: None,
        result_json: r#"{"statistics":{"failure_probability":0.25},"scenarios":[]}"#.into(),
    }
}

fn open() -> (tempfile::TempDir, std::path::PathBuf, Store) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("studies.db");
    let store = Store::open(&path).unwrap();
    (dir, path, store)
}

fn count(path: &std::path::Path) -> i64 {
    Connection::open(path)
        .unwrap()
        .query_row("SELECT count(*) FROM stress_results", [], |r| r.get(0))
        .unwrap()
}

#[test]
fn a_stress_result_round_trips_under_its_key_and_the_first_one_is_kept() {
    let (_dir, path, mut store) = open();
    let s = study(&mut store, "a");
    let e = evaluation(&mut store, s, 0);
    let first = result(s, e);
    let (id, written) = store.insert_stress_result(&first).unwrap();
    assert!(written);
    let row = store.stress_result(&first.key).unwrap().expect("stored");
    assert_eq!((row.id, &row.stored), (id, &first));
    assert_eq!(row.stored.key.alpha.to_bits(), (0.1f64 + 0.2).to_bits());
    assert!(row.created_at.ends_with('Z'), "{}", row.created_at);
    // The same key again: not written, the first row answers.
    let again = NewStressResult {
        result_json: r#"{"other":1}"#.into(),
        ..first.clone()
    };
    assert_eq!(store.insert_stress_result(&again).unwrap(), (id, false));
    assert_eq!(
        store.stress_result(&first.key).unwrap().unwrap().stored,
        first
    );
    assert_eq!(count(&path), 1);

    // Each part of the key tells results apart; a key that differs anywhere finds nothing.
    let variants: Vec<StressKey> = vec![
        StressKey {
            scenario_count: 5,
            ..first.key.clone()
        },
        StressKey {
            scenario_seed: 2,
            ..first.key.clone()
        },
        StressKey {
            alpha: 0.2,
            ..first.key.clone()
        },
        StressKey {
            set_sha256: "00".repeat(32),
            ..first.key.clone()
        },
        StressKey {
            jet_network_sha256: Some("34".repeat(32)),
            ..first.key.clone()
        },
    ];
    for key in &variants {
        assert!(store.stress_result(key).unwrap().is_none(), "{key:?}");
    }
    let polynomial = NewStressResult {
        key: StressKey {
            jet_flown: "polynomial".into(),
            jet_network_sha256: None,
            ..first.key.clone()
        },
        jet_network_path: None,
        jet_note: Some("no network was given".into()),
        ..first.clone()
    };
    for r in [polynomial.clone(), polynomial] {
        // No network is one key too: the second is kept out like any other repeat.
        store.insert_stress_result(&r).unwrap();
    }
    for key in &variants[..2] {
        let r = NewStressResult {
            key: key.clone(),
            ..first.clone()
        };
        assert!(store.insert_stress_result(&r).unwrap().1);
    }
    let all = store.stress_results(s, e).unwrap();
    assert_eq!(all.len(), 4, "first, polynomial, count 5, seed 2");
    assert_eq!(all[0].id, id, "oldest first");
    assert_eq!(all[1].stored.jet_network_path, None);
    assert!(store.stress_results(s, e + 1).unwrap().is_empty());
    // A key naming another study finds nothing.
    let elsewhere = StressKey {
        study_id: s + 1,
        ..first.key.clone()
    };
    assert!(store.stress_result(&elsewhere).unwrap().is_none());
}

#[test]
fn malformed_stress_results_are_refused_and_rows_go_with_their_study() {
    let (_dir, path, mut store) = open();
    let a = study(&mut store, "a");
    let b = study(&mut store, "b");
    let ea = evaluation(&mut store, a, 0);
    let good = result(a, ea);
    let with_key = |f: &dyn Fn(&mut StressKey)| {
        let mut r = good.clone();
        f(&mut r.key);
        r
    };
    let cases: Vec<(NewStressResult, &str)> = vec![
        (with_key(&|k| k.study_id = b), "belongs to study"),
        (with_key(&|k| k.scenario_count = 0), "scenario count 0"),
        (with_key(&|k| k.alpha = 0.0), "alpha 0 must be in (0, 1]"),
        (with_key(&|k| k.alpha = f64::NAN), "alpha NaN"),
        (with_key(&|k| k.jet_network_sha256 = None), "both its path"),
        (
            NewStressResult {
                result_json: "[1, 2]".into(),
                ..good.clone()
            },
            "not a JSON object",
        ),
    ];
    for (r, says) in cases {
        match store.insert_stress_result(&r) {
            Err(e @ StoreError::Invalid { .. }) => {
                assert!(e.to_string().contains(says), "{e} (wanted '{says}')")
            }
            other => panic!("{r:?}: {other:?}"),
        }
    }
    let unknown = with_key(&|k| k.evaluation_id = 999);
    assert!(matches!(
        store.insert_stress_result(&unknown),
        Err(StoreError::UnknownEvaluation { id: 999, .. })
    ));
    assert_eq!(count(&path), 0, "nothing was written");
    store.insert_stress_result(&good).unwrap();
    store.delete_study(a).unwrap();
    assert_eq!(count(&path), 0, "deleted with its study");
}

#[test]
fn a_version_8_database_migrates_to_stress_results_keeping_its_evaluations() {
    let (_dir, path, mut store) = open();
    let s = study(&mut store, "a");
    let e = evaluation(&mut store, s, 0);
    drop(store);
    {
        // Back to the version 8 shape: no stress results (9).
        let raw = Connection::open(&path).unwrap();
        raw.execute_batch(
            "DROP TABLE stress_results;
             UPDATE schema_version SET version = 8;",
        )
        .unwrap();
    }
    assert!(matches!(
        Store::open_read_only(&path),
        Err(StoreError::NotADatabase { .. })
    ));
    let store = Store::open(&path).unwrap();
    assert_eq!((store.schema_version().unwrap(), SCHEMA_VERSION), (9, 9));
    assert_eq!(store.evaluation(e).unwrap().study_id, s);
    assert!(store.stress_results(s, e).unwrap().is_empty());
    store.insert_stress_result(&result(s, e)).unwrap();
    assert_eq!(store.stress_results(s, e).unwrap().len(), 1);
}
