//! Pareto dominance (minimisation), Deb's constrained domination, fast non-dominated
//! sorting and crowding distance.

use serde::{Deserialize, Serialize};

/// Result of evaluating one candidate: objectives to minimise and its constraint violation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    /// Objective values to minimise; not consulted when the candidate is infeasible.
    pub objectives: Vec<f64>,
    /// Total constraint violation, >= 0; exactly 0 means feasible.
    pub violation: f64,
}

impl Evaluation {
    /// A feasible evaluation with the given objectives.
    pub fn feasible(objectives: Vec<f64>) -> Self {
        Self {
            objectives,
            violation: 0.0,
        }
    }

    /// An infeasible evaluation: no objective values (they would be fake), only a violation.
    pub fn infeasible(violation: f64) -> Self {
        Self {
            objectives: Vec::new(),
            violation,
        }
    }

    /// True when the violation is zero.
    pub fn is_feasible(&self) -> bool {
        self.violation == 0.0
    }
}

/// Pareto dominance for minimisation: `a` is nowhere worse and somewhere better than `b`.
///
/// Points of different dimension are incomparable (neither dominates).
pub fn dominates(a: &[f64], b: &[f64]) -> bool {
    if a.len() != b.len() {
        return false;
    }
    let mut strictly_better = false;
    for (x, y) in a.iter().zip(b) {
        if x > y || x.is_nan() || y.is_nan() {
            return false;
        }
        if x < y {
            strictly_better = true;
        }
    }
    strictly_better
}

/// Deb's constrained domination: feasible beats infeasible, among infeasible the smaller
/// violation wins, among feasible plain Pareto dominance decides.
pub fn constrained_dominates(a: &Evaluation, b: &Evaluation) -> bool {
    match (a.is_feasible(), b.is_feasible()) {
        (true, true) => dominates(&a.objectives, &b.objectives),
        (true, false) => true,
        (false, true) => false,
        (false, false) => a.violation < b.violation,
    }
}

/// Outcome of comparing two candidates under a dominance relation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Relation {
    FirstDominates,
    SecondDominates,
    Neither,
}

/// Pareto relation of two objective vectors in a single pass.
fn pareto_relation(a: &[f64], b: &[f64]) -> Relation {
    if a.len() != b.len() {
        return Relation::Neither;
    }
    let (mut a_better, mut b_better) = (false, false);
    for (x, y) in a.iter().zip(b) {
        if x.is_nan() || y.is_nan() {
            return Relation::Neither;
        }
        a_better |= x < y;
        b_better |= y < x;
        if a_better && b_better {
            return Relation::Neither;
        }
    }
    match (a_better, b_better) {
        (true, false) => Relation::FirstDominates,
        (false, true) => Relation::SecondDominates,
        _ => Relation::Neither,
    }
}

/// Deb's constrained relation of two evaluations in a single pass.
fn constrained_relation(a: &Evaluation, b: &Evaluation) -> Relation {
    match (a.is_feasible(), b.is_feasible()) {
        (true, true) => pareto_relation(&a.objectives, &b.objectives),
        (true, false) => Relation::FirstDominates,
        (false, true) => Relation::SecondDominates,
        (false, false) if a.violation < b.violation => Relation::FirstDominates,
        (false, false) if b.violation < a.violation => Relation::SecondDominates,
        (false, false) => Relation::Neither,
    }
}

/// Fast non-dominated sort (Deb et al. 2002) for any strict partial order `dominates(i, j)`
/// on `0..n`: returns the fronts, each an ascending list of indices, best front first.
pub fn sort_by_dominance(n: usize, dominates: impl Fn(usize, usize) -> bool) -> Vec<Vec<usize>> {
    sort_by_relation(n, |i, j| {
        if dominates(i, j) {
            Relation::FirstDominates
        } else if dominates(j, i) {
            Relation::SecondDominates
        } else {
            Relation::Neither
        }
    })
}

fn sort_by_relation(n: usize, relation: impl Fn(usize, usize) -> Relation) -> Vec<Vec<usize>> {
    let mut dominated_count = vec![0usize; n];
    let mut dominated_sets: Vec<Vec<usize>> = vec![Vec::new(); n];
    for i in 0..n {
        for j in (i + 1)..n {
            match relation(i, j) {
                Relation::FirstDominates => {
                    dominated_sets[i].push(j);
                    dominated_count[j] += 1;
                }
                Relation::SecondDominates => {
                    dominated_sets[j].push(i);
                    dominated_count[i] += 1;
                }
                Relation::Neither => {}
            }
        }
    }
    let mut fronts = Vec::new();
    let mut current: Vec<usize> = (0..n).filter(|&i| dominated_count[i] == 0).collect();
    while !current.is_empty() {
        let mut next = Vec::new();
        for &p in &current {
            for &q in &dominated_sets[p] {
                dominated_count[q] -= 1;
                if dominated_count[q] == 0 {
                    next.push(q);
                }
            }
        }
        // Ascending order makes the output independent of the discovery order.
        next.sort_unstable();
        fronts.push(std::mem::replace(&mut current, next));
    }
    fronts
}

/// Fast non-dominated sort of objective vectors (minimisation); exact duplicates share a front.
pub fn fast_non_dominated_sort(points: &[Vec<f64>]) -> Vec<Vec<usize>> {
    sort_by_relation(points.len(), |i, j| pareto_relation(&points[i], &points[j]))
}

/// Non-dominated sort under Deb's constrained domination.
pub fn constrained_non_dominated_sort(evaluations: &[Evaluation]) -> Vec<Vec<usize>> {
    sort_by_relation(evaluations.len(), |i, j| {
        constrained_relation(&evaluations[i], &evaluations[j])
    })
}

/// Indices (ascending) of the points no other point dominates; duplicates are all kept.
pub fn non_dominated(points: &[Vec<f64>]) -> Vec<usize> {
    if points
        .iter()
        .all(|p| p.len() == 2 && !p.iter().any(|v| v.is_nan()))
    {
        return non_dominated_2d(points);
    }
    (0..points.len())
        .filter(|&i| !points.iter().any(|q| dominates(q, &points[i])))
        .collect()
}

/// O(n log n) sweep for two objectives: sort by (f0, f1) and keep points whose f1 beats
/// every point with a strictly smaller f0.
fn non_dominated_2d(points: &[Vec<f64>]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..points.len()).collect();
    // Adding 0.0 folds -0.0 into 0.0, so the order agrees with `==` used for grouping.
    let cmp = |x: f64, y: f64| (x + 0.0).total_cmp(&(y + 0.0));
    order.sort_by(|&a, &b| cmp(points[a][0], points[b][0]).then(cmp(points[a][1], points[b][1])));
    let mut keep = Vec::new();
    let mut best_f1_before = f64::INFINITY;
    let mut start = 0;
    while start < order.len() {
        // A group shares f0; its first member has the group's smallest f1.
        let f0 = points[order[start]][0];
        let mut end = start;
        while end < order.len() && points[order[end]][0] == f0 {
            end += 1;
        }
        let group_min = points[order[start]][1];
        // A point with smaller f0 and equal f1 already dominates, hence the strict test.
        // (+inf f1 with no predecessor is still non-dominated.)
        if group_min < best_f1_before || (best_f1_before == f64::INFINITY && start == 0) {
            keep.extend(
                order[start..end]
                    .iter()
                    .copied()
                    .filter(|&i| points[i][1] == group_min),
            );
        }
        best_f1_before = best_f1_before.min(group_min);
        start = end;
    }
    keep.sort_unstable();
    keep
}

/// Crowding distance of the members of one front (indices into `points`), aligned with `front`.
///
/// Boundary points of each objective get +inf; each objective's gaps are normalised by its
/// range on the front (an objective with zero range contributes nothing). Exact duplicates
/// are collapsed first: the first copy (in `front` order) gets the distance, the other
/// copies get 0, so a cloned point cannot crowd out a distinct one.
pub fn crowding_distance(points: &[Vec<f64>], front: &[usize]) -> Vec<f64> {
    let mut distance = vec![0.0; front.len()];
    // Positions (into `front`) of the first copy of each distinct point.
    let mut unique: Vec<usize> = Vec::with_capacity(front.len());
    for (pos, &i) in front.iter().enumerate() {
        if !unique.iter().any(|&u| points[front[u]] == points[i]) {
            unique.push(pos);
        }
    }
    if unique.len() <= 2 {
        for &u in &unique {
            distance[u] = f64::INFINITY;
        }
        return distance;
    }
    // The shortest vector bounds the objectives compared (all equal in valid input).
    let n_objectives = unique
        .iter()
        .map(|&u| points[front[u]].len())
        .min()
        .unwrap_or(0);
    let mut order = unique.clone();
    #[allow(clippy::needless_range_loop)] // k indexes the inner vectors, inside a closure
    for k in 0..n_objectives {
        let value = |pos: usize| points[front[pos]][k];
        // Stable sort on the value: ties keep `front` order, so the result is deterministic.
        order.sort_by(|&a, &b| value(a).total_cmp(&value(b)));
        let low = value(order[0]);
        let high = value(order[order.len() - 1]);
        let range = high - low;
        if !(range > 0.0 && range.is_finite()) {
            continue;
        }
        distance[order[0]] = f64::INFINITY;
        distance[order[order.len() - 1]] = f64::INFINITY;
        for w in order.windows(3) {
            distance[w[1]] += (value(w[2]) - value(w[0])) / range;
        }
    }
    distance
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dominance_basics() {
        assert!(dominates(&[0.0, 1.0], &[0.0, 2.0]));
        assert!(
            !dominates(&[0.0, 1.0], &[0.0, 1.0]),
            "equal points do not dominate"
        );
        assert!(!dominates(&[0.0, 2.0], &[1.0, 1.0]));
        assert!(
            !dominates(&[0.0], &[1.0, 1.0]),
            "different dimensions are incomparable"
        );
        assert!(!dominates(&[f64::NAN, 0.0], &[1.0, 1.0]));
    }

    #[test]
    fn constrained_domination_rules() {
        let good = Evaluation::feasible(vec![5.0, 5.0]);
        let better = Evaluation::feasible(vec![1.0, 1.0]);
        let slightly_bad = Evaluation::infeasible(0.1);
        let very_bad = Evaluation::infeasible(3.0);
        assert!(
            constrained_dominates(&good, &slightly_bad),
            "feasible beats infeasible"
        );
        assert!(!constrained_dominates(&slightly_bad, &good));
        assert!(
            constrained_dominates(&slightly_bad, &very_bad),
            "smaller violation wins"
        );
        assert!(!constrained_dominates(&very_bad, &slightly_bad));
        assert!(!constrained_dominates(&very_bad, &very_bad.clone()));
        assert!(
            constrained_dominates(&better, &good),
            "Pareto among feasible"
        );
    }

    #[test]
    fn crowding_hand_computed() {
        // Front (0,4),(1,2),(2,1),(4,0): ranges 4 and 4.
        // (1,2): (2-0)/4 + (4-1)/4 = 1.25; (2,1): (4-1)/4 + (2-0)/4 = 1.25.
        let pts = vec![
            vec![0.0, 4.0],
            vec![2.0, 1.0],
            vec![1.0, 2.0],
            vec![4.0, 0.0],
        ];
        let d = crowding_distance(&pts, &[0, 1, 2, 3]);
        assert!(d[0].is_infinite() && d[3].is_infinite());
        assert!((d[1] - 1.25).abs() < 1e-12 && (d[2] - 1.25).abs() < 1e-12);
    }

    #[test]
    fn crowding_duplicates_get_zero() {
        let pts = vec![
            vec![0.0, 1.0],
            vec![0.5, 0.5],
            vec![0.5, 0.5],
            vec![1.0, 0.0],
        ];
        let d = crowding_distance(&pts, &[0, 1, 2, 3]);
        // Unique set (0,1),(0.5,0.5),(1,0): middle gets 1/1 + 1/1 = 2.
        assert_eq!(d[2], 0.0);
        assert!((d[1] - 2.0).abs() < 1e-12);
        assert!(d[0].is_infinite() && d[3].is_infinite());
        let small = crowding_distance(&pts, &[1, 2]);
        assert_eq!(small, vec![f64::INFINITY, 0.0]);
    }
}
