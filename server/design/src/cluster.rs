//! K-means over the normalised design parameters: k-means++ seeding, Lloyd iterations to
//! convergence, seeded restarts (best inertia kept), and a per-cluster report whose
//! representative is the member design nearest the centroid.

use std::collections::HashSet;
use std::fmt;

use jc_model::{DesignParams, PARAMETERS};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::spread::Spread;
use crate::{Design, DesignError};

/// Default number of clusters (the paper's main preset; 50 and 250 are the others).
pub const DEFAULT_K: usize = 100;
/// Default number of k-means++ restarts.
pub const DEFAULT_RESTARTS: usize = 10;
/// Default cap on Lloyd iterations per restart.
pub const DEFAULT_MAX_ITERATIONS: usize = 300;

/// K-means settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClusterSettings {
    pub k: usize,
    pub seed: u64,
    #[serde(default = "default_restarts")]
    pub restarts: usize,
    #[serde(default = "default_max_iterations")]
    pub max_iterations: usize,
}

fn default_restarts() -> usize {
    DEFAULT_RESTARTS
}

fn default_max_iterations() -> usize {
    DEFAULT_MAX_ITERATIONS
}

impl ClusterSettings {
    /// `k` clusters with the default restarts and iteration cap.
    pub fn new(k: usize, seed: u64) -> Self {
        Self {
            k,
            seed,
            restarts: DEFAULT_RESTARTS,
            max_iterations: DEFAULT_MAX_ITERATIONS,
        }
    }
}

/// Spread of one parameter inside a cluster, in the parameter's unit (deg or mm); written
/// flat, `{"name", "mean", "std", "median", "min", "max"}` (no `median` in records written
/// before spreads carried it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParamSpread {
    pub name: String,
    #[serde(flatten)]
    pub spread: Spread,
}

/// One cluster: its representative design, size and parameter spread.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Cluster {
    /// Position in `Clustering::clusters` (clusters are ordered by representative id).
    pub index: usize,
    /// The member design nearest the centroid (ties: smaller id).
    pub representative_id: u32,
    pub representative: DesignParams,
    pub size: usize,
    /// Centroid in normalised coordinates (each parameter divided by its range).
    pub centroid: [f64; 8],
    /// Within-cluster sum of squared normalised distances to the centroid.
    pub inertia: f64,
    pub spread: Vec<ParamSpread>,
    /// Ids of the member designs, ascending.
    pub members: Vec<u32>,
}

/// Result of K-means over a design set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Clustering {
    pub settings: ClusterSettings,
    pub design_count: usize,
    /// Total within-cluster sum of squares, normalised coordinates.
    pub inertia: f64,
    /// Restart that gave the lowest inertia, its Lloyd iterations and whether it converged
    /// (no assignment changed) before `max_iterations`.
    pub best_restart: usize,
    pub iterations: usize,
    pub converged: bool,
    /// Inertia of every restart, in restart order.
    pub restart_inertias: Vec<f64>,
    pub clusters: Vec<Cluster>,
}

impl Clustering {
    /// The cluster holding a design id, if the id was clustered.
    pub fn cluster_of(&self, id: u32) -> Option<&Cluster> {
        self.clusters
            .iter()
            .find(|c| c.members.binary_search(&id).is_ok())
    }
}

impl fmt::Display for Clustering {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let s = &self.settings;
        writeln!(
            f,
            "K-means: K = {} over {} designs, seed {}, {} restarts (best: restart {}, {} Lloyd iterations, {})",
            s.k,
            self.design_count,
            s.seed,
            s.restarts,
            self.best_restart,
            self.iterations,
            if self.converged {
                "converged"
            } else {
                "iteration cap reached"
            }
        )?;
        writeln!(
            f,
            "inertia (within-cluster sum of squares, normalised parameters): {:.4}",
            self.inertia
        )?;
        let mut sizes: Vec<usize> = self.clusters.iter().map(|c| c.size).collect();
        sizes.sort_unstable();
        if let (Some(min), Some(max)) = (sizes.first(), sizes.last()) {
            writeln!(
                f,
                "cluster sizes: min {min}, median {}, max {max}",
                sizes[sizes.len() / 2]
            )?;
        }
        // The paper's sensitivity view: how much each parameter still varies inside a cluster
        // (the same reading a study shows).
        write!(
            f,
            "within-cluster spread ratio (size-weighted std / range over the designs):"
        )?;
        for s in self.sensitivity().unwrap_or_default() {
            match s.within_cluster_std_over_range {
                Some(r) => write!(f, " {} {r:.3}", s.parameter)?,
                None => write!(f, " {} -", s.parameter)?,
            }
        }
        let reps: Vec<String> = self
            .clusters
            .iter()
            .map(|c| c.representative_id.to_string())
            .collect();
        write!(f, "\nrepresentative design ids: {}", reps.join(" "))
    }
}

/// How much one parameter still varies inside the clusters (the paper's sensitivity reading,
/// §III-B), against how much it varies over the whole design set; both normalised by the
/// parameter's range over the design set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParamSensitivity {
    pub parameter: String,
    /// 1 = the parameter that varies most within clusters (ties: Table III order).
    pub rank: usize,
    /// Max − min of the parameter over the design set, in its unit (deg or mm).
    pub range: f64,
    /// Size-weighted mean over the clusters of the within-cluster (population) std, in the
    /// parameter's unit: Σ_c n_c·std_c / N.
    pub within_cluster_std: f64,
    /// Population std over the whole design set, in the parameter's unit.
    pub total_std: f64,
    /// `within_cluster_std / range`; `None` when the range is 0.
    pub within_cluster_std_over_range: Option<f64>,
    /// `total_std / range`; `None` when the range is 0.
    pub total_std_over_range: Option<f64>,
}

/// The per-parameter sensitivity of a clustering from its clusters' sizes and spreads (one
/// `ParamSpread` per parameter, in the same order in every cluster), ranked by
/// `within_cluster_std_over_range`, largest first. The whole set's std follows exactly from
/// the clusters' (size, mean, std) by the law of total variance, its range from their min and
/// max. `None` when there is no cluster, a cluster is empty, or the spreads disagree on the
/// parameters.
pub fn sensitivity(clusters: &[(usize, &[ParamSpread])]) -> Option<Vec<ParamSensitivity>> {
    let (_, first) = clusters.first()?;
    let names: Vec<&str> = first.iter().map(|s| s.name.as_str()).collect();
    if clusters.iter().any(|(n, spread)| {
        *n == 0
            || spread.len() != names.len()
            || spread.iter().zip(&names).any(|(s, name)| s.name != *name)
    }) {
        return None;
    }
    let total: usize = clusters.iter().map(|(n, _)| n).sum();
    let n_total = total as f64;
    let mut out: Vec<ParamSensitivity> = names
        .iter()
        .enumerate()
        .map(|(p, name)| {
            let mean = clusters
                .iter()
                .map(|(n, s)| *n as f64 * s[p].spread.mean)
                .sum::<f64>()
                / n_total;
            let var = clusters
                .iter()
                .map(|(n, s)| {
                    let s = &s[p].spread;
                    *n as f64 * (s.std.powi(2) + (s.mean - mean).powi(2))
                })
                .sum::<f64>()
                / n_total;
            let within = clusters
                .iter()
                .map(|(n, s)| *n as f64 * s[p].spread.std)
                .sum::<f64>()
                / n_total;
            let min = clusters
                .iter()
                .map(|(_, s)| s[p].spread.min)
                .fold(f64::INFINITY, f64::min);
            let max = clusters
                .iter()
                .map(|(_, s)| s[p].spread.max)
                .fold(f64::NEG_INFINITY, f64::max);
            let range = max - min;
            let over = |v: f64| (range > 0.0).then(|| v / range);
            ParamSensitivity {
                parameter: name.to_string(),
                rank: 0,
                range,
                within_cluster_std: within,
                total_std: var.sqrt(),
                within_cluster_std_over_range: over(within),
                total_std_over_range: over(var.sqrt()),
            }
        })
        .collect();
    // Stable: equal values keep Table III order; a zero range (None) ranks last.
    out.sort_by(|a, b| {
        let key = |s: &ParamSensitivity| s.within_cluster_std_over_range.unwrap_or(-1.0);
        key(b).total_cmp(&key(a))
    });
    for (i, s) in out.iter_mut().enumerate() {
        s.rank = i + 1;
    }
    Some(out)
}

impl Clustering {
    /// The per-parameter sensitivity of this clustering (see [`sensitivity`]).
    pub fn sensitivity(&self) -> Option<Vec<ParamSensitivity>> {
        let clusters: Vec<(usize, &[ParamSpread])> = self
            .clusters
            .iter()
            .map(|c| (c.size, c.spread.as_slice()))
            .collect();
        sensitivity(&clusters)
    }
}

type Point = [f64; 8];

#[inline]
fn dist2(a: &Point, b: &Point) -> f64 {
    let mut s = 0.0;
    for i in 0..8 {
        let d = a[i] - b[i];
        s += d * d;
    }
    s
}

/// Clusters `designs` into `settings.k` groups; deterministic for a seed whatever the thread count.
pub fn cluster(designs: &[Design], settings: &ClusterSettings) -> Result<Clustering, DesignError> {
    let setting = |name, value: usize, message: String| DesignError::Setting {
        name,
        value: value.to_string(),
        message,
    };
    let distinct = designs
        .iter()
        .map(|d| d.params.values().map(f64::to_bits))
        .collect::<HashSet<_>>()
        .len();
    if settings.k == 0 || settings.k > distinct {
        return Err(setting(
            "k",
            settings.k,
            format!(
                "must be between 1 and the number of distinct designs ({distinct} of {})",
                designs.len()
            ),
        ));
    }
    if settings.restarts == 0 {
        return Err(setting("restarts", 0, "must be at least 1".into()));
    }
    if settings.max_iterations == 0 {
        return Err(setting("max_iterations", 0, "must be at least 1".into()));
    }
    let points: Vec<Point> = designs.iter().map(|d| d.params.normalised()).collect();
    // Each restart owns an RNG stream derived from (seed, restart), so running them in parallel
    // gives the same runs as running them one after the other.
    let runs: Vec<Run> = (0..settings.restarts)
        .into_par_iter()
        .map(|r| {
            let mut rng = ChaCha8Rng::seed_from_u64(settings.seed);
            rng.set_stream(r as u64);
            kmeans(&points, settings.k, settings.max_iterations, &mut rng)
        })
        .collect();
    let best_restart = (0..runs.len())
        .min_by(|&a, &b| runs[a].inertia.total_cmp(&runs[b].inertia))
        .unwrap_or(0);
    let restart_inertias = runs.iter().map(|r| r.inertia).collect();
    let best = &runs[best_restart];
    let mut clusters = describe(designs, &points, best);
    clusters.sort_by_key(|c| c.representative_id);
    for (i, c) in clusters.iter_mut().enumerate() {
        c.index = i;
    }
    Ok(Clustering {
        settings: settings.clone(),
        design_count: designs.len(),
        inertia: best.inertia,
        best_restart,
        iterations: best.iterations,
        converged: best.converged,
        restart_inertias,
        clusters,
    })
}

/// One k-means run: final centres, labels, inertia.
struct Run {
    centers: Vec<Point>,
    labels: Vec<usize>,
    inertia: f64,
    iterations: usize,
    converged: bool,
}

fn kmeans(points: &[Point], k: usize, max_iterations: usize, rng: &mut ChaCha8Rng) -> Run {
    let mut centers = kmeans_plus_plus(points, k, rng);
    let n = points.len();
    let mut labels = vec![usize::MAX; n];
    let mut d2 = vec![0.0; n];
    let mut sums = vec![[0.0; 8]; k];
    let mut sizes = vec![0usize; k];
    let mut iterations = 0;
    let mut converged = false;
    while iterations < max_iterations {
        iterations += 1;
        let mut changed = 0;
        for (i, x) in points.iter().enumerate() {
            let (best, best_d2) = nearest(x, &centers);
            if best != labels[i] {
                labels[i] = best;
                changed += 1;
            }
            d2[i] = best_d2;
        }
        if changed == 0 {
            converged = true;
            break;
        }
        update_centers(
            points,
            &mut labels,
            &mut d2,
            &mut centers,
            &mut sums,
            &mut sizes,
        );
    }
    if !converged {
        // The last update moved the centres: re-assign so labels, centres and inertia agree.
        for (i, x) in points.iter().enumerate() {
            (labels[i], d2[i]) = nearest(x, &centers);
        }
        update_centers(
            points,
            &mut labels,
            &mut d2,
            &mut centers,
            &mut sums,
            &mut sizes,
        );
    }
    let inertia = points
        .iter()
        .zip(&labels)
        .map(|(x, &l)| dist2(x, &centers[l]))
        .sum();
    Run {
        centers,
        labels,
        inertia,
        iterations,
        converged,
    }
}

/// Nearest centre and its squared distance (ties: lower index).
#[inline]
fn nearest(x: &Point, centers: &[Point]) -> (usize, f64) {
    let mut best = 0;
    let mut best_d2 = f64::INFINITY;
    for (j, c) in centers.iter().enumerate() {
        let d = dist2(x, c);
        if d < best_d2 {
            best = j;
            best_d2 = d;
        }
    }
    (best, best_d2)
}

/// Centres become their members' means; an empty cluster takes the point farthest from its own
/// centre (from a cluster with more than one member), as scikit-learn does.
fn update_centers(
    points: &[Point],
    labels: &mut [usize],
    d2: &mut [f64],
    centers: &mut [Point],
    sums: &mut [Point],
    sizes: &mut [usize],
) {
    sums.fill([0.0; 8]);
    sizes.fill(0);
    for (x, &l) in points.iter().zip(labels.iter()) {
        sizes[l] += 1;
        for i in 0..8 {
            sums[l][i] += x[i];
        }
    }
    for empty in 0..centers.len() {
        if sizes[empty] > 0 {
            continue;
        }
        let far = (0..points.len())
            .filter(|&i| sizes[labels[i]] > 1)
            .max_by(|&a, &b| d2[a].total_cmp(&d2[b]).then(b.cmp(&a)))
            .expect("k ≤ distinct points leaves a cluster with two members");
        let from = labels[far];
        sizes[from] -= 1;
        for i in 0..8 {
            sums[from][i] -= points[far][i];
        }
        labels[far] = empty;
        d2[far] = 0.0;
        sizes[empty] = 1;
        sums[empty] = points[far];
    }
    for j in 0..centers.len() {
        for i in 0..8 {
            centers[j][i] = sums[j][i] / sizes[j] as f64;
        }
    }
}

/// Greedy k-means++ (as in scikit-learn): each new centre is the best of 2 + ln k candidates
/// sampled proportionally to the squared distance to the nearest chosen centre.
fn kmeans_plus_plus(points: &[Point], k: usize, rng: &mut ChaCha8Rng) -> Vec<Point> {
    let n = points.len();
    let trials = 2 + (k as f64).ln() as usize;
    let mut centers = Vec::with_capacity(k);
    centers.push(points[rng.random_range(0..n)]);
    let mut closest: Vec<f64> = points.iter().map(|x| dist2(x, &centers[0])).collect();
    let mut cumulative = vec![0.0; n];
    let mut trial_d2 = vec![0.0; n];
    let mut best_d2 = vec![0.0; n];
    while centers.len() < k {
        let mut total = 0.0;
        for (c, d) in cumulative.iter_mut().zip(&closest) {
            total += d;
            *c = total;
        }
        let mut best_potential = f64::INFINITY;
        let mut best_candidate = 0;
        for _ in 0..trials {
            let target = rng.random::<f64>() * total;
            // First point whose cumulative weight exceeds the target: its own weight is positive,
            // so an already chosen point (weight 0) is never drawn again.
            let mut c = cumulative.partition_point(|&w| w <= target);
            if c == n {
                // Rounding put the target at the very end: take the last point with weight.
                c = closest.iter().rposition(|&d| d > 0.0).unwrap_or(n - 1);
            }
            let mut potential = 0.0;
            for ((t, x), d) in trial_d2.iter_mut().zip(points).zip(&closest) {
                *t = d.min(dist2(x, &points[c]));
                potential += *t;
            }
            if potential < best_potential {
                best_potential = potential;
                best_candidate = c;
                std::mem::swap(&mut best_d2, &mut trial_d2);
            }
        }
        centers.push(points[best_candidate]);
        std::mem::swap(&mut closest, &mut best_d2);
    }
    centers
}

/// Per-cluster representative, size, spread and members.
fn describe(designs: &[Design], points: &[Point], run: &Run) -> Vec<Cluster> {
    let k = run.centers.len();
    let mut members: Vec<Vec<usize>> = vec![Vec::new(); k];
    for (i, &l) in run.labels.iter().enumerate() {
        members[l].push(i);
    }
    (0..k)
        .map(|j| {
            let idx = &members[j];
            let center = &run.centers[j];
            let rep = *idx
                .iter()
                .min_by(|&&a, &&b| {
                    dist2(&points[a], center)
                        .total_cmp(&dist2(&points[b], center))
                        .then(designs[a].id.cmp(&designs[b].id))
                })
                .expect("clusters are never empty");
            let spread = PARAMETERS
                .iter()
                .enumerate()
                .map(|(p, spec)| {
                    let values: Vec<f64> =
                        idx.iter().map(|&i| designs[i].params.values()[p]).collect();
                    ParamSpread {
                        name: spec.name.to_string(),
                        spread: Spread::of(&values)
                            .expect("clusters are never empty and design parameters are finite"),
                    }
                })
                .collect();
            let mut ids: Vec<u32> = idx.iter().map(|&i| designs[i].id).collect();
            ids.sort_unstable();
            Cluster {
                index: j,
                representative_id: designs[rep].id,
                representative: designs[rep].params,
                size: idx.len(),
                centroid: *center,
                inertia: idx.iter().map(|&i| dist2(&points[i], center)).sum(),
                spread,
                members: ids,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::doe::{DoeSettings, generate};

    fn designs(n: usize, seed: u64) -> Vec<Design> {
        generate(&DoeSettings::new(n, seed), &|_| Ok(()), None)
            .unwrap()
            .0
    }

    fn at(id: u32, v: [f64; 8]) -> Design {
        Design {
            id,
            params: DesignParams::from_values(v),
        }
    }

    #[test]
    fn two_obvious_groups_are_found_exactly() {
        // Two tight groups at opposite corners of the grid; k = 2 must split them, and each
        // representative is the member nearest the group mean.
        let lo = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let hi = [14.0, 30.0, 30.0, 40.0, 50.0, 50.0, 50.0, 100.0];
        let mut set = Vec::new();
        for (i, d) in [0.0, 5.0, 10.0].iter().enumerate() {
            let mut a = lo;
            a[1] = *d;
            set.push(at(10 + i as u32, a));
            let mut b = hi;
            b[2] = 30.0 - d;
            set.push(at(20 + i as u32, b));
        }
        let c = cluster(&set, &ClusterSettings::new(2, 1)).unwrap();
        assert_eq!(c.clusters.len(), 2);
        assert_eq!(c.clusters[0].members, vec![10, 11, 12]);
        assert_eq!(c.clusters[1].members, vec![20, 21, 22]);
        assert_eq!(c.clusters[0].representative_id, 11);
        assert_eq!(c.clusters[1].representative_id, 21);
        // Within-cluster SS: offsets 0, 5, 10 mm of 30 mm → normalised 0, 1/6, 1/3 about 1/6: 2·(1/6)², per group.
        let expected = 2.0 * 2.0 * (1.0f64 / 6.0).powi(2);
        assert!(
            (c.inertia - expected).abs() < 1e-12,
            "{} vs {expected}",
            c.inertia
        );
        let s = &c.clusters[0].spread[1].spread;
        assert_eq!(
            (s.min, s.max, s.mean, s.median),
            (0.0, 10.0, 5.0, Some(5.0))
        );
        // Population std of {0, 5, 10}.
        assert!((s.std - (50.0f64 / 3.0).sqrt()).abs() < 1e-12);
    }

    #[test]
    fn deterministic_and_thread_count_independent() {
        let set = designs(1000, 4);
        let settings = ClusterSettings::new(20, 8);
        let a = cluster(&set, &settings).unwrap();
        let one_thread = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let b = one_thread.install(|| cluster(&set, &settings).unwrap());
        assert_eq!(a, b);
        let c = cluster(&set, &ClusterSettings::new(20, 9)).unwrap();
        assert_ne!(a.restart_inertias, c.restart_inertias);
    }

    #[test]
    fn result_is_a_consistent_lloyd_fixed_point() {
        let set = designs(2000, 6);
        let c = cluster(&set, &ClusterSettings::new(50, 3)).unwrap();
        assert!(c.converged);
        assert_eq!(c.clusters.iter().map(|c| c.size).sum::<usize>(), 2000);
        let best = c
            .restart_inertias
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min);
        assert_eq!(c.inertia, best);
        let total: f64 = c.clusters.iter().map(|c| c.inertia).sum();
        // Same sum in a different order: relative rounding only.
        assert!((total - c.inertia).abs() < 1e-9 * c.inertia);
        let centroids: Vec<Point> = c.clusters.iter().map(|c| c.centroid).collect();
        for cl in &c.clusters {
            let members: Vec<&Design> = cl.members.iter().map(|&id| &set[id as usize]).collect();
            // Every member is nearest its own centroid (a Lloyd fixed point).
            for d in &members {
                let (j, _) = nearest(&d.params.normalised(), &centroids);
                assert_eq!(j, cl.index, "design {} closer to another centroid", d.id);
            }
            // The representative is the member nearest the centroid, ties by id.
            let rep = members
                .iter()
                .min_by(|a, b| {
                    dist2(&a.params.normalised(), &cl.centroid)
                        .total_cmp(&dist2(&b.params.normalised(), &cl.centroid))
                        .then(a.id.cmp(&b.id))
                })
                .unwrap();
            assert_eq!(rep.id, cl.representative_id);
            assert_eq!(rep.params, cl.representative);
            // The centroid is the members' mean, matching the reported spread means.
            for (p, s) in cl.spread.iter().enumerate() {
                assert!((s.spread.mean / PARAMETERS[p].max - cl.centroid[p]).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn sensitivity_matches_a_direct_computation_over_the_set() {
        let set = designs(600, 5);
        let c = cluster(&set, &ClusterSettings::new(7, 2)).unwrap();
        let sens = c.sensitivity().unwrap();
        assert_eq!(sens.len(), 8);
        assert_eq!(
            sens.iter().map(|s| s.rank).collect::<Vec<_>>(),
            (1..=8).collect::<Vec<_>>()
        );
        for s in &sens {
            let p = PARAMETERS
                .iter()
                .position(|spec| spec.name == s.parameter)
                .unwrap();
            let values: Vec<f64> = set.iter().map(|d| d.params.values()[p]).collect();
            let n = values.len() as f64;
            let mean = values.iter().sum::<f64>() / n;
            let std = (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n).sqrt();
            let range = values.iter().copied().fold(f64::NEG_INFINITY, f64::max)
                - values.iter().copied().fold(f64::INFINITY, f64::min);
            // Within-cluster std straight from the members.
            let within = c
                .clusters
                .iter()
                .map(|cl| {
                    let v: Vec<f64> = cl
                        .members
                        .iter()
                        .map(|&id| set[id as usize].params.values()[p])
                        .collect();
                    let m = v.iter().sum::<f64>() / v.len() as f64;
                    (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / v.len() as f64).sqrt()
                        * v.len() as f64
                })
                .sum::<f64>()
                / n;
            assert_eq!(s.range, range);
            assert!(
                (s.total_std - std).abs() < 1e-12 * std,
                "{} vs {std}",
                s.total_std
            );
            assert!((s.within_cluster_std - within).abs() < 1e-12 * within);
            assert!((s.within_cluster_std_over_range.unwrap() - within / range).abs() < 1e-12);
            assert!((s.total_std_over_range.unwrap() - std / range).abs() < 1e-12);
            // Clustering can only reduce the spread.
            assert!(s.within_cluster_std < s.total_std);
        }
        assert!(
            sens.windows(2)
                .all(|w| w[0].within_cluster_std_over_range >= w[1].within_cluster_std_over_range)
        );
        // Inconsistent input gives no reading instead of a wrong one.
        assert_eq!(sensitivity(&[]), None);
        let spread = &c.clusters[0].spread;
        assert_eq!(sensitivity(&[(0, spread.as_slice())]), None);
        assert_eq!(
            sensitivity(&[(3, spread.as_slice()), (2, &spread[..7])]),
            None
        );
        // A parameter that never varies has no normalised value and ranks last.
        let mut flat = spread.clone();
        flat[0].spread = Spread::of(&[4.0, 4.0]).unwrap();
        let one = sensitivity(&[(5, flat.as_slice()), (2, flat.as_slice())]).unwrap();
        let last = one.last().unwrap();
        assert_eq!(
            (last.parameter.as_str(), last.rank),
            (PARAMETERS[0].name, 8)
        );
        assert_eq!(
            (last.range, last.within_cluster_std_over_range),
            (0.0, None)
        );
        assert_eq!(last.total_std_over_range, None);
    }

    #[test]
    fn k_equal_to_the_number_of_designs_gives_singletons() {
        // Forces empty clusters along the way whenever k-means++ would pick close centres.
        let set = designs(40, 2);
        let c = cluster(&set, &ClusterSettings::new(40, 1)).unwrap();
        assert!(
            c.clusters
                .iter()
                .all(|c| c.size == 1 && c.members == vec![c.representative_id])
        );
        assert_eq!(c.inertia, 0.0);
    }

    #[test]
    fn bad_settings_are_errors() {
        let set = designs(10, 1);
        for (settings, field) in [
            (ClusterSettings::new(0, 1), "k"),
            (ClusterSettings::new(11, 1), "k"),
            (
                ClusterSettings {
                    restarts: 0,
                    ..ClusterSettings::new(2, 1)
                },
                "restarts",
            ),
        ] {
            let err = cluster(&set, &settings).unwrap_err().to_string();
            assert!(err.contains(&format!("setting {field}")), "{err}");
        }
        let mut twins = set.clone();
        twins[1].params = twins[0].params;
        let err = cluster(&twins, &ClusterSettings::new(10, 1))
            .unwrap_err()
            .to_string();
        assert!(err.contains("9 of 10"), "{err}");
    }
}
