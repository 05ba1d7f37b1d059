//! `GET /api/studies/{id}/pick` on the real router: a study flown with a cheap evaluator whose
//! every evaluation lies on one kinked front, picked by each method and checked against
//! `jc_optimize::decision` on the front `GET /api/studies/{id}/front` serves; an empty front;
//! and every bad parameter (4xx naming it).

use std::sync::atomic::AtomicBool;

use axum::http::{Method, StatusCode};
use jc_design::Workbench;
use jc_optimize::decision::{compromise, high_tradeoffs, pseudo_weight_pick, pseudo_weights};
use jc_store::{RunnerLock, Store, StudyState};
use jc_study::{
    Candidate, Evaluated, Evaluator, Outcome, Overrides, Preset, StudyConfig, create_study,
    run_study,
};
use serde_json::Value;

use crate::common::{call, server};

/// Both objectives follow t ∈ [0, 1], the first weight gene mapped linearly: MSE_total = t
/// grows, E falls along two straight pieces meeting at t = 0.2. Distinct genes are all
/// mutually non-dominated, so the whole study is its front.
struct Kinked;

impl Evaluator for Kinked {
    fn evaluate(&self, c: &Candidate) -> Evaluated {
        let t = (c.weights.0[0].log10() + 1.0) / 2.0;
        let e = if t <= 0.2 {
            1.0 - 4.0 * t
        } else {
            0.2 - 0.25 * (t - 0.2)
        };
        Outcome::feasible(t, e).into()
    }
}

async fn get(app: &axum::Router, uri: &str) -> (StatusCode, Value) {
    let reply = call(app, Method::GET, uri, None).await;
    (reply.status, reply.json())
}

fn ids(v: &Value) -> Vec<i64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|e| e["evaluation_id"].as_i64().unwrap())
        .collect()
}

fn small(generations: usize) -> StudyConfig {
    StudyConfig::from_preset(
        Preset::Paper50,
        &Overrides {
            k: Some(3),
            population: Some(4),
            generations: Some(generations),
            design_count: Some(50),
            track: Some("short".into()),
            ..Overrides::default()
        },
    )
    .unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn pick_route_answers_as_the_decision_rules_on_the_front() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("studies.db");
    {
        let mut store = Store::open(&db).unwrap();
        let lock = RunnerLock::acquire(&db).unwrap();
        let robot = Workbench::builtin();
        let id = create_study(&mut store, &small(2), &robot).unwrap();
        let outcome = run_study(
            &mut store,
            &lock,
            id,
            &Kinked,
            &AtomicBool::new(false),
            &mut |_: &jc_study::Event| {},
        )
        .unwrap();
        assert_eq!(outcome, jc_study::RunOutcome::Finished);
        // A second study never run: no evaluation, no front. Stopped, so the server leaves it be.
        let empty = create_study(&mut store, &small(1), &robot).unwrap();
        store.set_state(empty, StudyState::Stopped, None).unwrap();
    }
    let app = server(dir.path()).start().app;

    let (status, front) = get(&app, "/api/studies/1/front").await;
    assert_eq!(status, StatusCode::OK);
    let front_ids = ids(&front);
    assert!(front_ids.len() >= 6, "{front}");
    let points: Vec<Vec<f64>> = front
        .as_array()
        .unwrap()
        .iter()
        .map(|e| {
            vec![
                e["mse_total_m2"].as_f64().unwrap(),
                e["energy_j"].as_f64().unwrap(),
            ]
        })
        .collect();
    // The seeded study has a point on each piece next to the kink: a knee to find.
    assert!(
        !high_tradeoffs(&points).unwrap().knees.is_empty(),
        "{points:?}"
    );
    let chosen = |k: Vec<usize>| k.into_iter().map(|i| front_ids[i]).collect::<Vec<_>>();

    for (query, expected) in [
        (
            "method=knee",
            chosen(high_tradeoffs(&points).unwrap().knees),
        ),
        (
            "method=compromise&weights=0.7,0.3",
            chosen(
                compromise(&points, &[0.7, 0.3])
                    .unwrap()
                    .into_iter()
                    .collect(),
            ),
        ),
        // Weights default to equal ones.
        (
            "method=pseudo-weights",
            chosen(
                pseudo_weight_pick(&points, &[0.5, 0.5])
                    .unwrap()
                    .into_iter()
                    .collect(),
            ),
        ),
        (
            "method=pseudo-weights&weights=2,8",
            chosen(
                pseudo_weight_pick(&points, &[0.2, 0.8])
                    .unwrap()
                    .into_iter()
                    .collect(),
            ),
        ),
    ] {
        let (status, report) = get(&app, &format!("/api/studies/1/pick?{query}")).await;
        assert_eq!(status, StatusCode::OK, "{query}: {report}");
        assert_eq!(ids(&report["picked"]), expected, "{query}: {report}");
        assert_eq!(ids(&report["front"]), front_ids, "{query}");
        let flagged: Vec<i64> = report["front"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|p| p["picked"] == true)
            .map(|p| p["evaluation_id"].as_i64().unwrap())
            .collect();
        assert_eq!(flagged, expected, "{query}");
        assert_eq!(
            report["message"].is_null(),
            !expected.is_empty(),
            "{query}: {report}"
        );
    }
    // Every row carries its pseudo-weights, trade-off and knee flag whatever the method.
    let (_, report) = get(&app, "/api/studies/1/pick?method=compromise&weights=1,0").await;
    assert_eq!(report["weights"], serde_json::json!([1.0, 0.0]));
    let reading = high_tradeoffs(&points).unwrap();
    for (i, (row, pw)) in report["front"]
        .as_array()
        .unwrap()
        .iter()
        .zip(pseudo_weights(&points).unwrap())
        .enumerate()
    {
        assert_eq!(row["pseudo_weights"], serde_json::json!(pw), "row {i}");
        assert_eq!(row["tradeoff"].as_f64(), reading.tradeoffs[i], "row {i}");
        assert_eq!(row["knee"], reading.knees.contains(&i), "row {i}");
        assert!(row["asf"].is_f64(), "row {i}");
    }
    // Weight 1 on MSE_total alone: the lowest-MSE point.
    assert_eq!(ids(&report["picked"]), vec![front_ids[0]]);

    // An empty front: nothing picked, said in a sentence, not an error.
    let (status, report) = get(&app, "/api/studies/2/pick?method=compromise").await;
    assert_eq!(status, StatusCode::OK, "{report}");
    assert_eq!(report["picked"], serde_json::json!([]));
    assert!(
        report["message"]
            .as_str()
            .unwrap()
            .contains("no feasible evaluation"),
        "{report}"
    );

    for (uri, status, field, words) in [
        ("/api/studies/1/pick", 422, "method", "method is required"),
        (
            "/api/studies/1/pick?method=kne",
            422,
            "method",
            "unknown method",
        ),
        (
            "/api/studies/1/pick?method=compromise&weights=1",
            422,
            "weights",
            "one per objective",
        ),
        (
            "/api/studies/1/pick?method=compromise&weights=a,b",
            422,
            "weights",
            "'a' is not a number",
        ),
        (
            "/api/studies/1/pick?method=compromise&weights=0,0",
            422,
            "weights",
            "all are 0",
        ),
        (
            "/api/studies/1/pick?method=compromise&weights=-1,2",
            422,
            "weights",
            "-1 is not a finite number",
        ),
        (
            "/api/studies/1/pick?method=pseudo-weights&weights=inf,1",
            422,
            "weights",
            "inf is not a finite",
        ),
        (
            "/api/studies/1/pick?method=knee&weights=1,1",
            422,
            "weights",
            "knee takes no weights",
        ),
        (
            "/api/studies/1/pick?method=knee&nadir=1",
            400,
            "nadir",
            "unknown query parameter",
        ),
        ("/api/studies/0/pick?method=knee", 400, "id", "not an id"),
    ] {
        let (got, body) = get(&app, uri).await;
        assert_eq!(got.as_u16(), status, "{uri}: {body}");
        assert_eq!(body["field"], field, "{uri}: {body}");
        assert!(
            body["error"].as_str().unwrap().contains(words),
            "{uri}: {body}"
        );
    }
    let (got, body) = get(&app, "/api/studies/99/pick?method=knee").await;
    assert_eq!(got, StatusCode::NOT_FOUND, "{body}");
}
