//! `GET /api/studies/{id}/evaluations/{eid}/bundle` on a real small study (3 representatives
//! of 50 designs, population 4, one generation on `short`, seed 3): a tar download with its
//! headers, the very bytes `jetcodesign study bundle` writes (both call `jc_study::bundle`),
//! members as the bundle layout of docs/api.md lists them, the stored objectives in
//! `refly.json` bit for bit; an infeasible evaluation bundles too; unknown ids are JSON 404s.
//! A robust study's evaluation downloads with its scenario set, its stored per-scenario
//! outcomes and one re-fly per scenario.
//! That the unpacked bundle re-flies exactly is checked on the binary (tests/it/cli_study_bundle.rs
//! and the browser test).

use std::collections::BTreeSet;
use std::io::Read;
use std::time::Duration;

use axum::body::Body;
use axum::http::{Method, StatusCode, header};
use jc_store::Store;
use serde_json::{Value, json};

use crate::common::{self, request, send, wait_for};

/// (path, bytes) of every member of a tar archive, in order.
fn members(bytes: &[u8]) -> Vec<(String, Vec<u8>)> {
    let mut archive = tar::Archive::new(bytes);
    archive
        .entries()
        .unwrap()
        .map(|e| {
            let mut e = e.unwrap();
            let path = e.path().unwrap().display().to_string();
            let mut data = Vec::new();
            e.read_to_end(&mut data).unwrap();
            (path, data)
        })
        .collect()
}

fn member<'a>(files: &'a [(String, Vec<u8>)], name: &str) -> &'a [u8] {
    files
        .iter()
        .find(|(p, _)| p.split_once('/').map(|(_, rest)| rest) == Some(name))
        .map(|(_, d)| d.as_slice())
        .unwrap_or_else(|| panic!("{name} is not in the bundle"))
}

#[tokio::test(flavor = "multi_thread")]
async fn an_evaluation_downloads_as_its_bundle() {
    let dir = tempfile::tempdir().unwrap();
    let common::TestServer { state, app } = common::server(dir.path()).start();
    let app = &app;
    let body = json!({"preset": "paper-50", "k": 3, "population": 4, "generations": 1,
        "design_count": 50, "track": "short", "seed": 3});
    let created = send(
        app,
        request(Method::POST, "/api/studies")
            .header(header::CONTENT_TYPE, "application/json")
            .body(Body::from(body.to_string()))
            .unwrap(),
    )
    .await;
    assert_eq!(created.status, StatusCode::CREATED, "{}", created.text());
    let id = created.json()["id"].as_i64().unwrap();
    wait_for(app, id, Duration::from_secs(240), |s| {
        s["state"] == "finished"
    })
    .await;
    let get = |uri: String| async move {
        send(app, request(Method::GET, &uri).body(Body::empty()).unwrap()).await
    };
    let evaluations = get(format!("/api/studies/{id}/evaluations")).await.json();
    let evaluations = evaluations.as_array().unwrap();
    assert_eq!(evaluations.len(), 8);
    let on_front = evaluations
        .iter()
        .find(|e| e["on_front"] == true)
        .expect("a front point");
    let infeasible = evaluations
        .iter()
        .find(|e| e["feasible"] == false && e["pruned"].is_null())
        .expect("seed 3's study has an infeasible flight");

    for e in [on_front, infeasible] {
        let eid = e["evaluation_id"].as_i64().unwrap();
        let r = get(format!("/api/studies/{id}/evaluations/{eid}/bundle")).await;
        assert_eq!(r.status, StatusCode::OK, "{}", r.text());
        assert_eq!(r.headers[header::CONTENT_TYPE], "application/x-tar");
        assert_eq!(
            r.headers[header::CONTENT_DISPOSITION],
            format!("attachment; filename=\"study-{id}-evaluation-{eid}.tar\"").as_str()
        );
        // The command line's bundle: the same library call on the same database, same bytes.
        let store = Store::open_read_only(&state.db_path).unwrap();
        let cli = jc_study::bundle::bundle(&store, id, eid).unwrap();
        assert!(!cli.log_flown, "the download stored the replay log");
        assert!(
            r.body == cli.bytes,
            "the download and the CLI's bundle differ"
        );
        let files = members(&r.body);
        let folder = format!("study-{id}-evaluation-{eid}");
        let names: Vec<&str> = files
            .iter()
            .map(|(p, _)| {
                p.strip_prefix(&format!("{folder}/"))
                    .unwrap_or_else(|| panic!("{p} is outside {folder}/"))
            })
            .collect();
        assert_eq!(names, cli.members);
        for name in [
            "README.md",
            "refly.json",
            "evaluation.json",
            "designs.json",
            "weights.json",
            "mpc-weights.json",
            "track.json",
            "options.json",
            "robot-record.json",
            "variation.toml",
            "log.json",
            "model/robot.urdf",
            "model/robot.xml",
        ] {
            assert!(names.contains(&name), "{name} missing from {names:?}");
        }
        // The URDF names exactly the bundle's meshes.
        let urdf = String::from_utf8_lossy(member(&files, "model/robot.urdf")).into_owned();
        let named: BTreeSet<&str> = urdf
            .split("<mesh filename=\"")
            .skip(1)
            .filter_map(|s| s.split('"').next())
            .collect();
        let meshes: BTreeSet<&str> = names
            .iter()
            .filter(|n| n.ends_with(".stl"))
            .map(|n| &n["model/".len()..])
            .collect();
        assert!(!meshes.is_empty());
        assert_eq!(named, meshes);
        // The stored objectives and weights, bit for bit.
        let refly: Value = serde_json::from_slice(member(&files, "refly.json")).unwrap();
        let expected = &refly["expected"];
        assert_eq!(expected["feasible"], e["feasible"]);
        for key in ["mse_total_m2", "energy_j"] {
            match e[key].as_f64() {
                Some(v) => {
                    assert_eq!(
                        expected[key].as_f64().unwrap().to_bits(),
                        v.to_bits(),
                        "{key}"
                    );
                    assert_eq!(
                        expected[format!("{key}_bits")],
                        format!("{:#018x}", v.to_bits()),
                        "{key}"
                    );
                }
                None => assert!(expected[key].is_null(), "{key}"),
            }
        }
        let weights: Value = serde_json::from_slice(member(&files, "weights.json")).unwrap();
        assert_eq!(weights, e["weights"]);
        let readme = String::from_utf8_lossy(member(&files, "README.md")).into_owned();
        assert!(
            readme.contains(refly["command_line"].as_str().unwrap()),
            "{readme}"
        );
        if e["feasible"] == false {
            assert!(readme.contains("An infeasible flight: "), "{readme}");
            assert!(
                readme.contains(e["failure_reason"].as_str().unwrap()),
                "{readme}"
            );
        } else {
            assert!(readme.contains("on the study's Pareto front"), "{readme}");
        }
    }

    // Unknown ids are 404s naming the id; malformed ones 400s.
    get(format!("/api/studies/99/evaluations/1/bundle"))
        .await
        .error(StatusCode::NOT_FOUND, Some("id"));
    get(format!("/api/studies/{id}/evaluations/999/bundle"))
        .await
        .error(StatusCode::NOT_FOUND, Some("evaluation_id"));
    get(format!("/api/studies/{id}/evaluations/0/bundle"))
        .await
        .error(StatusCode::BAD_REQUEST, Some("evaluation_id"));
}

/// A robust study's evaluation (2 scenarios of the built-in `lab`, half allowed to fail)
/// downloads as its bundle too: the library's bytes, with the built-in set's text as
/// `scenarios.toml`, `robust.json` holding the stored outcomes the evaluation route lists, and
/// one re-fly per scenario in `refly.json` expecting its stored outcome bit for bit.
#[tokio::test(flavor = "multi_thread")]
async fn a_robust_evaluation_downloads_as_its_bundle() {
    let dir = tempfile::tempdir().unwrap();
    let common::TestServer { state, app } = common::server(dir.path()).start();
    let app = &app;
    let body = json!({"preset": "paper-50", "k": 3, "population": 4, "generations": 1,
        "design_count": 50, "track": "short", "seed": 3, "robust": "mean", "scenarios": "lab",
        "scenario_count": 2, "scenario_seed": 7, "max_failure": 0.5});
    let created = send(
        app,
        request(Method::POST, "/api/studies")
            .header(header::CONTENT_TYPE, "application/json")
            .body(Body::from(body.to_string()))
            .unwrap(),
    )
    .await;
    assert_eq!(created.status, StatusCode::CREATED, "{}", created.text());
    let id = created.json()["id"].as_i64().unwrap();
    wait_for(app, id, Duration::from_secs(240), |s| {
        s["state"] == "finished"
    })
    .await;
    let get = |uri: String| async move {
        send(app, request(Method::GET, &uri).body(Body::empty()).unwrap()).await
    };
    let evaluations = get(format!("/api/studies/{id}/evaluations")).await.json();
    let feasible = evaluations
        .as_array()
        .unwrap()
        .iter()
        .find(|e| e["feasible"] == true)
        .expect("a feasible robust evaluation");
    let eid = feasible["evaluation_id"].as_i64().unwrap();
    let e = get(format!("/api/studies/{id}/evaluations/{eid}")).await;
    assert_eq!(e.status, StatusCode::OK, "{}", e.text());
    let e = e.json();
    let stored = e["scenarios"].as_array().expect("the stored scenarios");
    assert_eq!(stored.len(), 2, "{e}");

    let r = get(format!("/api/studies/{id}/evaluations/{eid}/bundle")).await;
    assert_eq!(r.status, StatusCode::OK, "{}", r.text());
    assert_eq!(r.headers[header::CONTENT_TYPE], "application/x-tar");
    let store = Store::open_read_only(&state.db_path).unwrap();
    let cli = jc_study::bundle::bundle(&store, id, eid).unwrap();
    assert!(
        r.body == cli.bytes,
        "the download and the CLI's bundle differ"
    );
    let files = members(&r.body);
    assert!(member(&files, "scenarios.toml") == jc_study::scenarios::set::LAB_TOML.as_bytes());
    let robust: Value = serde_json::from_slice(member(&files, "robust.json")).unwrap();
    assert_eq!(robust["scenarios"], "lab");
    assert_eq!(robust["scenario_count"], 2);
    assert_eq!(robust["scenario_seed"], 7);
    assert_eq!(robust["statistic"], "mean");
    assert_eq!(robust["max_failure"], 0.5);
    assert_eq!(&robust["outcomes"], &e["scenarios"]);
    let refly: Value = serde_json::from_slice(member(&files, "refly.json")).unwrap();
    let scenarios = refly["robust"]["scenarios"].as_array().unwrap();
    assert_eq!(scenarios.len(), 2);
    for (k, (sc, want)) in scenarios.iter().zip(stored).enumerate() {
        let args = sc["args"].as_array().unwrap();
        let tail: Vec<&str> = args[args.len() - 9..]
            .iter()
            .map(|a| a.as_str().unwrap())
            .collect();
        let k_arg = k.to_string();
        assert_eq!(
            tail,
            [
                "--scenarios",
                "scenarios.toml",
                "--scenario-count",
                "2",
                "--scenario-seed",
                "7",
                "--scenario",
                k_arg.as_str(),
                "--json"
            ]
        );
        assert_eq!(sc["expected"]["feasible"], want["feasible"]);
        if let Some(o) = want["objectives"].as_array() {
            for (key, v) in ["mse_total_m2", "energy_j"].iter().zip(o) {
                assert_eq!(
                    sc["expected"][*key].as_f64().unwrap().to_bits(),
                    v.as_f64().unwrap().to_bits(),
                    "scenario {k} {key}"
                );
            }
        }
    }
    let readme = String::from_utf8_lossy(member(&files, "README.md")).into_owned();
    assert!(readme.contains("## Robust objectives"), "{readme}");
    assert!(
        readme.contains("### Nominal re-fly (the ideal world)"),
        "{readme}"
    );
}
