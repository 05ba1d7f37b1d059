//! Golden answers: the objectives of fixed flights, compared bit for bit against
//! `tests/golden/objectives.json`.
//!
//! The other equality tests compare two runs of the same build, so a change that moved every
//! answer would still pass them; this file holds the answers themselves. It records the nominal
//! design on `gates` and `short`, and the 100 K-means representatives of the paper's design set
//! (5000 designs, seed 1, K 100) on `short`, all with the default weights and flight options,
//! each group with the command lines that made it. A change that is meant to move the answers
//! rewrites the file with `JETCODESIGN_BLESS_GOLDEN=1` set for this test (and says why in its
//! commit); without it the test never writes.

use std::path::{Path, PathBuf};

use jc_testkit::Cli;
use serde_json::{Value, json};

const GOLDEN: &str = "tests/golden/objectives.json";

fn golden_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(GOLDEN)
}

/// One flight's label and objectives as the binary printed them.
struct Answer {
    label: String,
    mse_total_m2: f64,
    energy_j: f64,
}

fn number(v: &Value, key: &str, what: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{what}: no number `{key}` in {v}"))
}

/// `fly --design nominal --track TRACK --json`.
fn nominal(cli: &Cli, track: &str) -> (String, Answer) {
    let args = ["fly", "--design", "nominal", "--track", track, "--json"];
    let out: Value = serde_json::from_str(&cli.ok(&args)).expect("fly --json prints JSON");
    assert_eq!(out["feasible"], true, "the nominal flies {track}");
    let answer = Answer {
        label: format!("nominal/{track}"),
        mse_total_m2: number(&out, "mse_total_m2", track),
        energy_j: number(&out, "energy_j", track),
    };
    (format!("jetcodesign {}", args.join(" ")), answer)
}

/// The representatives of `designs run --count 5000 --k 100 --seed 1`, each flown on `short`
/// by one `evaluate` batch.
fn representatives_on_short(cli: &Cli) -> (String, Vec<Answer>) {
    let designs = [
        "designs",
        "run",
        "--count",
        "5000",
        "--k",
        "100",
        "--seed",
        "1",
        "--out-dir",
        "set",
    ];
    cli.ok(&designs);
    let clusters: Value = serde_json::from_str(
        &std::fs::read_to_string(cli.dir().join("set/clusters.json")).expect("clusters.json"),
    )
    .expect("clusters.json is JSON");
    let requests: Vec<Value> = clusters["clusters"]
        .as_array()
        .expect("a clusters array")
        .iter()
        .map(|c| {
            let id = &c["representative_id"];
            json!({
                "label": format!("representative {id}/short"),
                "design": {"id": id, "params": c["representative"]},
                "track": "short",
            })
        })
        .collect();
    assert_eq!(requests.len(), 100);
    std::fs::write(
        cli.dir().join("batch.json"),
        serde_json::to_string(&requests).unwrap(),
    )
    .unwrap();
    let evaluate = ["evaluate", "--batch", "batch.json", "--out", "results.json"];
    cli.ok(&evaluate);
    let results: Value = serde_json::from_str(
        &std::fs::read_to_string(cli.dir().join("results.json")).expect("results.json"),
    )
    .expect("results.json is JSON");
    let answers = results["results"]
        .as_array()
        .expect("a results array")
        .iter()
        .map(|r| {
            let label = r["label"].as_str().expect("a label").to_string();
            let o = &r["objectives"];
            Answer {
                mse_total_m2: number(o, "mse_total_m2", &label),
                energy_j: number(o, "energy_j", &label),
                label,
            }
        })
        .collect();
    let command = format!(
        "jetcodesign {}; jetcodesign {} (batch.json: each representative of set/clusters.json on short, default weights)",
        designs.join(" "),
        evaluate.join(" ")
    );
    (command, answers)
}

/// A value with its bits, so the file reads as numbers and compares exactly.
fn objective(x: f64) -> Value {
    json!({"value": x, "bits": format!("{:016x}", x.to_bits())})
}

fn group(command: String, answers: &[Answer]) -> Value {
    let flights: Vec<Value> = answers
        .iter()
        .map(|a| {
            json!({
                "label": a.label,
                "mse_total_m2": objective(a.mse_total_m2),
                "energy_j": objective(a.energy_j),
            })
        })
        .collect();
    json!({"command": command, "flights": flights})
}

#[test]
fn objectives_equal_the_golden_answers_bit_for_bit() {
    let cli = Cli::new(env!("CARGO_BIN_EXE_jetcodesign"));
    let (gates_cmd, gates) = nominal(&cli, "gates");
    let (short_cmd, short) = nominal(&cli, "short");
    let (reps_cmd, reps) = representatives_on_short(&cli);
    let now = json!({
        "about": "Objectives (MSE_total in m², E in J) of fixed flights, each with its f64 bits in hex; \
                  written by tests/it/golden.rs with JETCODESIGN_BLESS_GOLDEN=1, compared bit for bit by it otherwise.",
        "groups": [
            group(gates_cmd, &[gates]),
            group(short_cmd, &[short]),
            group(reps_cmd, &reps),
        ],
    });
    if std::env::var_os("JETCODESIGN_BLESS_GOLDEN").is_some() {
        let text = serde_json::to_string_pretty(&now).unwrap() + "\n";
        std::fs::write(golden_path(), text).expect("write the golden file");
        return;
    }
    let text = std::fs::read_to_string(golden_path()).expect("tests/golden/objectives.json");
    let golden: Value = serde_json::from_str(&text).expect("the golden file is JSON");
    let (want, got) = (&golden["groups"], &now["groups"]);
    let mut differences = Vec::new();
    for (g_want, g_got) in want.as_array().unwrap().iter().zip(got.as_array().unwrap()) {
        assert_eq!(g_want["command"], g_got["command"], "the same commands");
        let (fw, fg) = (
            g_want["flights"].as_array().unwrap(),
            g_got["flights"].as_array().unwrap(),
        );
        assert_eq!(
            fw.len(),
            fg.len(),
            "{}: the same number of flights",
            g_want["command"]
        );
        for (w, g) in fw.iter().zip(fg) {
            assert_eq!(w["label"], g["label"], "the same flights in the same order");
            for key in ["mse_total_m2", "energy_j"] {
                if w[key]["bits"] != g[key]["bits"] {
                    differences.push(format!(
                        "{} {key}: golden {}, now {}",
                        w["label"], w[key], g[key]
                    ));
                }
            }
        }
    }
    assert_eq!(
        want.as_array().unwrap().len(),
        3,
        "three groups in the golden file"
    );
    assert!(
        differences.is_empty(),
        "{} objectives differ from the golden answers:\n{}",
        differences.len(),
        differences.join("\n")
    );
}
