//! A study of the public iRonCub-Mk3 URDF through the API (copied from ../shared/reference into
//! a temporary package root): the server offers it by name, a study of it survives a server
//! restart, its replay scene carries the model's meshes, and a changed mesh file makes the
//! design endpoints and resume refuse with 409 naming the file; a study left queued whose mesh
//! changed is held by the next server (row untouched, reason in the list) until the file is back.

use std::path::Path;
use std::sync::Arc;
use std::time::Duration;

use axum::Router;
use axum::http::{Method, StatusCode};
use jc_design::{ModelSource, RobotSource, Workbench};
use jc_web::AppState;
use jc_web::robots::Robots;
use serde_json::{Value, json};

use crate::common;

const MESH: &str = "iRonCub-Mk3/iRonCub/meshes/stl/sim_icub3_l_elbow_prosup.stl";

fn server(dir: &Path, robots: Robots) -> (Arc<AppState>, Router) {
    let s = common::server(dir).robots(robots).start();
    (s.state, s.app)
}

async fn call(
    app: &Router,
    method: Method,
    uri: &str,
    body: Option<Value>,
) -> (StatusCode, Vec<u8>) {
    let reply = common::call(app, method, uri, body.as_ref()).await;
    (reply.status, reply.body)
}

async fn json(app: &Router, uri: &str) -> Value {
    let (status, body) = call(app, Method::GET, uri, None).await;
    assert_eq!(
        status,
        StatusCode::OK,
        "{uri}: {}",
        String::from_utf8_lossy(&body)
    );
    serde_json::from_slice(&body).unwrap()
}

async fn wait_for(app: &Router, id: i64, done: impl Fn(&Value) -> bool) -> Value {
    common::wait_for(app, id, Duration::from_secs(240), done).await
}

#[tokio::test(flavor = "multi_thread")]
async fn a_urdf_study_through_the_api() {
    let dir = tempfile::tempdir().unwrap();
    let models = dir.path().join("models");
    let urdf = jc_testkit::copy_reference_model(&models);
    let bench = Workbench::build(&RobotSource {
        model: ModelSource::Urdf {
            path: urdf,
            package_root: Some(models.clone()),
        },
        variation: None,
    })
    .unwrap();
    let robots = || Robots::new(vec![("mk3".into(), bench.clone())]).unwrap();
    let (state, app) = server(dir.path(), robots());

    let list = json(&app, "/api/robots").await;
    assert_eq!(list.as_array().unwrap().len(), 2, "{list}");
    assert_eq!(list[1]["name"], "mk3");
    assert_eq!(list[1]["meshes"], 41);
    // Unknown names are refused by field; paths are never read.
    let mut body = json!({"preset": "paper-50", "k": 3, "population": 4, "generations": 1,
                          "design_count": 50, "track": "short", "robot": "/etc/passwd"});
    let (status, reply) = call(&app, Method::POST, "/api/studies", Some(body.clone())).await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY);
    let reply: Value = serde_json::from_slice(&reply).unwrap();
    assert_eq!(reply["field"], "robot");
    assert!(
        reply["error"].as_str().unwrap().contains("builtin, mk3"),
        "{reply}"
    );

    body["robot"] = json!("mk3");
    let create = body.clone();
    // Held after its first evaluation, so the shutdown comes mid-study whatever the pace.
    state.manager.close_gate();
    state.manager.let_through(1);
    let (status, reply) = call(&app, Method::POST, "/api/studies", Some(body)).await;
    assert_eq!(
        status,
        StatusCode::CREATED,
        "{}",
        String::from_utf8_lossy(&reply)
    );
    let id = serde_json::from_slice::<Value>(&reply).unwrap()["id"]
        .as_i64()
        .unwrap();
    wait_for(&app, id, |s| s["evaluations_done"].as_u64().unwrap() >= 1).await;
    // Shut down mid-study and start a new server on the database: it resumes the study.
    state.manager.shutdown();
    drop((state, app));
    let (state, app) = server(dir.path(), robots());
    let s = wait_for(&app, id, |s| s["state"] == "finished").await;
    assert_eq!(s["evaluations_done"], 8);
    assert!(
        s["robot"].as_str().unwrap().contains("model_stl.urdf"),
        "{s}"
    );

    // The replay scene holds the model's own meshes (one STL per visual).
    let evaluations = json(&app, &format!("/api/studies/{id}/evaluations")).await;
    let e = evaluations
        .as_array()
        .unwrap()
        .iter()
        .find(|e| e["feasible"] == true)
        .or_else(|| evaluations.as_array().unwrap().first())
        .unwrap();
    let eid = e["evaluation_id"].as_i64().unwrap();
    let (status, scene) = call(
        &app,
        Method::GET,
        &format!("/api/studies/{id}/evaluations/{eid}/scene"),
        None,
    )
    .await;
    assert_eq!(status, StatusCode::OK);
    let needle = b"_meshfile_geometry";
    let meshes = scene.windows(needle.len()).filter(|w| w == needle).count();
    assert_eq!(meshes, 41, "one mesh per visual");

    // A changed mesh: the design detail is refused, naming the file.
    let design = e["design_id"].as_u64().unwrap();
    let mesh = models.join(MESH);
    let original = std::fs::read(&mesh).unwrap();
    let mut bytes = original.clone();
    bytes[300] ^= 1;
    std::fs::write(&mesh, &bytes).unwrap();
    let (status, reply) = call(
        &app,
        Method::GET,
        &format!("/api/studies/{id}/designs/{design}"),
        None,
    )
    .await;
    let reply: Value = serde_json::from_slice(&reply).unwrap();
    assert_eq!(status, StatusCode::CONFLICT, "{reply}");
    assert_eq!(reply["field"], "robot");
    assert!(
        reply["error"]
            .as_str()
            .unwrap()
            .contains("sim_icub3_l_elbow_prosup.stl"),
        "{reply}"
    );
    std::fs::write(&mesh, &original).unwrap();

    // A second study, interrupted by a shutdown (held after its first evaluation): its mesh
    // changes before the next start.
    state.manager.close_gate();
    state.manager.let_through(1);
    let (status, reply) = call(&app, Method::POST, "/api/studies", Some(create.clone())).await;
    assert_eq!(
        status,
        StatusCode::CREATED,
        "{}",
        String::from_utf8_lossy(&reply)
    );
    let second = serde_json::from_slice::<Value>(&reply).unwrap()["id"]
        .as_i64()
        .unwrap();
    wait_for(&app, second, |s| {
        s["evaluations_done"].as_u64().unwrap() >= 1
    })
    .await;
    state.manager.shutdown();
    drop((state, app));
    let before = stored(dir.path(), second);
    assert_eq!(before.0, "queued", "a shutdown leaves the study queued");
    std::fs::write(&mesh, &bytes).unwrap();

    // The next server holds it: not failed, not run, the reason in the studies list.
    let (state, app) = server(dir.path(), robots());
    tokio::time::sleep(Duration::from_millis(500)).await;
    let list = json(&app, "/api/studies").await;
    let item = list
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["id"] == second)
        .unwrap();
    assert_eq!(item["state"], "queued", "{item}");
    let detail = json(&app, &format!("/api/studies/{second}")).await;
    assert_eq!(detail["held"], item["held"], "{detail}");
    assert!(
        item["held"]
            .as_str()
            .unwrap()
            .contains("sim_icub3_l_elbow_prosup.stl"),
        "{item}"
    );
    assert_eq!(
        stored(dir.path(), second),
        before,
        "state and rows as they were"
    );

    // Resume is refused with 409 naming the file, and changes nothing.
    let resume = format!("/api/studies/{second}/resume");
    let (status, reply) = call(&app, Method::POST, &resume, None).await;
    let reply: Value = serde_json::from_slice(&reply).unwrap();
    assert_eq!(status, StatusCode::CONFLICT, "{reply}");
    assert_eq!(reply["field"], "robot");
    assert!(
        reply["error"]
            .as_str()
            .unwrap()
            .contains("sim_icub3_l_elbow_prosup.stl"),
        "{reply}"
    );
    tokio::time::sleep(Duration::from_millis(300)).await;
    assert_eq!(
        stored(dir.path(), second),
        before,
        "a refused resume writes nothing"
    );

    // With the file restored the same resume queues it, and it finishes.
    std::fs::write(&mesh, &original).unwrap();
    let (status, reply) = call(&app, Method::POST, &resume, None).await;
    assert_eq!(
        status,
        StatusCode::ACCEPTED,
        "{}",
        String::from_utf8_lossy(&reply)
    );
    let s = wait_for(&app, second, |s| s["state"] == "finished").await;
    assert_eq!(s["evaluations_done"], 8);
    assert!(s.get("held").is_some_and(Value::is_null), "{s}");
    state.manager.shutdown();
}

/// A study's stored state and evaluation count, read from the database directly.
fn stored(dir: &Path, id: i64) -> (String, usize) {
    let store = jc_store::Store::open_read_only(&dir.join("studies.db")).unwrap();
    let study = store.study(id).unwrap();
    (
        study.state.to_string(),
        store.progress(id).unwrap().evaluations,
    )
}
