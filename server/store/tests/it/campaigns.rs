//! Campaign records: stored with their studies in order, read back exactly, refused when
//! malformed (nothing written), left with fewer studies when one is deleted, and the migration
//! that adds them to a database of the previous version.

use jc_store::{
    NewCampaign, NewClustering, NewDesignSet, NewStudy, SCHEMA_VERSION, Store, StoreError,
};
use rusqlite::Connection;

fn design_set() -> NewDesignSet {
    NewDesignSet {
        settings_json: r#"{"count":50,"seed":1}"#.into(),
        design_count: 50,
        content_hash: "ab".repeat(32),
    }
}

fn clustering() -> NewClustering {
    NewClustering {
        settings_json: r#"{"k":3,"seed":1}"#.into(),
        cluster_count: 3,
        content_hash: "cd".repeat(32),
        representatives_json: "[]".into(),
    }
}

fn study(store: &mut Store, name: &str, seed: u64) -> i64 {
    let study = NewStudy {
        name: name.into(),
        preset: "paper-50".into(),
        config_json: "{}".into(),
        seed,
        population_size: 4,
        generations: 1,
        robot_json: "{}".into(),
    };
    store
        .create_study(&design_set(), &clustering(), &study)
        .unwrap()
}

/// A 2 × 2 campaign over four fresh studies, with a design seed above i64::MAX.
fn two_by_two(store: &mut Store) -> NewCampaign {
    let ids = (0..4)
        .map(|k| study(store, &format!("s{k}"), k))
        .collect::<Vec<_>>();
    NewCampaign {
        name: "paper-50,paper-100 × seeds 1,2 on short".into(),
        presets: vec!["paper-50".into(), "paper-100".into()],
        seeds: vec![1, u64::MAX],
        design_seed: u64::MAX - 3,
        overrides_json: r#"{"k":3,"population":4,"track":"short"}"#.into(),
        // Not in id order: the campaign keeps its own.
        study_ids: vec![ids[2], ids[0], ids[3], ids[1]],
    }
}

fn open() -> (tempfile::TempDir, std::path::PathBuf, Store) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("studies.db");
    let store = Store::open(&path).unwrap();
    (dir, path, store)
}

fn campaign_count(store: &Store) -> usize {
    store.campaigns().unwrap().len()
}

#[test]
fn a_campaign_round_trips_with_its_studies_in_order() {
    let (_dir, path, mut store) = open();
    let new = two_by_two(&mut store);
    let id = store.create_campaign(&new).unwrap();
    let second = store
        .create_campaign(&NewCampaign {
            name: "again".into(),
            ..new.clone()
        })
        .unwrap();
    assert_eq!((id, second), (1, 2));
    drop(store);
    let store = Store::open_read_only(&path).unwrap();
    let row = store.campaign(id).unwrap();
    assert_eq!(row.id, id);
    assert_eq!(row.name, new.name);
    assert_eq!(row.presets, new.presets);
    assert_eq!(row.seeds, [1, u64::MAX]);
    assert_eq!(row.design_seed, u64::MAX - 3);
    assert_eq!(row.overrides_json, new.overrides_json);
    assert_eq!(row.study_ids, new.study_ids);
    // UTC ISO 8601 with milliseconds, as every stored time.
    assert_eq!(row.created_at.len(), 24, "{}", row.created_at);
    assert!(row.created_at.ends_with('Z'), "{}", row.created_at);
    let all = store.campaigns().unwrap();
    assert_eq!(all.iter().map(|c| c.id).collect::<Vec<_>>(), [1, 2]);
    assert_eq!(all[1].name, "again");
    assert_eq!(
        all[1].study_ids, new.study_ids,
        "a study may be in two campaigns"
    );
}

#[test]
fn a_deleted_study_leaves_its_campaign() {
    let (_dir, _path, mut store) = open();
    let new = two_by_two(&mut store);
    let id = store.create_campaign(&new).unwrap();
    store.delete_study(new.study_ids[1]).unwrap();
    let row = store.campaign(id).unwrap();
    assert_eq!(
        row.study_ids,
        [new.study_ids[0], new.study_ids[2], new.study_ids[3]]
    );
    assert_eq!(
        row.seeds.len() * row.presets.len(),
        4,
        "the record stays whole"
    );
}

#[test]
fn malformed_campaigns_are_refused_and_write_nothing() {
    let (_dir, _path, mut store) = open();
    let good = two_by_two(&mut store);
    let cases = [
        (
            NewCampaign {
                study_ids: vec![],
                ..good.clone()
            },
            "has no study",
        ),
        (
            NewCampaign {
                study_ids: good.study_ids[..3].to_vec(),
                ..good.clone()
            },
            "3 studies for 2 presets × 2 seeds",
        ),
        (
            NewCampaign {
                study_ids: vec![1, 2, 3, 1],
                ..good.clone()
            },
            "study 1 is named twice",
        ),
        (
            NewCampaign {
                overrides_json: "[1]".into(),
                ..good.clone()
            },
            "not a JSON object",
        ),
    ];
    for (bad, expected) in cases {
        match store.create_campaign(&bad) {
            Err(StoreError::Invalid { reason, .. }) => {
                assert!(reason.contains(expected), "{reason} (wanted {expected})")
            }
            other => panic!("{expected}: {other:?}"),
        }
    }
    let unknown = NewCampaign {
        study_ids: vec![1, 2, 3, 99],
        ..good.clone()
    };
    match store.create_campaign(&unknown) {
        Err(StoreError::UnknownStudy { id: 99, .. }) => {}
        other => panic!("{other:?}"),
    }
    assert_eq!(campaign_count(&store), 0, "nothing was written");
    match store.campaign(1) {
        Err(e @ StoreError::UnknownCampaign { id: 1, .. }) => {
            assert!(e.to_string().contains("no campaign with id 1"), "{e}")
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn the_previous_version_migrates_to_campaigns_keeping_its_studies() {
    let (_dir, path, mut store) = open();
    let a = study(&mut store, "a", 1);
    drop(store);
    {
        // Back to the shape before campaigns (version 6): no campaigns (7), no scenario
        // outcomes (8), no stress results (9).
        let raw = Connection::open(&path).unwrap();
        raw.execute_batch(
            "DROP TABLE stress_results;
             DROP TABLE evaluation_scenarios;
             DROP TABLE campaign_studies;
             DROP TABLE campaigns;
             UPDATE schema_version SET version = 6;",
        )
        .unwrap();
    }
    let mut store = Store::open(&path).unwrap();
    assert_eq!(store.schema_version().unwrap(), SCHEMA_VERSION);
    assert_eq!(store.study(a).unwrap().name, "a");
    assert_eq!(campaign_count(&store), 0);
    let b = study(&mut store, "b", 2);
    let id = store
        .create_campaign(&NewCampaign {
            name: "c".into(),
            presets: vec!["paper-50".into()],
            seeds: vec![1, 2],
            design_seed: 1,
            overrides_json: "{}".into(),
            study_ids: vec![a, b],
        })
        .unwrap();
    assert_eq!(store.campaign(id).unwrap().study_ids, [a, b]);
}
