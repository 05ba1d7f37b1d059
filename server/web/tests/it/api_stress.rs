//! The stress test of a stored evaluation over the API: a tiny real study on `short`, one of
//! its feasible evaluations stressed on 4 scenarios of `lab` until done, its statistics equal
//! to those the library computes on the same draw (what `jetcodesign stress --json` prints),
//! the answer stored in the study database (listed by `…/stress-results`, and given by a
//! restarted server without flying), a scenario's replay flying that scenario to the result's
//! objectives, and every bad parameter a 422 naming it; `GET /api/flight-options` lists the
//! server's sets.

use std::time::{Duration, Instant};

use axum::body::Body;
use axum::http::{Method, StatusCode, header};
use jc_flight::{FlightSettings, fly_with};
use jc_store::Store;
use jc_study::scenarios::stress::{FlightOutcome, scenario_options, statistics};
use jc_study::scenarios::{DEFAULT_ALPHA, ScenarioSet, draw};
use serde_json::{Value, json};

use crate::common::{self, Reply, request, send, wait_for};

async fn post(app: &axum::Router, uri: &str, body: Value) -> Reply {
    send(
        app,
        request(Method::POST, uri)
            .header(header::CONTENT_TYPE, "application/json")
            .body(Body::from(body.to_string()))
            .unwrap(),
    )
    .await
}

async fn get(app: &axum::Router, uri: &str) -> Reply {
    send(app, request(Method::GET, uri).body(Body::empty()).unwrap()).await
}

/// What `jetcodesign stress --study ID --evaluation E --scenarios lab --scenario-count 4
/// --json` computes, by the library calls it makes (the study flies the polynomial jet and the
/// server has no network, so `lab` flies the polynomial jet in both).
fn library_stress(db: &std::path::Path, id: i64, eid: i64, count: usize) -> Value {
    let store = Store::open_read_only(db).unwrap();
    let f = jc_study::report::stored_flight(&store, id, eid).unwrap();
    let set = ScenarioSet::load("lab").unwrap();
    let perturbations = draw(&set, count, 1, &f.robot).unwrap();
    let (options, _) = scenario_options(&set, &f.settings.options, None);
    let nominal = FlightOutcome::of(&fly_with(&f.robot, &f.settings, f.backend));
    let outcomes: Vec<FlightOutcome> = perturbations
        .iter()
        .map(|p| {
            let settings = FlightSettings {
                options: options.clone(),
                perturbation: p.clone(),
                ..f.settings.clone()
            };
            FlightOutcome::of(&fly_with(&f.robot, &settings, f.backend))
        })
        .collect();
    json!({
        "nominal": nominal,
        "statistics": statistics(&nominal, &outcomes, DEFAULT_ALPHA).unwrap(),
        "scenarios": outcomes,
    })
}

#[tokio::test(flavor = "multi_thread")]
async fn a_stress_test_runs_to_done_and_replays_a_scenario() {
    let dir = tempfile::tempdir().unwrap();
    let common::TestServer { state, app: router } = common::server(dir.path()).start();
    let app = &router;

    let options = get(app, "/api/flight-options").await.json();
    let sets = options["scenario_sets"].as_array().unwrap();
    let lab = &sets[0];
    assert_eq!(lab["name"], "lab");
    assert_eq!(
        lab["hash"].as_str().unwrap(),
        ScenarioSet::load("lab").unwrap().hash()
    );
    assert_eq!(
        (lab["jet_plant"].as_str(), lab["uses_jet_nn"].as_bool()),
        (Some("lab-nn"), Some(false))
    );

    let body = json!({"preset": "paper-50", "k": 3, "population": 4, "generations": 1,
        "design_count": 50, "track": "short", "mpc_period_ms": 10, "seed": 3});
    let created = post(app, "/api/studies", body).await;
    assert_eq!(created.status, StatusCode::CREATED, "{}", created.text());
    let id = created.json()["id"].as_i64().unwrap();
    wait_for(app, id, Duration::from_secs(240), |s| {
        s["state"] == "finished"
    })
    .await;
    let evaluations = get(app, &format!("/api/studies/{id}/evaluations"))
        .await
        .json();
    let eid = evaluations
        .as_array()
        .unwrap()
        .iter()
        .find(|e| e["feasible"] == true)
        .expect("a feasible evaluation")["evaluation_id"]
        .as_i64()
        .unwrap();
    let stress = format!("/api/studies/{id}/evaluations/{eid}/stress");

    // Bad parameters: 422 naming the field, nothing started.
    for (body, field) in [
        (json!({"scenarios": "lab", "count": 0}), "count"),
        (json!({"scenarios": "lab", "count": 257}), "count"),
        (json!({"scenarios": "lab", "count": "four"}), "count"),
        (
            json!({"scenarios": "models/scenarios/lab.toml", "count": 4}),
            "scenarios",
        ),
        (json!({"scenarios": "/etc/passwd", "count": 4}), "scenarios"),
        (json!({"scenarios": "gusty", "count": 4}), "scenarios"),
        (json!({"scenarios": "lab", "count": 4, "seed": -1}), "seed"),
        (
            json!({"scenarios": "lab", "count": 4, "alpha": 0.5}),
            "alpha",
        ),
    ] {
        let r = post(app, &stress, body.clone()).await;
        assert_eq!(
            r.status,
            StatusCode::UNPROCESSABLE_ENTITY,
            "{body}: {}",
            r.text()
        );
        assert_eq!(r.json()["field"], field, "{body}: {}", r.text());
    }
    let r = get(app, &format!("{stress}?scenarios=lab&count=0")).await;
    assert_eq!(
        (r.status, r.json()["field"].as_str()),
        (StatusCode::UNPROCESSABLE_ENTITY, Some("count"))
    );
    let r = get(app, &format!("{stress}?scenarios=a/b.toml&count=4")).await;
    assert_eq!(
        (r.status, r.json()["field"].as_str()),
        (StatusCode::UNPROCESSABLE_ENTITY, Some("scenarios"))
    );
    let r = get(app, &format!("{stress}?scenarios=lab&count=4&seed=1")).await;
    assert_eq!(
        r.status,
        StatusCode::NOT_FOUND,
        "not started yet: {}",
        r.text()
    );

    // Started, polled to done, then answered from the cache.
    let started = post(
        app,
        &stress,
        json!({"scenarios": "lab", "count": 4, "seed": 1}),
    )
    .await;
    assert!(
        [StatusCode::ACCEPTED, StatusCode::OK].contains(&started.status),
        "{}",
        started.text()
    );
    assert_eq!(started.json()["total"], 5);
    let deadline = Instant::now() + Duration::from_secs(120);
    let done = loop {
        let r = get(app, &format!("{stress}?scenarios=lab&count=4&seed=1")).await;
        assert_eq!(r.status, StatusCode::OK, "{}", r.text());
        let v = r.json();
        if v["state"] == "done" {
            break v;
        }
        assert_eq!(v["state"], "running");
        assert!(v["done"].as_u64().unwrap() <= 5);
        assert!(
            Instant::now() < deadline,
            "the stress test did not finish in 120 s"
        );
        tokio::time::sleep(Duration::from_millis(200)).await;
    };
    assert_eq!(
        (done["done"].as_u64(), done["total"].as_u64()),
        (Some(5), Some(5))
    );
    assert_eq!(done["stored"], true, "done means in the database");
    let result = &done["result"];
    let expected = library_stress(&state.db_path, id, eid, 4);
    assert_eq!(result["statistics"], expected["statistics"]);
    assert_eq!(result["nominal"], expected["nominal"]);
    assert_eq!(result["set"]["sha256"], lab["hash"]);
    assert_eq!(result["jet"]["flown"], "polynomial");
    let scenarios = result["scenarios"].as_array().unwrap();
    assert_eq!(scenarios.len(), 4);
    for (k, (got, want)) in scenarios
        .iter()
        .zip(expected["scenarios"].as_array().unwrap())
        .enumerate()
    {
        assert_eq!(got["index"], k);
        for key in [
            "feasible",
            "mse_total_m2",
            "energy_j",
            "failure_reason",
            "failed_at_s",
        ] {
            assert_eq!(got[key], want[key], "scenario {k} {key}");
        }
    }
    let again = post(
        app,
        &stress,
        json!({"scenarios": "lab", "count": 4, "seed": 1}),
    )
    .await;
    assert_eq!(again.status, StatusCode::OK, "stored: {}", again.text());
    assert_eq!(again.json()["result"], *result);
    assert_eq!(again.json()["stored"], true);

    // The worst scenario's replay flies it to the result's objectives.
    let worst = result["statistics"]["worst"]["scenario"].as_u64().unwrap();
    let replay = format!("/api/studies/{id}/evaluations/{eid}/replay");
    let r = get(
        app,
        &format!("{replay}?scenarios=lab&count=4&seed=1&scenario={worst}"),
    )
    .await;
    assert_eq!(r.status, StatusCode::OK, "{}", r.text());
    let v = r.json();
    let flown = &v["scenario"];
    assert_eq!(flown["index"], worst);
    let of = &scenarios[worst as usize];
    for key in ["feasible", "mse_total_m2", "energy_j", "failure_reason"] {
        assert_eq!(flown[key], of[key], "replayed scenario {worst} {key}");
    }
    assert!(v["samples"].as_array().unwrap().len() > 10);
    let nominal = get(app, &replay).await.json();
    assert!(nominal.get("scenario").is_none());
    let scene = get(app, &format!("/api/studies/{id}/evaluations/{eid}/scene?prefix=/replay&scenarios=lab&count=4&seed=1&scenario={worst}")).await;
    assert_eq!(scene.status, StatusCode::OK, "{}", scene.text());
    assert!(scene.body.len() > 1000);

    for (query, field) in [
        ("scenarios=lab&count=4&seed=1&scenario=4", "scenario"),
        ("scenarios=lab&count=4&seed=1&scenario=x", "scenario"),
        ("scenarios=lab&count=0&scenario=0", "count"),
        ("scenarios=../lab.toml&count=4&scenario=0", "scenarios"),
        ("scenarios=lab&count=4", "scenario"),
    ] {
        let r = get(app, &format!("{replay}?{query}")).await;
        assert_eq!(
            r.status,
            StatusCode::UNPROCESSABLE_ENTITY,
            "{query}: {}",
            r.text()
        );
        assert_eq!(r.json()["field"], field, "{query}: {}", r.text());
    }

    // The stored tests of the evaluation: this one, with its set, draw and statistics.
    let listed = get(app, &format!("{stress}-results")).await;
    assert_eq!(listed.status, StatusCode::OK, "{}", listed.text());
    let listed = listed.json();
    let only = match listed.as_array().map(Vec::as_slice) {
        Some([one]) => one.clone(),
        _ => panic!("one stored stress test: {listed}"),
    };
    assert_eq!(only["set"], result["set"]);
    assert_eq!(
        (only["alpha"].as_f64(), only["jet"].clone()),
        (Some(DEFAULT_ALPHA), result["jet"].clone())
    );
    let st = &result["statistics"];
    for key in [
        "scenarios",
        "flown",
        "failure_probability",
        "objectives",
        "worst",
    ] {
        assert_eq!(only["summary"][key], st[key], "summary {key}");
    }
    assert!(
        only["created_at"].as_str().unwrap().ends_with('Z'),
        "{only}"
    );
    let other = evaluations
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["evaluation_id"].as_i64().unwrap())
        .find(|&e| e != eid)
        .unwrap();
    let none = get(
        app,
        &format!("/api/studies/{id}/evaluations/{other}/stress-results"),
    )
    .await;
    assert_eq!((none.status, none.json()), (StatusCode::OK, json!([])));
    for (uri, status, field) in [
        (
            format!("/api/studies/999/evaluations/{eid}/stress-results"),
            StatusCode::NOT_FOUND,
            Some("id"),
        ),
        (
            format!("/api/studies/{id}/evaluations/99999/stress-results"),
            StatusCode::NOT_FOUND,
            Some("evaluation_id"),
        ),
        (
            format!("/api/studies/x/evaluations/{eid}/stress-results"),
            StatusCode::BAD_REQUEST,
            None,
        ),
    ] {
        let r = get(app, &uri).await;
        assert_eq!(r.status, status, "{uri}: {}", r.text());
        if let Some(field) = field {
            assert_eq!(r.json()["field"], field, "{uri}");
        }
    }

    // A restarted server on the same database has nothing in memory, and a `GET` never starts
    // a test: answered done (no `POST` first) with the same result, it came from the database.
    state.manager.shutdown();
    drop(router);
    drop(state);
    let common::TestServer { app: restarted, .. } = common::server(dir.path()).start();
    let r = get(
        &restarted,
        &format!("{stress}?scenarios=lab&count=4&seed=1"),
    )
    .await;
    assert_eq!(r.status, StatusCode::OK, "{}", r.text());
    let v = r.json();
    assert_eq!(
        (v["state"].as_str(), v["stored"].as_bool()),
        (Some("done"), Some(true))
    );
    assert_eq!(v["result"], *result, "the stored result, bit for bit");
    let r = post(
        &restarted,
        &stress,
        json!({"scenarios": "lab", "count": 4, "seed": 1}),
    )
    .await;
    assert_eq!(
        (r.status, r.json()["stored"].as_bool()),
        (StatusCode::OK, Some(true))
    );
    let r = get(
        &restarted,
        &format!("{stress}?scenarios=lab&count=4&seed=2"),
    )
    .await;
    assert_eq!(
        r.status,
        StatusCode::NOT_FOUND,
        "another draw was never run: {}",
        r.text()
    );
}

/// `serve --scenarios NAME=FILE`: a good file is offered under its name beside `lab`; a bad
/// file, a missing one, a bad or taken name stop the server with an error naming it.
#[test]
fn scenario_sets_are_checked_when_the_server_starts() {
    use jc_web::scenario_sets::ScenarioSets;
    let dir = tempfile::tempdir().unwrap();
    let good = dir.path().join("calm.toml");
    let lab_text =
        jc_study::scenarios::set::LAB_TOML.replacen("name = \"lab\"", "name = \"calm\"", 1);
    std::fs::write(&good, &lab_text).unwrap();
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "[uncertainty.sunshine]\nmin = 0\nmax = 1\n").unwrap();
    let sets = ScenarioSets::load(vec![("calm".into(), good.display().to_string())]).unwrap();
    assert_eq!(sets.names(), ["calm", "lab"]);
    let items = sets.items(false);
    assert_eq!(
        items[0].hash,
        ScenarioSet::load(good.to_str().unwrap()).unwrap().hash()
    );
    let err = |name: &str, file: &std::path::Path| {
        ScenarioSets::load(vec![(name.into(), file.display().to_string())]).unwrap_err()
    };
    assert!(
        err("bad", &bad).starts_with("scenario set bad: "),
        "{}",
        err("bad", &bad)
    );
    let missing = dir.path().join("none.toml");
    assert!(
        err("none", &missing).contains("no such file"),
        "{}",
        err("none", &missing)
    );
    assert!(
        err("lab", &good).contains("given twice"),
        "{}",
        err("lab", &good)
    );
    assert!(
        err("a/b", &good).contains("must be 1-64"),
        "{}",
        err("a/b", &good)
    );
}
