//! `jetcodesign study pick` on a tiny real study (K 3 of 50 designs, population 4, one
//! generation on `short`, seed 3: a front of two points): the compromise and pseudo-weights
//! picks follow the weights as the formulas of docs/optimization.md say (recomputed here from
//! `study show --json`), the knee answer on a front without one is a sentence and exit 0, the
//! plain output names the picked design and gains, and bad `--weights` are errors naming it.

use jc_testkit::Cli;
use serde_json::Value;

const BIN: &str = env!("CARGO_BIN_EXE_jetcodesign");

fn json(text: &str) -> Value {
    serde_json::from_str(text).unwrap_or_else(|e| panic!("not JSON ({e}):\n{text}"))
}

/// The compromise point recomputed from its definition: normalise by the front's ideal and
/// nadir, take max_k w_k nF_k, the first smallest.
fn compromise_by_hand(front: &[[f64; 2]], w: [f64; 2]) -> usize {
    let lo = [0, 1].map(|k| front.iter().map(|p| p[k]).fold(f64::INFINITY, f64::min));
    let hi = [0, 1].map(|k| front.iter().map(|p| p[k]).fold(f64::NEG_INFINITY, f64::max));
    let asf = |p: &[f64; 2]| {
        (0..2)
            .map(|k| w[k] * (p[k] - lo[k]) / (hi[k] - lo[k]))
            .fold(f64::NEG_INFINITY, f64::max)
    };
    (0..front.len())
        .reduce(|b, i| {
            if asf(&front[i]) < asf(&front[b]) {
                i
            } else {
                b
            }
        })
        .unwrap()
}

/// Pseudo-weights from their definition: distance to the worst per objective, normalised.
fn pseudo_by_hand(front: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let lo = [0, 1].map(|k| front.iter().map(|p| p[k]).fold(f64::INFINITY, f64::min));
    let hi = [0, 1].map(|k| front.iter().map(|p| p[k]).fold(f64::NEG_INFINITY, f64::max));
    front
        .iter()
        .map(|p| {
            let d = [0, 1].map(|k| (hi[k] - p[k]) / (hi[k] - lo[k]));
            [d[0] / (d[0] + d[1]), d[1] / (d[0] + d[1])]
        })
        .collect()
}

#[test]
fn study_pick_follows_the_weights_and_says_when_there_is_no_knee() {
    let cli = Cli::new(BIN).threads(2);
    let db = cli.dir().join("pick.db");
    let db = db.to_str().unwrap();
    cli.ok([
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
    let show = json(&cli.ok(["study", "show", "1", "--json", "--db", db]));
    let front_views = show["front"].as_array().unwrap();
    let front: Vec<[f64; 2]> = front_views
        .iter()
        .map(|e| {
            [
                e["mse_total_m2"].as_f64().unwrap(),
                e["energy_j"].as_f64().unwrap(),
            ]
        })
        .collect();
    let front_ids: Vec<i64> = front_views
        .iter()
        .map(|e| e["evaluation_id"].as_i64().unwrap())
        .collect();
    assert_eq!(
        front.len(),
        2,
        "seed 3's tiny study has a front of two points: {front:?}"
    );

    let pick = |method: &str, weights: &str| {
        json(&cli.ok([
            "study",
            "pick",
            "1",
            "--method",
            method,
            "--weights",
            weights,
            "--json",
            "--db",
            db,
        ]))
    };
    let picked = |report: &Value| -> Vec<i64> {
        report["picked"]
            .as_array()
            .unwrap()
            .iter()
            .map(|e| e["evaluation_id"].as_i64().unwrap())
            .collect()
    };
    // Weight on MSE_total picks the low-MSE end, weight on E the other one.
    for w in [[0.7, 0.3], [0.3, 0.7], [1.0, 0.0], [0.0, 1.0]] {
        let report = pick("compromise", &format!("{},{}", w[0], w[1]));
        assert_eq!(
            picked(&report),
            vec![front_ids[compromise_by_hand(&front, w)]],
            "{w:?}"
        );
        assert_eq!(report["weights"], serde_json::json!(w));
    }
    assert_ne!(
        picked(&pick("compromise", "0.7,0.3")),
        picked(&pick("compromise", "0.3,0.7"))
    );
    // Pseudo-weights: every point's, to 1e-12 relative, and the pick nearest the weights (which
    // are scaled to sum 1: 7,3 is 0.7,0.3).
    let report = pick("pseudo-weights", "7,3");
    assert_eq!(report["weights"], serde_json::json!([0.7, 0.3]));
    for (row, expected) in report["front"]
        .as_array()
        .unwrap()
        .iter()
        .zip(pseudo_by_hand(&front))
    {
        for k in 0..2 {
            let got = row["pseudo_weights"][k].as_f64().unwrap();
            assert!(
                (got - expected[k]).abs() <= 1e-12 * expected[k].abs().max(1e-300),
                "{row}"
            );
        }
    }
    let nearest = pseudo_by_hand(&front)
        .iter()
        .map(|p| (p[0] - 0.7).abs() + (p[1] - 0.3).abs())
        .enumerate()
        .fold(
            (0, f64::INFINITY),
            |b, (i, d)| if d < b.1 { (i, d) } else { b },
        )
        .0;
    assert_eq!(picked(&report), vec![front_ids[nearest]]);

    // The plain output names the picked evaluation, its design, gains and objectives.
    let text = cli.ok([
        "study",
        "pick",
        "1",
        "--method",
        "compromise",
        "--weights",
        "1,0",
        "--db",
        db,
    ]);
    let best = &front_views[compromise_by_hand(&front, [1.0, 0.0])];
    for needle in [
        format!("picked evaluation {} ", best["evaluation_id"]),
        format!(
            "design {} (representative of cluster {})",
            best["design_id"], best["cluster"]
        ),
        format!("w_x {:.4}", best["weights"]["w_x"].as_f64().unwrap()),
        format!(
            "MSE_total {:.6e} m²",
            best["mse_total_m2"].as_f64().unwrap()
        ),
    ] {
        assert!(text.contains(&needle), "{needle:?} not in:\n{text}");
    }

    // Two points far apart (in J) have no neighbour but themselves: no knee, said plainly.
    let text = cli.ok(["study", "pick", "1", "--method", "knee", "--db", db]);
    assert!(
        text.contains("no knee on this front of 2 points: no point has a finite trade-off"),
        "{text}"
    );
    assert!(!text.contains("picked evaluation"), "{text}");
    let report = json(&cli.ok([
        "study", "pick", "1", "--method", "knee", "--json", "--db", db,
    ]));
    assert_eq!(report["picked"], serde_json::json!([]));
    assert!(
        report["weights"].is_null() && report["message"].is_string(),
        "{report}"
    );

    for (weights, message) in [
        ("1", "--weights 1: 1 given, one per objective needed (2)"),
        ("0.5,abc", "--weights 0.5,abc: 'abc' is not a number"),
        ("-1,2", "--weights -1,2: -1 is not a finite number >= 0"),
        ("NaN,1", "--weights NaN,1: NaN is not a finite number >= 0"),
        (
            "0,0",
            "--weights 0,0: all are 0; at least one must be positive",
        ),
    ] {
        let err = cli.fails([
            "study",
            "pick",
            "1",
            "--method",
            "compromise",
            "--weights",
            weights,
            "--db",
            db,
        ]);
        assert!(err.contains(message), "{weights}: {err}");
    }
    let err = cli.fails([
        "study",
        "pick",
        "1",
        "--method",
        "knee",
        "--weights",
        "1,1",
        "--db",
        db,
    ]);
    assert!(
        err.contains("--weights 1,1: knee takes no weights"),
        "{err}"
    );
    let err = cli.fails(["study", "pick", "1", "--method", "elbow", "--db", db]);
    assert!(
        err.contains("'--method <METHOD>'") && err.contains("unknown method"),
        "{err}"
    );
    let err = cli.fails(["study", "pick", "7", "--method", "knee", "--db", db]);
    assert!(err.contains("no study with id 7"), "{err}");
}
