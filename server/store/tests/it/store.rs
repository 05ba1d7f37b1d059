//! The study database: schema checks, migrations, records round-trip exactly, constraints,
//! WAL concurrency, the runner lock.

use std::path::Path;
use std::time::{Duration, Instant};

use jc_store::{
    LockHolder, NewClustering, NewDesignSet, NewEvaluation, NewGeneration, NewStudy,
    PopulationMember, RunnerLock, SCHEMA_VERSION, Store, StoreError, StoreOptions, StudyState,
};
use rusqlite::Connection;

fn design_set() -> NewDesignSet {
    NewDesignSet {
        settings_json: r#"{"count":200,"seed":1}"#.into(),
        design_count: 200,
        content_hash: "ab".repeat(32),
    }
}

fn clustering() -> NewClustering {
    NewClustering {
        settings_json: r#"{"k":10,"seed":1}"#.into(),
        cluster_count: 10,
        content_hash: "cd".repeat(32),
        representatives_json: "[]".into(),
    }
}

fn new_study(name: &str) -> NewStudy {
    NewStudy {
        name: name.into(),
        preset: "paper-50".into(),
        config_json: r#"{"x":1}"#.into(),
        // Above i64::MAX: exercises the signed bit-cast round trip.
        seed: u64::MAX - 7,
        population_size: 4,
        generations: 2,
        robot_json: r#"{"robot":1}"#.into(),
    }
}

fn feasible(study: i64, generation: u64, index: usize) -> NewEvaluation {
    NewEvaluation {
        study_id: study,
        generation,
        index,
        genes_json: r#"[{"Category":3},{"Real":0.1}]"#.into(),
        design_id: 17,
        cluster: 3,
        // Values whose decimal forms are long: the round trip must be bit-exact.
        weights: [
            0.1 + 0.2,
            1.0 / 3.0,
            10f64.powf(0.7),
            1.0,
            2.0,
            3.0,
            4.0,
            5e-300,
        ],
        objectives: Some([std::f64::consts::PI * 1e-3, 2326.000000000001]),
        violation: 0.0,
        diagnostics_json: r#"{"qp_failures":0}"#.into(),
        wall_s: 1.25,
        pruned: None,
        scenarios: Vec::new(),
    }
}

fn infeasible(study: i64, generation: u64, index: usize) -> NewEvaluation {
    NewEvaluation {
        objectives: None,
        violation: 0.75,
        ..feasible(study, generation, index)
    }
}

fn fresh() -> (tempfile::TempDir, std::path::PathBuf, Store, i64) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("sub/dir/studies.db");
    let mut store = Store::open(&path).unwrap();
    let id = store
        .create_study(&design_set(), &clustering(), &new_study("a"))
        .unwrap();
    (dir, path, store, id)
}

fn bytes(path: &Path) -> Vec<u8> {
    std::fs::read(path).unwrap()
}

#[test]
fn new_database_is_migrated_to_wal_and_reopens_unchanged() {
    let (_dir, path, store, id) = fresh();
    assert_eq!(store.schema_version().unwrap(), SCHEMA_VERSION);
    drop(store);
    let raw = Connection::open(&path).unwrap();
    let mode: String = raw
        .query_row("PRAGMA journal_mode", [], |r| r.get(0))
        .unwrap();
    assert_eq!(mode, "wal");
    let versions: i64 = raw
        .query_row("SELECT count(*) FROM schema_version", [], |r| r.get(0))
        .unwrap();
    assert_eq!(versions, 1, "exactly one version row");
    drop(raw);
    let store = Store::open(&path).unwrap();
    let study = store.study(id).unwrap();
    assert_eq!(study.name, "a");
    assert_eq!(study.seed, u64::MAX - 7);
    assert_eq!(study.state, StudyState::Queued);
    assert_eq!(study.total_evaluations(), 12);
    assert_eq!(study.robot_json.as_deref(), Some(r#"{"robot":1}"#));
    assert_eq!(store.studies().unwrap().len(), 1);
}

#[test]
fn a_version_2_database_migrates_its_studies_as_built_in_ones() {
    let (_dir, path, store, id) = fresh();
    drop(store);
    {
        // Back to the version 2 shape: no robot column (version 3), no pruning columns (4), no
        // steady-state submissions (5), no finish reason or note (6), no
        // campaigns (7), no scenario outcomes (8), no stress results (9).
        let raw = Connection::open(&path).unwrap();
        raw.execute_batch(
            "DROP TABLE stress_results;
             DROP TABLE evaluation_scenarios;
             DROP TABLE campaign_studies;
             DROP TABLE campaigns;
             ALTER TABLE studies DROP COLUMN finish_reason;
             ALTER TABLE studies DROP COLUMN note;
             ALTER TABLE studies DROP COLUMN robot_json;
             ALTER TABLE evaluations DROP COLUMN pruned_mse_total_m2;
             ALTER TABLE evaluations DROP COLUMN pruned_energy_j;
             ALTER TABLE evaluations DROP COLUMN pruned_flown_s;
             DROP TABLE steady_submissions;
             UPDATE schema_version SET version = 2;",
        )
        .unwrap();
    }
    let store = Store::open(&path).unwrap();
    assert_eq!(store.schema_version().unwrap(), SCHEMA_VERSION);
    let study = store.study(id).unwrap();
    assert_eq!(study.robot_json, None, "NULL: the built-in robot");
    assert_eq!(study.name, "a");
}

#[test]
fn a_version_5_database_migrates_to_6_keeping_its_rows() {
    let (_dir, path, mut store, id) = fresh();
    let eid = store.insert_evaluation(&feasible(id, 0, 0)).unwrap();
    store.insert_evaluation(&infeasible(id, 0, 1)).unwrap();
    let generation = NewGeneration {
        study_id: id,
        generation: 0,
        population: vec![PopulationMember {
            evaluation_id: eid,
            genes: serde_json::json!([{"Category": 3}, {"Real": 0.1}]),
        }],
        rng: serde_json::json!({"seed": 5}),
        hypervolume: 0.1 + 0.2,
        front_size: 1,
    };
    assert!(store.close_generation(&generation).unwrap());
    store.fix_reference_point(id, [0.5, 1e3 / 3.0]).unwrap();
    store.set_state(id, StudyState::Stopped, None).unwrap();
    let before = (
        store.study(id).unwrap(),
        store.evaluations(id).unwrap(),
        store.generations(id).unwrap(),
    );
    drop(store);
    {
        // Back to the version 5 shape: no finish reason, no note (version 6), no campaigns (7),
        // no scenario outcomes (8), no stress results (9).
        let raw = Connection::open(&path).unwrap();
        raw.execute_batch(
            "DROP TABLE stress_results;
             DROP TABLE evaluation_scenarios;
             DROP TABLE campaign_studies;
             DROP TABLE campaigns;
             ALTER TABLE studies DROP COLUMN finish_reason;
             ALTER TABLE studies DROP COLUMN note;
             UPDATE schema_version SET version = 5;",
        )
        .unwrap();
    }
    assert!(matches!(
        Store::open_read_only(&path),
        Err(StoreError::NotADatabase { .. })
    ));
    let store = Store::open(&path).unwrap();
    assert_eq!(store.schema_version().unwrap(), SCHEMA_VERSION);
    assert!(SCHEMA_VERSION >= 6);
    let study = store.study(id).unwrap();
    assert_eq!(study.finish_reason, None);
    assert_eq!(study.note, "");
    // Every other field, and every evaluation and generation, exactly as before.
    assert_eq!(study, before.0);
    assert_eq!(store.evaluations(id).unwrap(), before.1);
    assert_eq!(store.generations(id).unwrap(), before.2);
    assert_eq!(
        store.generations(id).unwrap()[0].hypervolume.to_bits(),
        (0.1f64 + 0.2).to_bits()
    );
}

#[test]
fn note_and_finish_reason_round_trip() {
    let (_dir, path, store, id) = fresh();
    // Markup, quotes, line breaks and characters beyond the BMP come back byte for byte.
    let note = "<script>alert(1)</script> & \"quoted\" 'x'\nline 2\t✓ 🚀";
    store.set_note(id, note).unwrap();
    let reason = "stalled (stop rule 2:0.01): hypervolume 1.0e0 after generation 5";
    store.set_finish_reason(id, reason).unwrap();
    store.set_state(id, StudyState::Finished, None).unwrap();
    drop(store);
    let store = Store::open_read_only(&path).unwrap();
    let study = store.study(id).unwrap();
    assert_eq!(study.note, note);
    assert_eq!(study.finish_reason.as_deref(), Some(reason));
    assert_eq!(study.state, StudyState::Finished);
    assert_eq!(store.studies().unwrap()[0].note, note);
    drop(store);
    let store = Store::open(&path).unwrap();
    // Marking it running (a resume) clears the reason but keeps the note; "" clears the note.
    store.mark_running(id, 42).unwrap();
    assert_eq!(store.study(id).unwrap().finish_reason, None);
    assert_eq!(store.study(id).unwrap().note, note);
    store.set_note(id, "").unwrap();
    assert_eq!(store.study(id).unwrap().note, "");
    // Unknown studies are named.
    for err in [
        store.set_note(99, "x").unwrap_err(),
        store.set_finish_reason(99, "x").unwrap_err(),
    ] {
        assert!(
            matches!(err, StoreError::UnknownStudy { id: 99, .. }),
            "{err}"
        );
    }
}

#[test]
fn newer_schema_is_refused_and_left_untouched() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("future.db");
    {
        let raw = Connection::open(&path).unwrap();
        raw.execute_batch(
            "CREATE TABLE schema_version (version INTEGER NOT NULL);
             INSERT INTO schema_version VALUES (99);
             CREATE TABLE studies (id INTEGER PRIMARY KEY, hologram BLOB);",
        )
        .unwrap();
    }
    let before = bytes(&path);
    for result in [
        Store::open(&path).map(|_| ()),
        Store::open_read_only(&path).map(|_| ()),
    ] {
        match result {
            Err(StoreError::NewerSchema {
                found, supported, ..
            }) => {
                assert_eq!(found, 99);
                assert_eq!(supported, SCHEMA_VERSION);
            }
            other => panic!("expected NewerSchema, got {other:?}"),
        }
    }
    assert_eq!(
        bytes(&path),
        before,
        "a newer database must not be modified"
    );
    let msg = Store::open(&path).unwrap_err().to_string();
    assert!(
        msg.contains("future.db") && msg.contains("99") && msg.contains("nothing was written"),
        "{msg}"
    );
}

#[test]
fn foreign_files_are_refused_untouched() {
    let dir = tempfile::tempdir().unwrap();
    let garbage = dir.path().join("garbage.db");
    std::fs::write(
        &garbage,
        b"this is not an SQLite file, it is a shopping list",
    )
    .unwrap();
    let before = bytes(&garbage);
    assert!(matches!(
        Store::open(&garbage),
        Err(StoreError::NotADatabase { .. })
    ));
    assert_eq!(bytes(&garbage), before);

    let other = dir.path().join("other-app.db");
    Connection::open(&other)
        .unwrap()
        .execute_batch("CREATE TABLE recipes (name TEXT)")
        .unwrap();
    let before = bytes(&other);
    let err = Store::open(&other).unwrap_err();
    assert!(matches!(err, StoreError::NotADatabase { .. }), "{err:?}");
    assert!(err.to_string().contains("recipes"), "{err}");
    assert_eq!(bytes(&other), before);
}

#[test]
fn read_only_file_is_refused_for_writing_but_readable() {
    let (_dir, path, store, id) = fresh();
    drop(store);
    let mut perms = std::fs::metadata(&path).unwrap().permissions();
    perms.set_readonly(true);
    std::fs::set_permissions(&path, perms).unwrap();
    let before = bytes(&path);
    let err = Store::open(&path).unwrap_err();
    assert!(matches!(err, StoreError::ReadOnly { .. }), "{err:?}");
    assert!(err.to_string().contains("read-only"), "{err}");
    let reader = Store::open_read_only(&path).unwrap();
    assert_eq!(reader.study(id).unwrap().name, "a");
    drop(reader);
    assert_eq!(bytes(&path), before);
}

#[test]
fn missing_database_is_not_created_by_readers() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("nothing.db");
    assert!(matches!(
        Store::open_read_only(&path),
        Err(StoreError::Missing { .. })
    ));
    assert!(matches!(
        Store::open_writable(&path, false, StoreOptions::default()),
        Err(StoreError::Missing { .. })
    ));
    assert!(!path.exists());
}

#[test]
fn locked_database_gives_a_clear_error_after_the_busy_timeout() {
    let (_dir, path, store, id) = fresh();
    drop(store);
    let holder = Connection::open(&path).unwrap();
    holder.execute_batch("BEGIN EXCLUSIVE").unwrap();
    let timeout = Duration::from_millis(200);
    let mut store = Store::open_writable(
        &path,
        false,
        StoreOptions {
            busy_timeout: timeout,
        },
    )
    .unwrap();
    // Reads go on under WAL while the other connection holds the write lock.
    assert_eq!(store.study(id).unwrap().name, "a");
    let started = Instant::now();
    let err = store.insert_evaluation(&feasible(id, 0, 0)).unwrap_err();
    let waited = started.elapsed();
    match &err {
        StoreError::Locked { waited_ms, .. } => assert_eq!(*waited_ms, 200),
        other => panic!("expected Locked, got {other:?}"),
    }
    // SQLite's busy handler sleeps in steps; it must have waited at least most of the timeout.
    assert!(
        waited >= Duration::from_millis(150),
        "gave up after {waited:?}"
    );
    assert!(err.to_string().contains("locked"), "{err}");
    holder.execute_batch("ROLLBACK").unwrap();
    store.insert_evaluation(&feasible(id, 0, 0)).unwrap();
    assert_eq!(store.evaluations(id).unwrap().len(), 1);
}

#[test]
fn evaluations_round_trip_bit_exactly() {
    let (_dir, _path, mut store, id) = fresh();
    let a = feasible(id, 0, 0);
    let b = infeasible(id, 0, 1);
    let ida = store.insert_evaluation(&a).unwrap();
    let idb = store.insert_evaluation(&b).unwrap();
    let rows = store.evaluations(id).unwrap();
    assert_eq!(rows.len(), 2);
    for (row, (new, rid)) in rows.iter().zip([(&a, ida), (&b, idb)]) {
        assert_eq!(row.id, rid);
        assert_eq!(row.generation, new.generation);
        assert_eq!(row.index, new.index);
        assert_eq!(row.genes_json, new.genes_json);
        assert_eq!(row.design_id, new.design_id);
        assert_eq!(row.cluster, new.cluster);
        assert_eq!(row.objectives, new.objectives);
        assert_eq!(row.violation, new.violation);
        assert_eq!(row.feasible, new.objectives.is_some());
        assert_eq!(row.diagnostics_json, new.diagnostics_json);
        assert_eq!(row.wall_s, new.wall_s);
        for (x, y) in row.weights.iter().zip(new.weights) {
            assert_eq!(
                x.to_bits(),
                y.to_bits(),
                "weights must round-trip bit-exactly"
            );
        }
    }
    assert_eq!(store.evaluation(idb).unwrap(), rows[1]);
    assert_eq!(store.generation_evaluations(id, 0).unwrap().len(), 2);
    assert!(store.generation_evaluations(id, 1).unwrap().is_empty());
    assert_eq!(store.progress(id).unwrap().evaluations, 2);
}

#[test]
fn one_evaluation_per_slot() {
    let (_dir, _path, mut store, id) = fresh();
    store.insert_evaluation(&feasible(id, 1, 2)).unwrap();
    let err = store.insert_evaluation(&infeasible(id, 1, 2)).unwrap_err();
    match err {
        StoreError::DuplicateEvaluation {
            study,
            generation,
            index,
            ..
        } => assert_eq!((study, generation, index), (id, 1, 2)),
        other => panic!("expected DuplicateEvaluation, got {other:?}"),
    }
    let rows = store.evaluations(id).unwrap();
    assert_eq!(rows.len(), 1);
    assert!(rows[0].feasible, "the first evaluation is kept");
}

#[test]
fn inconsistent_evaluations_are_refused_before_writing() {
    let (_dir, _path, mut store, id) = fresh();
    let bad = [
        NewEvaluation {
            violation: 0.5,
            ..feasible(id, 0, 0)
        },
        NewEvaluation {
            objectives: Some([f64::NAN, 1.0]),
            ..feasible(id, 0, 0)
        },
        NewEvaluation {
            violation: 0.0,
            ..infeasible(id, 0, 0)
        },
        NewEvaluation {
            weights: [0.0; 8],
            ..feasible(id, 0, 0)
        },
    ];
    for e in &bad {
        assert!(
            matches!(store.insert_evaluation(e), Err(StoreError::Invalid { .. })),
            "{e:?}"
        );
    }
    assert!(store.evaluations(id).unwrap().is_empty());
}

#[test]
fn unknown_ids_are_named() {
    let (_dir, _path, mut store, id) = fresh();
    let unknown = id + 41;
    for err in [
        store.study(unknown).unwrap_err(),
        store.evaluations(unknown).unwrap_err(),
        store.request_stop(unknown).unwrap_err(),
        store
            .set_state(unknown, StudyState::Stopped, None)
            .unwrap_err(),
        store
            .insert_evaluation(&feasible(unknown, 0, 0))
            .unwrap_err(),
    ] {
        match &err {
            StoreError::UnknownStudy { id, .. } => assert_eq!(*id, unknown),
            other => panic!("expected UnknownStudy, got {other:?}"),
        }
        assert!(
            err.to_string()
                .contains(&format!("no study with id {unknown}")),
            "{err}"
        );
    }
    assert!(matches!(
        store.evaluation(999),
        Err(StoreError::UnknownEvaluation { id: 999, .. })
    ));
}

#[test]
fn readers_do_not_block_the_writer() {
    let (_dir, path, mut store, id) = fresh();
    store.insert_evaluation(&feasible(id, 0, 0)).unwrap();
    let reader = Connection::open(&path).unwrap();
    reader.execute_batch("BEGIN").unwrap();
    let count = |c: &Connection| -> i64 {
        c.query_row("SELECT count(*) FROM evaluations", [], |r| r.get(0))
            .unwrap()
    };
    assert_eq!(count(&reader), 1);
    // With the reader's snapshot open, the writer commits without waiting for it.
    let mut writer = Store::open_writable(
        &path,
        false,
        StoreOptions {
            busy_timeout: Duration::ZERO,
        },
    )
    .unwrap();
    writer.insert_evaluation(&feasible(id, 0, 1)).unwrap();
    writer.insert_evaluation(&feasible(id, 0, 2)).unwrap();
    assert_eq!(count(&reader), 1, "the reader keeps its snapshot");
    reader.execute_batch("COMMIT").unwrap();
    assert_eq!(count(&reader), 3);
}

#[test]
fn study_state_stop_flag_and_reference_point() {
    let (_dir, _path, store, id) = fresh();
    assert!(!store.stop_requested(id).unwrap());
    store.mark_running(id, 4242).unwrap();
    store.request_stop(id).unwrap();
    let s = store.study(id).unwrap();
    assert_eq!(s.state, StudyState::Running);
    assert_eq!(s.runner_pid, Some(4242));
    assert!(s.stop_requested && store.stop_requested(id).unwrap());
    store
        .set_state(id, StudyState::Failed, Some("boom"))
        .unwrap();
    assert_eq!(store.study(id).unwrap().error.as_deref(), Some("boom"));
    store.mark_running(id, 7).unwrap();
    let s = store.study(id).unwrap();
    assert!(
        !s.stop_requested && s.error.is_none(),
        "running clears the stop request and error"
    );

    assert_eq!(s.reference_point, None);
    assert_eq!(
        store.fix_reference_point(id, [0.5, 300.0]).unwrap(),
        [0.5, 300.0]
    );
    // Fixed once: a later proposal does not move it.
    assert_eq!(
        store.fix_reference_point(id, [9.0, 9.0]).unwrap(),
        [0.5, 300.0]
    );
    assert!(store.fix_reference_point(id, [f64::INFINITY, 1.0]).is_err());
}

#[test]
fn generations_are_written_once() {
    let (_dir, _path, mut store, id) = fresh();
    let eid = store.insert_evaluation(&feasible(id, 0, 0)).unwrap();
    let g = NewGeneration {
        study_id: id,
        generation: 0,
        population: vec![PopulationMember {
            evaluation_id: eid,
            genes: serde_json::json!([{"Category": 3}, {"Real": 0.1}]),
        }],
        rng: serde_json::json!({"seed": 5, "stream": 1}),
        hypervolume: 0.25,
        front_size: 1,
    };
    assert!(store.close_generation(&g).unwrap());
    let again = NewGeneration {
        hypervolume: 0.5,
        ..g.clone()
    };
    assert!(!store.close_generation(&again).unwrap());
    let rows = store.generations(id).unwrap();
    assert_eq!(rows.len(), 1);
    assert_eq!(rows[0].hypervolume, 0.25);
    assert_eq!(rows[0].population, g.population);
    assert_eq!(rows[0].rng, g.rng);
    let p = store.progress(id).unwrap();
    assert_eq!(
        (p.evaluations, p.generations_closed, p.hypervolume),
        (1, 1, Some(0.25))
    );
    assert!(
        store
            .close_generation(&NewGeneration {
                generation: 1,
                hypervolume: f64::NAN,
                ..g
            })
            .is_err()
    );
}

#[test]
fn flight_logs_on_demand() {
    let (_dir, _path, mut store, id) = fresh();
    let eid = store.insert_evaluation(&feasible(id, 0, 0)).unwrap();
    assert_eq!(store.flight_log(eid).unwrap(), None);
    store
        .put_flight_log(eid, "json", b"{\"samples\":[]}")
        .unwrap();
    store
        .put_flight_log(eid, "json", b"{\"samples\":[1]}")
        .unwrap();
    assert_eq!(
        store.flight_log(eid).unwrap(),
        Some(("json".to_string(), b"{\"samples\":[1]}".to_vec()))
    );
    assert!(matches!(
        store.put_flight_log(eid + 10, "json", b"{}"),
        Err(StoreError::UnknownEvaluation { .. })
    ));
}

#[test]
fn runner_lock_is_exclusive_and_released_on_drop() {
    let (_dir, path, _store, _id) = fresh();
    assert_eq!(RunnerLock::holder(&path).unwrap(), LockHolder::Free);
    let lock = RunnerLock::acquire(&path).unwrap();
    assert!(
        lock.path()
            .to_string_lossy()
            .ends_with("studies.db-runner.lock")
    );
    let me = std::process::id();
    assert_eq!(
        RunnerLock::holder(&path).unwrap(),
        LockHolder::Held(Some(me))
    );
    match RunnerLock::acquire(&path) {
        Err(StoreError::RunnerBusy { pid, .. }) => assert_eq!(pid, Some(me)),
        other => panic!("expected RunnerBusy, got {other:?}"),
    }
    drop(lock);
    assert_eq!(RunnerLock::holder(&path).unwrap(), LockHolder::Free);
    RunnerLock::acquire(&path).unwrap();
}

#[test]
fn a_clustering_stored_without_spreads_gains_them_when_reused_and_keeps_them() {
    let (_dir, _path, mut store, first) = fresh();
    let old = store
        .clustering(store.study(first).unwrap().clustering_id)
        .unwrap();
    assert_eq!(old.representatives_json, "[]");
    // The same clustering (same hashes) from a build that stores spreads: the old row is
    // reused and now carries them.
    let with_spread = NewClustering {
        representatives_json: r#"[{"cluster":0,"spread":[]}]"#.into(),
        ..clustering()
    };
    let second = store
        .create_study(&design_set(), &with_spread, &new_study("b"))
        .unwrap();
    let id = store.study(second).unwrap().clustering_id;
    assert_eq!(id, old.id);
    assert_eq!(
        store.clustering(id).unwrap().representatives_json,
        with_spread.representatives_json
    );
    // A row that has spreads is never rewritten, not even by one that has none.
    let third = store
        .create_study(&design_set(), &clustering(), &new_study("c"))
        .unwrap();
    assert_eq!(store.study(third).unwrap().clustering_id, id);
    assert_eq!(
        store.clustering(id).unwrap().representatives_json,
        with_spread.representatives_json
    );
}

#[test]
fn a_robust_evaluation_stores_its_scenarios_with_it() {
    use jc_study::robust::ScenarioRecord;
    let (_dir, _path, mut store, id) = fresh();
    let scenarios = vec![
        ScenarioRecord {
            scenario: 0,
            feasible: true,
            objectives: Some([0.1 + 0.2, 1.0 / 3.0]),
            violation: 0.0,
            failure_reason: None,
        },
        ScenarioRecord {
            scenario: 1,
            feasible: false,
            objectives: None,
            violation: 0.25,
            failure_reason: Some("CoM error 2.51 m above 2.5 m at t = 9.70 s".into()),
        },
    ];
    let robust = NewEvaluation {
        scenarios: scenarios.clone(),
        ..infeasible(id, 0, 0)
    };
    let eid = store.insert_evaluation(&robust).unwrap();
    let plain = store.insert_evaluation(&feasible(id, 0, 1)).unwrap();
    // Bit for bit, by index, with the evaluation and on their own.
    assert_eq!(store.evaluation(eid).unwrap().scenarios, scenarios);
    assert_eq!(store.evaluation_scenarios(eid).unwrap(), scenarios);
    let all = store.evaluations(id).unwrap();
    assert_eq!(
        all.iter().map(|r| r.scenarios.len()).collect::<Vec<_>>(),
        [2, 0]
    );
    assert!(store.evaluation_scenarios(plain).unwrap().is_empty());
    // A scenario that says it flew but has no objectives is refused, and takes its evaluation
    // with it (one transaction).
    let bad = NewEvaluation {
        scenarios: vec![ScenarioRecord {
            objectives: None,
            ..scenarios[0].clone()
        }],
        ..infeasible(id, 0, 2)
    };
    assert!(store.insert_evaluation(&bad).is_err());
    assert_eq!(store.evaluations(id).unwrap().len(), 2);
}
