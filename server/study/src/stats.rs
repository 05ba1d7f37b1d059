//! The statistics of a comparison of studies beside the hypervolumes' spreads
//! ([`jc_design::Spread`]): the two-sided Mann–Whitney U (Wilcoxon rank-sum) test between two samples, computed as SciPy's
//! `scipy.stats.mannwhitneyu(x, y, alternative="two-sided")` computes it by default
//! (`method="auto"`, `use_continuity=True`):
//!
//! - exact when there are no ties and at least one sample has at most 8 values: p = 2 ·
//!   P(U ≥ max(U₁, U₂)) under the exact null distribution of U (every split of the pooled
//!   values equally likely), clipped to 1;
//! - otherwise the normal approximation with tie correction and continuity correction:
//!   z = (max(U₁, U₂) − n₁n₂/2 − 0.5) / σ, σ² = n₁n₂/12 · ((n + 1) − Σ(t³ − t)/(n(n − 1))),
//!   p = 2 · (1 − Φ(z)), clipped to 1 (σ = 0, every value tied, gives p = 1).

use serde::Serialize;

/// How the p-value of a rank test was computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RankMethod {
    /// The exact null distribution of U (no ties, a sample of at most 8).
    Exact,
    /// The normal approximation with tie and continuity corrections.
    Asymptotic,
}

/// The outcome of a two-sided Mann–Whitney U test of `x` against `y`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MannWhitney {
    /// U₁, the statistic of `x` (SciPy's `statistic`): pairs (xᵢ, yⱼ) with xᵢ > yⱼ, ties
    /// counting one half.
    pub u: f64,
    pub p_value: f64,
    pub method: RankMethod,
}

/// Samples larger than this (pooled) are refused: the exact distribution is tabulated in
/// O(n₁ n₂ (n₁ + n₂)).
pub const MAX_RANK_SAMPLE: usize = 1_000;

/// The two-sided Mann–Whitney U test of `x` against `y` (see the module documentation).
/// `None` when a sample is empty, holds a NaN, or the pooled size exceeds [`MAX_RANK_SAMPLE`].
pub fn mann_whitney(x: &[f64], y: &[f64]) -> Option<MannWhitney> {
    let (n1, n2) = (x.len(), y.len());
    if n1 == 0 || n2 == 0 || n1 + n2 > MAX_RANK_SAMPLE {
        return None;
    }
    if x.iter().chain(y).any(|v| v.is_nan()) {
        return None;
    }
    // Average ranks (1-based) of the pooled sample, and the sizes of the tie groups.
    let mut pooled: Vec<(f64, usize)> = x.iter().chain(y).copied().zip(0..).collect();
    pooled.sort_by(|a, b| a.0.total_cmp(&b.0));
    let n = pooled.len();
    let mut ranks = vec![0.0; n];
    let mut tie_sizes = Vec::new();
    let mut start = 0;
    while start < n {
        let mut end = start + 1;
        while end < n && pooled[end].0 == pooled[start].0 {
            end += 1;
        }
        // Positions start..end (0-based) share the mean of ranks start+1 ..= end.
        let rank = (start + 1 + end) as f64 / 2.0;
        for p in &pooled[start..end] {
            ranks[p.1] = rank;
        }
        tie_sizes.push((end - start) as f64);
        start = end;
    }
    let r1: f64 = ranks[..n1].iter().sum();
    let (f1, f2) = (n1 as f64, n2 as f64);
    let u1 = r1 - f1 * (f1 + 1.0) / 2.0;
    let u2 = f1 * f2 - u1;
    let u = u1.max(u2);
    let ties = tie_sizes.iter().any(|&t| t > 1.0);
    let exact = !(n1 > 8 && n2 > 8) && !ties;
    let p = if exact {
        // Without ties U is a whole number.
        2.0 * exact_sf(u.round() as usize, n1, n2)
    } else {
        let nf = n as f64;
        let tie_term: f64 = tie_sizes.iter().map(|t| t * t * t - t).sum();
        let variance = f1 * f2 / 12.0 * ((nf + 1.0) - tie_term / (nf * (nf - 1.0)));
        if variance <= 0.0 {
            1.0
        } else {
            let z = (u - f1 * f2 / 2.0 - 0.5) / variance.sqrt();
            2.0 * normal_sf(z)
        }
    };
    Some(MannWhitney {
        u: u1,
        p_value: p.clamp(0.0, 1.0),
        method: if exact {
            RankMethod::Exact
        } else {
            RankMethod::Asymptotic
        },
    })
}

/// P(U ≥ u) under the null distribution of the U statistic of samples of sizes `m` and `n`
/// without ties: the fraction of the C(m + n, m) splits with U ≥ u.
fn exact_sf(u: usize, m: usize, n: usize) -> f64 {
    let max_u = m * n;
    if u > max_u {
        return 0.0;
    }
    // counts[j][k]: arrangements of j values of the first sample and i of the second with
    // U = k, built up over i (the recursion c(j, i, k) = c(j − 1, i, k − i) + c(j, i − 1, k):
    // the largest pooled value belongs to the first sample, beating all i of the second, or
    // to the second, beating none).
    let mut counts: Vec<Vec<f64>> = (0..=m)
        .map(|_| {
            let mut row = vec![0.0; max_u + 1];
            row[0] = 1.0;
            row
        })
        .collect();
    // i = 0: only U = 0, one arrangement for every j.
    for i in 1..=n {
        // Row j depends on row j − 1 at this i (already updated) and on row j at i − 1.
        for j in 1..=m {
            let (done, rest) = counts.split_at_mut(j);
            let previous = &done[j - 1];
            let row = &mut rest[0];
            for k in (i..=j * i).rev() {
                row[k] += previous[k - i];
            }
        }
    }
    let row = &counts[m];
    let total: f64 = row.iter().sum();
    let tail: f64 = row[u..].iter().sum();
    tail / total
}

/// The standard normal survival function 1 − Φ(z).
pub fn normal_sf(z: f64) -> f64 {
    if z.is_nan() {
        return f64::NAN;
    }
    0.5 * erfc(z / std::f64::consts::SQRT_2)
}

/// The complementary error function, to about 1e-15 absolute (and relative in the tail).
pub fn erfc(x: f64) -> f64 {
    if x < 0.0 {
        return 2.0 - erfc(-x);
    }
    if x < 3.0 {
        // erf(x) = 2/√π · e^(−x²) · Σ (2x²)ⁿ x / (1·3·…·(2n+1)): positive terms only.
        let mut term = x;
        let mut sum = x;
        let two_x2 = 2.0 * x * x;
        let mut k = 0.0;
        loop {
            k += 1.0;
            term *= two_x2 / (2.0 * k + 1.0);
            sum += term;
            if term <= sum * 1e-17 {
                break;
            }
        }
        1.0 - 2.0 / std::f64::consts::PI.sqrt() * (-x * x).exp() * sum
    } else {
        // erfc(x) = e^(−x²)/√π · 1/(x + (1/2)/(x + 1/(x + (3/2)/(x + 2/(x + …))))),
        // evaluated from a deep level back up.
        let mut tail = x;
        for k in (1..=120).rev() {
            tail = x + (k as f64 / 2.0) / tail;
        }
        (-x * x).exp() / std::f64::consts::PI.sqrt() / tail
    }
}
