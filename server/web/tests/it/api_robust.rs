//! The robust-study keys of `POST /api/studies` (every bad value names its key; a set is
//! asked for by name, never by path; Slurm refuses) and a good request's stored settings.
//! The evaluation gate stays closed: no study flies here.

use axum::http::{Method, StatusCode};
use serde_json::{Value, json};

use jc_store::{NewEvaluation, Store, StoreOptions};
use jc_study::robust::ScenarioRecord;

use crate::common::{self, call};

fn small(extra: Value) -> Value {
    let mut body = json!({"preset": "paper-50", "k": 3, "population": 4, "generations": 5,
                          "design_count": 50, "track": "short"});
    for (k, v) in extra.as_object().unwrap() {
        body[k] = v.clone();
    }
    body
}

#[tokio::test(flavor = "multi_thread")]
async fn robust_keys_are_checked_and_stored() {
    let dir = tempfile::tempdir().unwrap();
    let s = common::server(dir.path()).start();
    s.state.manager.close_gate();
    let app = &s.app;
    let good = json!({"robust": "mean", "scenarios": "lab", "scenario_count": 3});
    let with = |k: &str, v: Value| {
        let mut b = good.clone();
        b[k] = v;
        b
    };
    let bad = [
        (with("robust", json!("median")), "robust", "expected mean"),
        (with("robust", json!("cvar:0")), "robust", "(0, 1]"),
        (with("robust", json!("cvar:1.5")), "robust", "(0, 1]"),
        (
            with("scenario_count", json!(0)),
            "scenario_count",
            "1 to 1024",
        ),
        (
            with("scenario_count", json!(1025)),
            "scenario_count",
            "1 to 1024",
        ),
        (with("max_failure", json!(1.5)), "max_failure", "[0, 1]"),
        (with("max_failure", json!(-0.1)), "max_failure", "[0, 1]"),
        (
            with("scenarios", json!("/work/models/scenarios/lab.toml")),
            "scenarios",
            "not a path",
        ),
        (
            json!({"scenarios": "lab", "scenario_count": 3}),
            "scenarios",
            "give robust",
        ),
        (
            json!({"robust": "worst"}),
            "scenario_count",
            "number of scenarios",
        ),
    ];
    for (extra, field, says) in bad {
        let r = call(
            app,
            Method::POST,
            "/api/studies",
            Some(&small(extra.clone())),
        )
        .await;
        let message = r.error(StatusCode::UNPROCESSABLE_ENTITY, Some(field));
        assert!(message.contains(says), "{extra}: {message}");
    }
    assert_eq!(
        call(app, Method::GET, "/api/studies", None).await.json(),
        json!([])
    );

    let r = call(
        app,
        Method::POST,
        "/api/studies",
        Some(&small(with("robust", json!("cvar:0.5")))),
    )
    .await;
    assert_eq!(r.status, StatusCode::CREATED, "{}", r.text());
    let id = r.json()["id"].as_i64().unwrap();
    let detail = call(app, Method::GET, &format!("/api/studies/{id}"), None)
        .await
        .json();
    let robust = &detail["config"]["robust"];
    assert_eq!(robust["statistic"], "cvar:0.5");
    assert_eq!(
        (
            &robust["scenario_count"],
            &robust["scenario_seed"],
            &robust["max_failure"]
        ),
        (&json!(3), &json!(1), &json!(0.0))
    );
    assert_eq!(robust["set"]["name"], "lab");
    assert_eq!(robust["set_sha256"].as_str().unwrap().len(), 64);
    // Robust studies prune by default, as single flights do (docs/optimization.md, "Exact
    // pruning of robust evaluations").
    assert_eq!(detail["config"]["pruning"], true);
    // An evaluation that is not there: 404 naming it.
    let r = call(
        app,
        Method::GET,
        &format!("/api/studies/{id}/evaluations/99"),
        None,
    )
    .await;
    assert_eq!(r.status, StatusCode::NOT_FOUND, "{}", r.text());
    assert!(r.text().contains("no evaluation 99"), "{}", r.text());

    // A stored robust evaluation (written here: the gate is closed) lists its scenarios.
    let scenarios = vec![
        ScenarioRecord {
            scenario: 0,
            feasible: true,
            objectives: Some([0.1 + 0.2, 2326.000000000001]),
            violation: 0.0,
            failure_reason: None,
        },
        ScenarioRecord {
            scenario: 1,
            feasible: false,
            objectives: None,
            violation: 0.5,
            failure_reason: Some("CoM error above 2.5 m at t = 3.20 s".into()),
        },
    ];
    let eid = {
        let mut store =
            Store::open_writable(&s.state.db_path, false, StoreOptions::default()).unwrap();
        store
            .insert_evaluation(&NewEvaluation {
                study_id: id,
                generation: 0,
                index: 0,
                genes_json: "[]".into(),
                design_id: 1,
                cluster: 0,
                weights: [1.0; 8],
                objectives: None,
                violation: 0.75,
                diagnostics_json: r#"{"failure_reason":"1 of 2 scenarios failed"}"#.into(),
                wall_s: 1.0,
                pruned: None,
                scenarios: scenarios.clone(),
            })
            .unwrap()
    };
    let r = call(
        app,
        Method::GET,
        &format!("/api/studies/{id}/evaluations/{eid}"),
        None,
    )
    .await;
    assert_eq!(r.status, StatusCode::OK, "{}", r.text());
    let e = r.json();
    assert_eq!(e["evaluation_id"], eid);
    assert_eq!(e["violation"], 0.75);
    assert_eq!(e["scenarios"], serde_json::to_value(&scenarios).unwrap());
    assert_eq!(e["scenarios"][0]["objectives"][0], 0.1 + 0.2);
    // The study's list carries each robust row's range (over the scenarios that flew) and
    // failure count, so the dashboard draws whiskers without a request per evaluation.
    let list = call(
        app,
        Method::GET,
        &format!("/api/studies/{id}/evaluations"),
        None,
    )
    .await
    .json();
    let row = list
        .as_array()
        .unwrap()
        .iter()
        .find(|e| e["evaluation_id"] == eid)
        .expect("the robust row is listed");
    assert_eq!(
        row["scenario_range"],
        json!({"flown": 1, "failed": 1,
               "mse_total_m2": [0.1 + 0.2, 0.1 + 0.2],
               "energy_j": [2326.000000000001, 2326.000000000001]})
    );
    assert_eq!(e["scenario_range"], row["scenario_range"]);
    // A nominal study's rows are as they were: no scenarios, no range.
    let r = call(app, Method::POST, "/api/studies", Some(&small(json!({})))).await;
    assert_eq!(r.status, StatusCode::CREATED, "{}", r.text());
    let nominal = r.json()["id"].as_i64().unwrap();
    {
        let mut store =
            Store::open_writable(&s.state.db_path, false, StoreOptions::default()).unwrap();
        store
            .insert_evaluation(&NewEvaluation {
                study_id: nominal,
                generation: 0,
                index: 0,
                genes_json: "[]".into(),
                design_id: 1,
                cluster: 0,
                weights: [1.0; 8],
                objectives: Some([0.5, 2000.0]),
                violation: 0.0,
                diagnostics_json: "{}".into(),
                wall_s: 1.0,
                pruned: None,
                scenarios: Vec::new(),
            })
            .unwrap();
    }
    let list = call(
        app,
        Method::GET,
        &format!("/api/studies/{nominal}/evaluations"),
        None,
    )
    .await
    .json();
    let row = &list[0];
    assert_eq!(row["mse_total_m2"], 0.5);
    assert!(row.get("scenario_range").is_none(), "{row}");
    assert!(row.get("scenarios").is_none(), "{row}");
    // The same evaluation is not another study's.
    let r = call(
        app,
        Method::GET,
        &format!("/api/studies/{}/evaluations/{eid}", id + 1),
        None,
    )
    .await;
    assert_eq!(r.status, StatusCode::NOT_FOUND, "{}", r.text());
    s.state.manager.shutdown();
}

/// A set the server offers by name (`serve --scenarios NAME=FILE`) makes robust studies too, as
/// the dashboard's form offers it; an unknown name is 422 listing the server's sets.
#[tokio::test(flavor = "multi_thread")]
async fn a_served_set_makes_robust_studies() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("calm.toml");
    let text = jc_study::scenarios::set::LAB_TOML.replacen("name = \"lab\"", "name = \"calm\"", 1);
    std::fs::write(&file, &text).unwrap();
    let sets = jc_web::scenario_sets::ScenarioSets::load(vec![(
        "calm".into(),
        file.display().to_string(),
    )])
    .unwrap();
    let hash = sets.get("calm").unwrap().1.to_string();
    let s = common::server(dir.path()).scenario_sets(sets).start();
    s.state.manager.close_gate();
    let app = &s.app;
    let r = call(
        app,
        Method::POST,
        "/api/studies",
        Some(&small(
            json!({"robust": "worst", "scenarios": "calm", "scenario_count": 2}),
        )),
    )
    .await;
    assert_eq!(r.status, StatusCode::CREATED, "{}", r.text());
    let id = r.json()["id"].as_i64().unwrap();
    let detail = call(app, Method::GET, &format!("/api/studies/{id}"), None)
        .await
        .json();
    let robust = &detail["config"]["robust"];
    assert_eq!(robust["scenarios"], "calm");
    assert_eq!(robust["set"]["name"], "calm");
    assert_eq!(robust["set_sha256"], hash.as_str());
    let r = call(
        app,
        Method::POST,
        "/api/studies",
        Some(&small(
            json!({"robust": "worst", "scenarios": "gusty", "scenario_count": 2}),
        )),
    )
    .await;
    let message = r.error(StatusCode::UNPROCESSABLE_ENTITY, Some("scenarios"));
    assert!(message.contains("offers (calm, lab)"), "{message}");
    s.state.manager.shutdown();
}
