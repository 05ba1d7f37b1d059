//! `GET /api/surveys/{id}` and the survey page on the real router: a survey flown with a cheap
//! evaluator linear in the design parameters (so its SRC fit is exact, R² = 1), next to a
//! co-design study, which is not a survey (404), and malformed or unknown ids (400, 404).

use std::sync::atomic::AtomicBool;

use axum::http::{Method, StatusCode};
use jc_design::Workbench;
use jc_store::{RunnerLock, Store, StudyState};
use jc_study::{
    Candidate, Evaluated, Evaluator, Outcome, Overrides, Preset, StudyConfig, create_study,
    run_study,
};
use serde_json::Value;

use crate::common;

/// Objectives exactly linear in the 8 parameters (and positive over the design space).
struct Linear;

impl Evaluator for Linear {
    fn evaluate(&self, c: &Candidate) -> Evaluated {
        let p = c.params.values();
        let mse = 1.0 + 0.02 * p[0] + 0.001 * p[4] - 0.0005 * p[7];
        let e = 1000.0 + 3.0 * p[0] - 0.5 * p[1] + 0.2 * p[5];
        Outcome::feasible(mse, e).into()
    }
}

async fn get(app: &axum::Router, uri: &str) -> (StatusCode, Vec<u8>) {
    let reply = common::call(app, Method::GET, uri, None).await;
    (reply.status, reply.body)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn survey_route_and_page() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("studies.db");
    {
        let mut store = Store::open(&db).unwrap();
        let lock = RunnerLock::acquire(&db).unwrap();
        let robot = Workbench::builtin();
        let overrides = Overrides {
            k: Some(4),
            design_count: Some(40),
            track: Some("short".into()),
            seed: Some(2),
            ..Overrides::default()
        };
        let survey =
            StudyConfig::survey(&overrides, [1.0, 2.0, 1.0, 1.0, 0.5, 1.0, 1.0, 1.0]).unwrap();
        let id = create_study(&mut store, &survey, &robot).unwrap();
        assert_eq!(id, 1);
        let outcome = run_study(
            &mut store,
            &lock,
            id,
            &Linear,
            &AtomicBool::new(false),
            &mut |_: &jc_study::Event| {},
        )
        .unwrap();
        assert_eq!(outcome, jc_study::RunOutcome::Finished);
        // A co-design study, stopped so that the server leaves it alone.
        let study = StudyConfig::from_preset(
            Preset::Paper50,
            &Overrides {
                k: Some(3),
                population: Some(4),
                generations: Some(1),
                design_count: Some(50),
                track: Some("short".into()),
                ..Overrides::default()
            },
        )
        .unwrap();
        let other = create_study(&mut store, &study, &robot).unwrap();
        store.set_state(other, StudyState::Stopped, None).unwrap();
    }
    let app = common::server(dir.path()).start().app;

    let (status, body) = get(&app, "/api/surveys/1").await;
    assert_eq!(status, StatusCode::OK, "{}", String::from_utf8_lossy(&body));
    let report: Value = serde_json::from_slice(&body).unwrap();
    assert_eq!(report["state"], "finished");
    assert_eq!(report["weights"][1], 2.0);
    let flights = report["flights"].as_array().unwrap();
    assert_eq!(flights.len(), 40);
    assert_eq!(
        flights
            .iter()
            .filter(|f| f["representative"] == true)
            .count(),
        4
    );
    let stats = &report["statistics"];
    assert_eq!(stats["feasible"], 40);
    assert_eq!(stats["clusters"].as_array().unwrap().len(), 4);
    for m in stats["main_effects"].as_array().unwrap().iter().take(2) {
        // Exactly linear responses: the least-squares fit is exact.
        let r2 = m["r_squared"].as_f64().unwrap();
        assert!((r2 - 1.0).abs() < 1e-12, "{m}");
        assert_eq!(m["parameters"].as_array().unwrap().len(), 8);
    }
    // MSE does not depend on jet_offset_mm (parameter 2): its SRC is 0 up to rounding.
    let offset = stats["main_effects"][0]["parameters"][1]["src"]
        .as_f64()
        .unwrap();
    assert!(offset.abs() < 1e-9, "{offset}");

    let (status, body) = get(&app, "/api/surveys/2").await;
    assert_eq!(status, StatusCode::NOT_FOUND);
    let e: Value = serde_json::from_slice(&body).unwrap();
    assert!(
        e["error"].as_str().unwrap().contains("not a design survey"),
        "{e}"
    );
    assert_eq!(get(&app, "/api/surveys/99").await.0, StatusCode::NOT_FOUND);
    assert_eq!(
        get(&app, "/api/surveys/abc").await.0,
        StatusCode::BAD_REQUEST
    );
    assert_eq!(get(&app, "/api/surveys/0").await.0, StatusCode::BAD_REQUEST);

    let (status, body) = get(&app, "/surveys/1").await;
    assert_eq!(status, StatusCode::OK);
    let html = String::from_utf8_lossy(&body);
    assert!(
        html.contains("survey.js") && html.contains("effects-table"),
        "{html}"
    );
    assert_eq!(get(&app, "/surveys/2").await.0, StatusCode::NOT_FOUND);
    let (status, body) = get(&app, "/studies/1").await;
    assert_eq!(status, StatusCode::OK);
    assert!(String::from_utf8_lossy(&body).contains("/surveys/1"));
}
