//! Integration tests of `jetcodesign evaluate` (the real binary): batch in, results out in input
//! order, the same whatever the thread count, clear errors for bad requests.

use jc_flight::Timings;
use jc_testkit::{Cli, TrackFile};
use serde_json::Value;

const BIN: &str = env!("CARGO_BIN_EXE_jetcodesign");

/// A 1.2 s hop: up 10 cm and forward 5 cm.
fn hop() -> TrackFile {
    TrackFile::new("hop")
        .waypoint(0.0, [0.0; 3])
        .waypoint(1.2, [0.05, 0.0, 0.1])
}

const BATCH: &str = r#"{"requests": [
  {"label": "nominal", "design": "nominal", "track": "hop.toml"},
  {"label": "stiff", "design": "nominal", "weights": {"w_x": 3, "w_ds": 0.5}, "track": {"file": "hop.toml"}},
  {"design": {"id": 42, "params": {"jet_angle_deg": 4, "jet_offset_mm": 10, "jet_height_mm": 5,
      "forearm_mm": 0, "shoulder_mm": 20, "hip_mm": 0, "ankle_mm": 10, "foot_mm": 30}},
   "track": {"name": "sidestep", "waypoints": [
      {"time_s": 0.0, "position_m": [0, 0, 0], "hover": true},
      {"time_s": 1.0, "position_m": [0, 0.08, 0], "hover": true}]}},
  {"design": {"jet_angle_deg": 2, "jet_offset_mm": 0, "jet_height_mm": 0, "forearm_mm": 5,
      "shoulder_mm": 0, "hip_mm": 10, "ankle_mm": 0, "foot_mm": 0},
   "track": "short", "settings": {"duration_s": 0.6, "mpc_period_ms": 10}},
  {"label": "reference", "design": "nominal", "track": "hop.toml",
   "settings": {"qp": "clarabel", "duration_s": 0.25}}
]}"#;

fn without_timing(mut v: Value) -> Value {
    for r in v["results"].as_array_mut().unwrap() {
        let d = r["diagnostics"].as_object_mut().unwrap();
        for k in Timings::FIELDS {
            assert!(d.remove(k).is_some(), "diagnostics carry {k}");
        }
    }
    v
}

#[test]
fn results_come_in_input_order_and_do_not_depend_on_the_thread_count() {
    let dir = tempfile::tempdir().unwrap();
    hop().write(dir.path().join("hop.toml"));
    std::fs::write(dir.path().join("batch.json"), BATCH).unwrap();
    let stdout = Cli::new(BIN).in_dir(dir.path()).ok(&[
        "evaluate",
        "--batch",
        "batch.json",
        "--out",
        "one.json",
        "--threads",
        "1",
    ]);
    assert!(stdout.contains("evaluated 5 requests"), "{stdout}");
    Cli::new(BIN).in_dir(dir.path()).ok(&[
        "evaluate",
        "--batch",
        "batch.json",
        "--out",
        "two.json",
        "--threads",
        "2",
    ]);
    let read = |name: &str| -> Value {
        serde_json::from_str(&std::fs::read_to_string(dir.path().join(name)).unwrap()).unwrap()
    };
    let (one, two) = (read("one.json"), read("two.json"));
    let results = one["results"].as_array().unwrap();
    assert_eq!(results.len(), 5);
    let labels: Vec<&Value> = results.iter().map(|r| &r["label"]).collect();
    assert_eq!(labels[0], "nominal");
    assert_eq!(labels[1], "stiff");
    assert!(labels[2].is_null());
    assert_eq!(labels[4], "reference");
    for (k, r) in results.iter().enumerate() {
        assert_eq!(r["index"], k);
        assert!(r["error"].is_null(), "request {k}: {}", r["error"]);
        assert_eq!(r["diagnostics"]["feasible"], true, "request {k}");
        assert!(r["objectives"]["mse_total_m2"].as_f64().unwrap() > 0.0);
        assert!(r["objectives"]["energy_j"].as_f64().unwrap() > 0.0);
    }
    assert_eq!(results[1]["weights"]["w_x"], 3.0);
    assert_eq!(results[1]["weights"]["w_phi"], 1.0);
    assert_eq!(results[2]["design_id"], 42);
    assert_eq!(results[2]["params"]["shoulder_mm"], 20.0);
    assert_eq!(results[2]["track"], "sidestep");
    assert_eq!(results[3]["track"], "short");
    assert_eq!(results[3]["settings"]["mpc_period_ms"], 10.0);
    // 0.6 s at 10 ms per tick.
    assert_eq!(results[3]["diagnostics"]["qp_solves"], 60);
    assert_eq!(results[4]["settings"]["qp"], "clarabel");
    assert_eq!(results[4]["diagnostics"]["qp_solves"], 50);
    // The same flights on one or two threads, bit for bit (timings aside).
    assert_eq!(without_timing(one.clone()), without_timing(two));
    // The stiffer weights change the flight: the results are not copies of each other.
    assert_ne!(
        results[0]["objectives"]["mse_total_m2"],
        results[1]["objectives"]["mse_total_m2"]
    );
}

#[test]
fn bad_requests_are_reported_by_entry_and_field_and_nothing_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let cases: [(&str, &[&str]); 9] = [
        (
            r#"[{"design": "nominal", "track": "short"}, {"label": "b", "design": "nominal", "track": "short", "weights": {"w_q": 2}}]"#,
            &["request 1 ('b')", "weights", "unknown weight 'w_q'"],
        ),
        (
            r#"[{"design": {"jet_angle_deg": 3, "jet_offset_mm": 0, "jet_height_mm": 0, "forearm_mm": 0, "shoulder_mm": 0, "hip_mm": 0, "ankle_mm": 0, "foot_mm": 0}, "track": "short"}]"#,
            &["request 0", "design", "jet_angle_deg", "off the grid"],
        ),
        (
            r#"[{"design": "nominal", "track": "missing.toml"}]"#,
            &["request 0", "track", "missing.toml"],
        ),
        (
            r#"[{"design": "nominal", "track": "short", "settings": {"mpc_period_ms": 3}}]"#,
            &["request 0", "settings", "mpc_period_ms", "divide"],
        ),
        (
            r#"[{"design": "nominal", "track": "short", "colour": "red"}]"#,
            &["request 0", "unknown field `colour`"],
        ),
        (
            r#"{"requests": [{"design": "nominal", "track": "short"}, {"label": "q", "design": "nominal", "track": "short", "settings": {"qp": "fastest"}}]}"#,
            &[
                "request 1 ('q')",
                "settings.qp",
                "unknown variant `fastest`",
            ],
        ),
        (
            r#"[{"design": {"id": 4, "parameters": {}}, "track": "short"}]"#,
            &[
                "request 0",
                "design",
                "\"nominal\", {\"id\": …, \"params\": {…}} or the 8 parameters",
            ],
        ),
        (
            r#"[{"design": "nominal", "track": "short", "settings": {"duration_s": "long"}}]"#,
            &[
                "request 0",
                "settings.duration_s",
                "invalid type: string \"long\"",
            ],
        ),
        (r#"{"jobs": []}"#, &["expected an array of requests"]),
    ];
    for (k, (batch, expected)) in cases.iter().enumerate() {
        let name = format!("bad{k}.json");
        std::fs::write(dir.path().join(&name), batch).unwrap();
        let stderr = Cli::new(BIN)
            .in_dir(dir.path())
            .fails(&["evaluate", "--batch", &name, "--out", "out.json"]);
        for e in *expected {
            assert!(stderr.contains(e), "case {k}: '{e}' not in:\n{stderr}");
        }
        assert!(
            !dir.path().join("out.json").exists(),
            "case {k} wrote a result"
        );
    }
    let stderr = Cli::new(BIN).in_dir(dir.path()).fails(&[
        "evaluate",
        "--batch",
        "bad0.json",
        "--out",
        "out.json",
        "--threads",
        "0",
    ]);
    assert!(stderr.contains("--threads"), "{stderr}");
}
