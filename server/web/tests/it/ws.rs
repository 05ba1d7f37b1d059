//! The WebSocket event stream on a real listener: a short study's evaluation events carry the
//! stored values, a stop shows as a `stopped` state event, a shutdown closes the stream, and
//! cross-origin or unknown-study upgrades are refused.

use std::sync::Arc;
use std::time::Duration;

use axum::Router;
use axum::http::{Method, StatusCode};
use futures_util::StreamExt;
use jc_store::Store;
use serde_json::{Value, json};
use tokio_tungstenite::tungstenite::client::IntoClientRequest;
use tokio_tungstenite::tungstenite::{Error as WsError, Message};

use crate::common;

async fn call(app: &Router, method: Method, uri: &str, body: Option<Value>) -> (StatusCode, Value) {
    let reply = common::call(app, method, uri, body.as_ref()).await;
    (reply.status, reply.json_or_null())
}

type Socket =
    tokio_tungstenite::WebSocketStream<tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>>;

/// The next JSON message (panics on timeout or a closed stream).
async fn next_json(socket: &mut Socket) -> Value {
    loop {
        let message = tokio::time::timeout(Duration::from_secs(60), socket.next())
            .await
            .expect("no event within 60 s")
            .expect("stream ended")
            .expect("WebSocket error");
        match message {
            Message::Text(text) => return serde_json::from_str(&text).unwrap(),
            Message::Ping(_) | Message::Pong(_) => {}
            other => panic!("unexpected message {other:?}"),
        }
    }
}

fn f64_bits(v: &Value) -> Option<u64> {
    v.as_f64().map(f64::to_bits)
}

#[tokio::test(flavor = "multi_thread")]
async fn a_study_streams_its_evaluations_and_its_stop() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("studies.db");
    let common::TestServer { state, app } = common::server(dir.path()).start();
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    tokio::spawn(axum::serve(listener, app.clone()).into_future());

    // Refused upgrades: unknown study, foreign origin.
    match tokio_tungstenite::connect_async(format!("ws://{addr}/api/studies/7/events")).await {
        Err(WsError::Http(r)) => assert_eq!(r.status(), StatusCode::NOT_FOUND),
        other => panic!("unknown study: {other:?}"),
    }
    // Behind the closed gate the study waits for the test: it flies two evaluations when let
    // through, then waits again, so the stop comes before the end whatever the pace.
    state.manager.close_gate();
    let (status, created) = call(
        &app,
        Method::POST,
        "/api/studies",
        Some(json!({
        "preset": "paper-50", "k": 3, "population": 4, "generations": 1,
        "design_count": 50, "track": "short"})),
    )
    .await;
    assert_eq!(status, StatusCode::CREATED, "{created}");
    let id = created["id"].as_i64().unwrap();
    let url = format!("ws://{addr}/api/studies/{id}/events");
    let mut foreign = url.as_str().into_client_request().unwrap();
    foreign
        .headers_mut()
        .insert("Origin", "http://evil.example".parse().unwrap());
    match tokio_tungstenite::connect_async(foreign).await {
        Err(WsError::Http(r)) => assert_eq!(r.status(), StatusCode::FORBIDDEN),
        other => panic!("foreign origin: {other:?}"),
    }
    let mut own = url.as_str().into_client_request().unwrap();
    own.headers_mut()
        .insert("Origin", format!("http://{addr}").parse().unwrap());
    let (mut socket, _) = tokio_tungstenite::connect_async(own).await.unwrap();

    // State first.
    let first = next_json(&mut socket).await;
    assert_eq!(first["type"], "state", "{first}");
    assert_eq!(first["study"], id);
    assert_eq!(first["evaluations_total"], 8);
    assert!(
        first["state"] == "queued" || first["state"] == "running",
        "{first}"
    );
    let done_at_connect = first["evaluations_done"].as_u64().unwrap();
    state.manager.let_through(2);

    // Two evaluations, then stop; then everything up to the stopped state.
    let mut evaluations: Vec<Value> = Vec::new();
    let mut generations: Vec<Value> = Vec::new();
    let mut stop_sent = false;
    let stopped = loop {
        let m = next_json(&mut socket).await;
        match m["type"].as_str().unwrap() {
            "evaluation" => {
                assert_eq!(m["evaluations_total"], 8);
                evaluations.push(m);
            }
            "generation" => generations.push(m),
            "state" if m["state"] == "stopped" => break m,
            "state" => assert!(m["state"] == "running" || m["state"] == "queued", "{m}"),
            other => panic!("unknown event type {other}: {m}"),
        }
        if evaluations.len() == 2 && !stop_sent {
            let (status, reply) =
                call(&app, Method::POST, &format!("/api/studies/{id}/stop"), None).await;
            assert_eq!(status, StatusCode::ACCEPTED, "{reply}");
            stop_sent = true;
        }
    };
    assert!(stop_sent, "the study ended before two evaluations arrived");
    // Progress counts up by one per evaluation.
    let counts: Vec<u64> = evaluations
        .iter()
        .map(|m| m["evaluations_done"].as_u64().unwrap())
        .collect();
    assert!(counts.windows(2).all(|w| w[1] == w[0] + 1), "{counts:?}");

    // Every event carries the values stored for it.
    let (status, stored) = call(
        &app,
        Method::GET,
        &format!("/api/studies/{id}/evaluations"),
        None,
    )
    .await;
    assert_eq!(status, StatusCode::OK);
    let stored = stored.as_array().unwrap();
    assert!(stored.len() < 8, "stopped before the end");
    assert_eq!(stopped["evaluations_done"], stored.len());
    assert_eq!(stopped["stop_requested"], false);
    assert!(evaluations.len() as u64 >= stored.len() as u64 - done_at_connect);
    for m in &evaluations {
        let e = &m["evaluation"];
        let s = stored
            .iter()
            .find(|s| s["evaluation_id"] == e["evaluation_id"])
            .unwrap_or_else(|| panic!("event for an unstored evaluation: {e}"));
        for key in [
            "generation",
            "index",
            "design_id",
            "cluster",
            "feasible",
            "weights",
            "finished_at",
            "failure_reason",
            "diagnostics",
        ] {
            assert_eq!(e[key], s[key], "{key}");
        }
        for key in ["mse_total_m2", "energy_j", "violation", "wall_s"] {
            assert_eq!(f64_bits(&e[key]), f64_bits(&s[key]), "{key}");
        }
    }
    let store = Store::open_read_only(&db).unwrap();
    let closed = store.generations(id).unwrap();
    assert_eq!(generations.len(), closed.len());
    for (m, g) in generations.iter().zip(&closed) {
        assert_eq!(m["generation"], g.generation);
        assert_eq!(m["generations"], 1);
        assert_eq!(f64_bits(&m["hypervolume"]), Some(g.hypervolume.to_bits()));
        assert_eq!(m["front_size"], g.front_size);
    }

    // A shutdown ends the stream.
    let manager = Arc::clone(&state.manager);
    tokio::task::spawn_blocking(move || manager.shutdown())
        .await
        .unwrap();
    let end = tokio::time::timeout(Duration::from_secs(10), async {
        loop {
            match socket.next().await {
                None | Some(Err(_)) | Some(Ok(Message::Close(_))) => return,
                Some(Ok(_)) => {}
            }
        }
    })
    .await;
    assert!(end.is_ok(), "the stream stayed open after the shutdown");
}
