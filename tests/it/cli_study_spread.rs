//! A study's cluster spreads and its sensitivity reading (paper §III-B): every representative
//! of `study show --json` carries its cluster's spread exactly as `designs cluster --json` has
//! it, and the spreads and the study-level sensitivity agree with NumPy computed from the raw
//! design set and the cluster memberships. A study stored before spreads were still shows.

use jc_testkit::{Cli, Python};
use rusqlite::Connection;
use serde_json::Value;

const BIN: &str = env!("CARGO_BIN_EXE_jetcodesign");
const HELPER: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/cluster_spread.py");

fn close(a: f64, b: f64, what: &str) {
    assert!(
        (a - b).abs() <= 1e-9 * b.abs().max(1e-300),
        "{what}: {a} vs NumPy {b}"
    );
}

fn num(v: &Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} is not a number in {v}"))
}

#[test]
fn study_spreads_and_sensitivity_match_numpy_and_old_studies_still_show() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("s.db");
    let db = db.to_str().unwrap();
    let cli = Cli::new(BIN).threads(2);
    cli.ok(&[
        "study",
        "run",
        "--preset",
        "paper-50",
        "--k",
        "3",
        "--population",
        "4",
        "--generations",
        "1",
        "--design-count",
        "50",
        "--track",
        "short",
        "--seed",
        "3",
        "--db",
        db,
    ]);
    let show: Value = serde_json::from_str(&cli.ok(&["study", "show", "1", "--json", "--db", db]))
        .expect("study show --json prints JSON");

    // The same design set and clustering from the design commands (same count, seed, K).
    let designs = dir.path().join("designs.json");
    let clusters = dir.path().join("clusters.json");
    cli.ok(&[
        "designs",
        "generate",
        "--count",
        "50",
        "--seed",
        "3",
        "--out",
        designs.to_str().unwrap(),
    ]);
    cli.ok(&[
        "designs",
        "cluster",
        "--designs",
        designs.to_str().unwrap(),
        "--k",
        "3",
        "--seed",
        "3",
        "--out",
        clusters.to_str().unwrap(),
    ]);
    let clustering: Value =
        serde_json::from_str(&std::fs::read_to_string(&clusters).unwrap()).unwrap();
    let reference = Python::new(HELPER, "numpy")
        .arg(&designs)
        .arg(&clusters)
        .json();

    let reps = show["representatives"].as_array().unwrap();
    assert_eq!(reps.len(), 3);
    let names = [
        "jet_angle_deg",
        "jet_offset_mm",
        "jet_height_mm",
        "forearm_mm",
        "shoulder_mm",
        "hip_mm",
        "ankle_mm",
        "foot_mm",
    ];
    for rep in reps {
        let c = rep["cluster"].as_u64().unwrap() as usize;
        let cluster = &clustering["clusters"][c];
        assert_eq!(rep["design_id"], cluster["representative_id"]);
        assert_eq!(rep["cluster_size"], cluster["size"]);
        // Exactly the struct `designs cluster --json` prints, serialised the same way.
        assert_eq!(rep["spread"], cluster["spread"], "cluster {c}");
        let spread = rep["spread"].as_array().unwrap();
        assert_eq!(spread.len(), 8);
        for (p, s) in spread.iter().enumerate() {
            assert_eq!(s["name"], names[p]);
            let r = &reference["spreads"][c][p];
            for key in ["mean", "std", "min", "max"] {
                close(
                    num(s, key),
                    num(r, key),
                    &format!("cluster {c} {} {key}", names[p]),
                );
            }
        }
    }

    let sens = show["sensitivity"].as_array().expect("a sensitivity list");
    assert_eq!(sens.len(), 8);
    let mut previous = f64::INFINITY;
    for (i, s) in sens.iter().enumerate() {
        assert_eq!(s["rank"], i + 1);
        let name = s["parameter"].as_str().unwrap();
        let r = reference["sensitivity"]
            .as_array()
            .unwrap()
            .iter()
            .find(|r| r["parameter"] == name)
            .unwrap_or_else(|| panic!("NumPy has no parameter {name}"));
        for key in [
            "range",
            "within_cluster_std",
            "total_std",
            "within_cluster_std_over_range",
            "total_std_over_range",
        ] {
            close(num(s, key), num(r, key), &format!("{name} {key}"));
        }
        // Ranked by NumPy's within-cluster std / range, largest first.
        let within = num(r, "within_cluster_std_over_range");
        assert!(within <= previous * (1.0 + 1e-9), "{name} out of order");
        previous = within;
        // Clustering groups similar designs: less spread inside than over the whole set.
        assert!(num(s, "within_cluster_std") < num(s, "total_std"), "{name}");
    }
    let text = cli.ok(&["study", "show", "1", "--db", db]);
    assert!(text.contains("sensitivity (std within clusters"), "{text}");
    let top = sens[0]["parameter"].as_str().unwrap();
    assert!(
        text.lines()
            .any(|l| l.trim_start().starts_with('1') && l.contains(top)),
        "{text}"
    );

    // A study stored before representatives carried their spread: no spread, no sensitivity,
    // everything else as before.
    let conn = Connection::open(db).unwrap();
    let json: String = conn
        .query_row("SELECT representatives_json FROM clusterings", [], |r| {
            r.get(0)
        })
        .unwrap();
    let mut old: Value = serde_json::from_str(&json).unwrap();
    for r in old.as_array_mut().unwrap() {
        r.as_object_mut().unwrap().remove("spread").unwrap();
    }
    conn.execute(
        "UPDATE clusterings SET representatives_json = ?1",
        [old.to_string()],
    )
    .unwrap();
    drop(conn);
    let before: Value =
        serde_json::from_str(&cli.ok(&["study", "show", "1", "--json", "--db", db])).unwrap();
    assert_eq!(before["sensitivity"], Value::Null);
    for (a, b) in before["representatives"]
        .as_array()
        .unwrap()
        .iter()
        .zip(reps)
    {
        assert_eq!(a["spread"], Value::Null);
        for key in ["cluster", "design_id", "cluster_size", "params"] {
            assert_eq!(a[key], b[key]);
        }
    }
    assert_eq!(before["front"], show["front"]);
    let text = cli.ok(&["study", "show", "1", "--db", db]);
    assert!(text.contains("sensitivity: not available"), "{text}");
}
