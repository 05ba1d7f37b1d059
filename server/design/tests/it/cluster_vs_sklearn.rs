//! K-means quality against scikit-learn's KMeans (k-means++, n_init = 10) on the same normalised data.

use jc_design::{ClusterSettings, DoeSettings, cluster, generate};
use jc_testkit::Python;

const HELPER: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/sklearn_kmeans.py");

/// Runs our K-means and scikit-learn's on `n` DoE designs; returns (ours, sklearn, ours recomputed by numpy).
fn compare(n: usize, k: usize) -> (f64, f64, f64) {
    let (designs, _) = generate(&DoeSettings::new(n, 21), &|_| Ok(()), None).unwrap();
    let result = cluster(&designs, &ClusterSettings::new(k, 5)).unwrap();
    let mut labels = vec![usize::MAX; n];
    for c in &result.clusters {
        for &id in &c.members {
            labels[id as usize] = c.index;
        }
    }
    let points: Vec<[f64; 8]> = designs.iter().map(|d| d.params.normalised()).collect();
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("kmeans.json");
    let data = serde_json::json!({ "points": points, "k": k, "seed": 0, "labels": labels });
    std::fs::write(&input, data.to_string()).unwrap();
    let reply = Python::new(HELPER, "scikit-learn").arg(&input).json();
    (
        result.inertia,
        reply["sklearn_inertia"].as_f64().unwrap(),
        reply["labels_inertia"].as_f64().unwrap(),
    )
}

fn check(n: usize, k: usize) {
    let (ours, sklearn, recomputed) = compare(n, k);
    eprintln!(
        "n = {n}, k = {k}: inertia ours {ours:.4}, scikit-learn {sklearn:.4}, ratio {:.4}",
        ours / sklearn
    );
    // Our inertia is exactly the within-cluster SS of our labels (numpy recomputes it): rounding only.
    assert!(
        (ours - recomputed).abs() < 1e-9 * recomputed,
        "{ours} vs numpy {recomputed}"
    );
    // Both are best-of-10 k-means++ local optima; a correct implementation lands within 1 % of
    // scikit-learn's (better is fine, much better would mean a bug in one of the two inertias).
    assert!(
        ours <= 1.01 * sklearn,
        "ours {ours} vs scikit-learn {sklearn}"
    );
    assert!(
        ours >= 0.97 * sklearn,
        "ours {ours} suspiciously below scikit-learn {sklearn}"
    );
}

#[test]
fn matches_sklearn_for_k_100_on_5000_designs() {
    check(5000, 100);
}

#[test]
fn matches_sklearn_for_a_small_k() {
    check(1000, 5);
}
