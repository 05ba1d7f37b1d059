//! Decision making on a front against pymoo 0.6.2 (`tests/decision_pymoo.py`): the knees of
//! `HighTradeoffPoints`, every point's `PseudoWeights` and the point they pick, and compromise
//! programming (ASF on the front normalised by its ideal and nadir), on a front recorded from a
//! real study, convex, concave and kinked analytic fronts, a 3-objective one and degenerate
//! fronts. Indices must be equal (but where pymoo's knee is rounding noise: fewer than 3 finite
//! trade-offs, docs/optimization.md); values agree to 1e-12 relative (the same formulas in the
//! same order, so in practice to the last bit).

use std::sync::OnceLock;

use jc_optimize::OptimizeError;
use jc_optimize::decision::{
    compromise, compromise_asf, high_tradeoffs, normalise_weights, pseudo_weight_pick,
    pseudo_weights,
};
use jc_testkit::Python;
use serde_json::{Value, json};

const RELATIVE: f64 = 1e-12;

struct Case {
    name: &'static str,
    front: Vec<Vec<f64>>,
    weights: Vec<Vec<f64>>,
}

fn grid(n: usize) -> impl Iterator<Item = f64> {
    (0..n).map(move |i| i as f64 / (n - 1) as f64)
}

/// The recorded front: objectives (MSE_total m², E J) of a paper-50 study's front.
fn study_front() -> Vec<Vec<f64>> {
    let text = include_str!("../decision_study_front.json");
    let fixture: Value = serde_json::from_str(text).unwrap();
    serde_json::from_value(fixture["front"].clone()).unwrap()
}

/// Two straight pieces meeting at (0.2, 0.2): slope −4 before, −1/4 after. Every point but the
/// corner trades 1/4 towards one neighbour; the corner trades 4 both ways.
fn kinked_front() -> Vec<Vec<f64>> {
    grid(21)
        .map(|f1| {
            let f2 = if f1 <= 0.2 {
                1.0 - 4.0 * f1
            } else {
                0.2 - 0.25 * (f1 - 0.2)
            };
            vec![f1, f2]
        })
        .collect()
}

/// The unit sphere's positive octant (DTLZ2's front), on the simplex lattice of 6 divisions.
fn sphere_front() -> Vec<Vec<f64>> {
    let mut out = Vec::new();
    for i in 0..=6 {
        for j in 0..=6 - i {
            let v = [i as f64, j as f64, (6 - i - j) as f64];
            let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
            out.push(v.iter().map(|x| x / norm).collect());
        }
    }
    out
}

fn cases() -> Vec<Case> {
    let two = vec![
        vec![0.5, 0.5],
        vec![0.7, 0.3],
        vec![0.2, 0.8],
        vec![1.0, 0.0],
        vec![0.0, 1.0],
    ];
    vec![
        Case {
            name: "recorded study front",
            front: study_front(),
            weights: two.clone(),
        },
        Case {
            name: "convex (ZDT1)",
            front: grid(41).map(|f1| vec![f1, 1.0 - f1.sqrt()]).collect(),
            weights: two.clone(),
        },
        Case {
            name: "concave (ZDT2)",
            front: grid(41).map(|f1| vec![f1, 1.0 - f1 * f1]).collect(),
            weights: two.clone(),
        },
        Case {
            name: "kinked",
            front: kinked_front(),
            weights: two.clone(),
        },
        Case {
            name: "sphere, 3 objectives",
            front: sphere_front(),
            weights: vec![
                vec![0.2, 0.3, 0.5],
                vec![1.0, 0.0, 0.0],
                vec![0.25, 0.25, 0.5],
            ],
        },
        Case {
            name: "straight line, integers",
            front: (0..=10).map(|i| vec![i as f64, 10.0 - i as f64]).collect(),
            weights: two.clone(),
        },
        Case {
            name: "two points inside one neighbourhood",
            front: vec![vec![0.0, 0.05], vec![0.05, 0.0]],
            weights: two.clone(),
        },
        Case {
            // Two points of a recorded study 0.2 mJ apart: both trade-offs are finite and lie
            // exactly one deviation either side of their mean; rounding makes pymoo call the
            // larger a knee.
            name: "two points, two finite trade-offs",
            front: vec![
                vec![0.0032924262795662753, 709.2409696022811],
                vec![0.0032924275608944282, 709.2407568607692],
            ],
            weights: two.clone(),
        },
        Case {
            name: "two points apart",
            front: vec![vec![0.0, 1.0], vec![1.0, 0.0]],
            weights: two.clone(),
        },
        Case {
            name: "one point",
            front: vec![vec![2e-3, 680.0]],
            weights: two.clone(),
        },
        Case {
            name: "identical points",
            front: vec![vec![1.0, 1.0]; 3],
            weights: two.clone(),
        },
        Case {
            name: "objective 2 constant",
            front: vec![vec![0.0, 1.0], vec![0.5, 1.0], vec![1.0, 1.0]],
            weights: two,
        },
    ]
}

/// pymoo's answers for [`cases`], computed once per test binary.
fn pymoo() -> &'static Value {
    static ANSWER: OnceLock<Value> = OnceLock::new();
    ANSWER.get_or_init(|| {
        let request: Vec<Value> = cases()
            .iter()
            .map(|c| {
                // Both sides get the same (normalised) weights; these sum to 1 already.
                let weights: Vec<Vec<f64>> = c
                    .weights
                    .iter()
                    .map(|w| normalise_weights(w, w.len()).unwrap())
                    .collect();
                assert_eq!(weights, c.weights, "{}: weights that sum to 1", c.name);
                json!({"name": c.name, "F": c.front, "weights": weights})
            })
            .collect();
        let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/decision_pymoo.py");
        Python::new(script, "pymoo 0.6.2")
            .stdin(serde_json::to_string(&request).unwrap())
            .json()
    })
}

fn close(ours: f64, theirs: f64) -> bool {
    (ours - theirs).abs() <= RELATIVE * theirs.abs().max(f64::MIN_POSITIVE)
}

fn indices(v: &Value) -> Vec<usize> {
    serde_json::from_value(v.clone()).unwrap()
}

#[test]
fn knees_and_tradeoffs_match_pymoo() {
    for c in cases() {
        let theirs = &pymoo()[c.name]["knee"];
        let ours = high_tradeoffs(&c.front).unwrap();
        // pymoo returns None when no point stands out and raises when no trade-off is finite;
        // with fewer than 3 finite trade-offs its answer is rounding noise, and none here.
        let finite = theirs["tradeoffs"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|t| t.is_f64())
            .count();
        let expected = if theirs["indices"].is_null() || finite < 3 {
            Vec::new()
        } else {
            indices(&theirs["indices"])
        };
        assert_eq!(ours.knees, expected, "{}: knees (pymoo {theirs})", c.name);
        let mu = theirs["tradeoffs"].as_array().unwrap();
        assert_eq!(mu.len(), c.front.len(), "{}", c.name);
        for (i, (o, t)) in ours.tradeoffs.iter().zip(mu).enumerate() {
            match (o, t.as_f64()) {
                (Some(o), Some(t)) => assert!(close(*o, t), "{} point {i}: {o} vs {t}", c.name),
                (None, None) => {}
                _ => panic!("{} point {i}: trade-off {o:?} vs pymoo's {t}", c.name),
            }
        }
    }
}

#[test]
fn the_analytic_knees_are_where_they_should_be() {
    // Independent of pymoo: the kinked front's corner, the sphere's three corners; a straight
    // line (every trade-off exactly 1) and fronts without a finite trade-off have none.
    assert_eq!(high_tradeoffs(&kinked_front()).unwrap().knees, vec![4]);
    let corner = high_tradeoffs(&kinked_front()).unwrap().tradeoffs[4].unwrap();
    assert!((corner - 4.0).abs() < 1e-12, "{corner}");
    let sphere = sphere_front();
    let knees = high_tradeoffs(&sphere).unwrap().knees;
    assert_eq!(knees.len(), 3);
    for k in knees {
        assert_eq!(
            sphere[k].iter().filter(|&&v| v == 1.0).count(),
            1,
            "{:?}",
            sphere[k]
        );
    }
    let line: Vec<Vec<f64>> = (0..=10).map(|i| vec![i as f64, 10.0 - i as f64]).collect();
    let reading = high_tradeoffs(&line).unwrap();
    assert!(reading.tradeoffs.iter().all(|t| *t == Some(1.0)));
    assert!(reading.knees.is_empty());
    for front in [vec![], vec![vec![1.0, 2.0]], vec![vec![1.0, 1.0]; 4]] {
        let reading = high_tradeoffs(&front).unwrap();
        assert!(reading.knees.is_empty() && reading.tradeoffs.iter().all(Option::is_none));
    }
}

#[test]
fn two_trade_offs_never_make_a_knee() {
    // Where pymoo's answer is rounding: it calls the second point a knee (its deviation is
    // 1 + 2^-52 sigma); mathematically both are exactly 1 sigma from the mean, and no knee.
    let c = cases()
        .into_iter()
        .find(|c| c.name == "two points, two finite trade-offs")
        .unwrap();
    assert_eq!(pymoo()[c.name]["knee"]["indices"], json!([1]));
    let reading = high_tradeoffs(&c.front).unwrap();
    assert!(reading.tradeoffs.iter().all(Option::is_some), "{reading:?}");
    assert!(reading.knees.is_empty());
}

#[test]
fn pseudo_weights_and_their_picks_match_pymoo() {
    for c in cases() {
        let theirs = &pymoo()[c.name];
        let ours = pseudo_weights(&c.front).unwrap();
        let rows = theirs["pseudo_weights"].as_array().unwrap();
        // pymoo's rows are NaN where an objective does not vary (0 / 0) or a point is the nadir.
        let defined = rows
            .iter()
            .all(|r| r.as_array().unwrap().iter().all(Value::is_f64));
        for (i, (o, t)) in ours.iter().zip(rows).enumerate() {
            assert!(
                (o.iter().sum::<f64>() - 1.0).abs() < 1e-15,
                "{} row {i}: {o:?}",
                c.name
            );
            if defined {
                for (a, b) in o.iter().zip(t.as_array().unwrap()) {
                    assert!(
                        close(*a, b.as_f64().unwrap()),
                        "{} row {i}: {o:?} vs {t}",
                        c.name
                    );
                }
            }
        }
        for (w, t) in c
            .weights
            .iter()
            .zip(theirs["pseudo_picks"].as_array().unwrap())
        {
            let pick = pseudo_weight_pick(&c.front, w).unwrap();
            if defined {
                assert_eq!(
                    pick,
                    Some(t.as_u64().unwrap() as usize),
                    "{} w {w:?}",
                    c.name
                );
            }
        }
    }
}

#[test]
fn compromise_programming_matches_pymoo() {
    for c in cases() {
        let theirs = &pymoo()[c.name];
        for (k, w) in c.weights.iter().enumerate() {
            let asf = compromise_asf(&c.front, w).unwrap();
            let values = theirs["asf"][k].as_array().unwrap();
            // NaN in pymoo where ideal = nadir in an objective (its normalisation divides by 0).
            let defined = values.iter().all(Value::is_f64);
            if defined {
                for (i, (o, t)) in asf.iter().zip(values).enumerate() {
                    assert!(
                        close(*o, t.as_f64().unwrap()),
                        "{} w {w:?} point {i}",
                        c.name
                    );
                }
                assert_eq!(
                    compromise(&c.front, w).unwrap(),
                    Some(theirs["compromise"][k].as_u64().unwrap() as usize),
                    "{} w {w:?}",
                    c.name
                );
            }
        }
    }
}

#[test]
fn degenerate_fronts_give_plain_answers() {
    // Where pymoo answers NaN: a constant objective counts as attained by every point.
    let flat = vec![vec![0.0, 1.0], vec![0.5, 1.0], vec![1.0, 1.0]];
    assert_eq!(
        pseudo_weights(&flat).unwrap(),
        vec![vec![0.5, 0.5], vec![1.0 / 3.0, 2.0 / 3.0], vec![0.0, 1.0]]
    );
    assert_eq!(
        compromise_asf(&flat, &[0.5, 0.5]).unwrap(),
        vec![0.0, 0.25, 0.5]
    );
    assert_eq!(compromise(&flat, &[0.5, 0.5]).unwrap(), Some(0));
    // Identical points: equal weights, the first one picked.
    let same = vec![vec![3.0, 4.0]; 3];
    assert_eq!(pseudo_weights(&same).unwrap(), vec![vec![0.5, 0.5]; 3]);
    assert_eq!(pseudo_weight_pick(&same, &[0.9, 0.1]).unwrap(), Some(0));
    assert_eq!(compromise(&same, &[0.9, 0.1]).unwrap(), Some(0));
    // A point at the nadir in every objective (dominated by the other): equal weights.
    let dominated = vec![vec![0.0, 0.0], vec![1.0, 1.0]];
    assert_eq!(pseudo_weights(&dominated).unwrap()[1], vec![0.5, 0.5]);
    // An empty front: nothing picked, nothing to weigh.
    let empty: Vec<Vec<f64>> = Vec::new();
    assert_eq!(compromise(&empty, &[0.5, 0.5]).unwrap(), None);
    assert_eq!(pseudo_weight_pick(&empty, &[0.5, 0.5]).unwrap(), None);
    assert!(pseudo_weights(&empty).unwrap().is_empty());
    // Weights are scaled to sum 1: 7, 3 picks what 0.7, 0.3 picks.
    let convex: Vec<Vec<f64>> = grid(41).map(|f1| vec![f1, 1.0 - f1.sqrt()]).collect();
    assert_eq!(
        pseudo_weight_pick(&convex, &[7.0, 3.0]).unwrap(),
        pseudo_weight_pick(&convex, &[0.7, 0.3]).unwrap()
    );
    assert_eq!(
        compromise(&convex, &[7.0, 3.0]).unwrap(),
        compromise(&convex, &[0.7, 0.3]).unwrap()
    );
}

#[test]
fn malformed_input_is_an_error_naming_it() {
    let message = |e: OptimizeError| e.to_string();
    let front = vec![vec![0.0, 1.0], vec![1.0, 0.0]];
    for (weights, expected) in [
        (vec![1.0], "weights: 1 given, one per objective needed (2)"),
        (
            vec![0.5, f64::NAN],
            "weights: NaN is not a finite number >= 0",
        ),
        (vec![-0.1, 1.1], "weights: -0.1 is not a finite number >= 0"),
        (
            vec![0.0, 0.0],
            "weights: all are 0; at least one must be positive",
        ),
    ] {
        assert_eq!(message(compromise(&front, &weights).unwrap_err()), expected);
        assert_eq!(
            message(pseudo_weight_pick(&front, &weights).unwrap_err()),
            expected
        );
    }
    assert_eq!(
        message(high_tradeoffs(&[vec![0.0, 1.0], vec![f64::INFINITY, 0.0]]).unwrap_err()),
        "front point 1: has a non-finite objective"
    );
    assert_eq!(
        message(pseudo_weights(&[vec![0.0, 1.0], vec![1.0]]).unwrap_err()),
        "front point 1: has 1 objectives, point 0 has 2"
    );
    assert_eq!(
        message(high_tradeoffs(&[vec![0.0], vec![1.0]]).unwrap_err()),
        "front point 0: has 1 objective; a front needs at least 2"
    );
}
