//! Decision making on a front: picking one point (or a few) out of a set of objective vectors,
//! all minimised, taken as given (no log scale, no unit conversion). Three rules, defined as
//! pymoo 0.6.2 defines them (docs/optimization.md, "Picking a design on the front"):
//!
//! - [`high_tradeoffs`]: pymoo's `HighTradeoffPoints()`, the knees — points whose least
//!   sacrifice per unit gain towards a neighbour is an upper-tail outlier;
//! - [`compromise`]: compromise programming as pymoo's getting-started guide does it, the
//!   achievement scalarising function (ASF) on the objectives normalised by the front's ideal
//!   and nadir points, with the user's weights;
//! - [`pseudo_weights`] and [`pseudo_weight_pick`]: pymoo's `PseudoWeights(w)`.
//!
//! pymoo answers NaN (or raises) on degenerate fronts; here a front of 0, 1 or 2 points, of
//! identical points or with an objective that does not vary gives plain numbers, and "no point"
//! is an empty answer, never an error. The one departure in a defined case: with fewer than 3
//! finite trade-offs there is no knee, where pymoo's answer is decided by rounding. Errors are
//! for malformed input only.

use crate::error::OptimizeError;

/// Radius of the neighbourhood of a point, in objective units (pymoo's `NeighborFinder`
/// `epsilon`, hard-wired to 0.125 by `HighTradeoffPoints` whatever its own `epsilon`).
pub const NEIGHBOURHOOD_RADIUS: f64 = 0.125;

/// The knee reading of a front: each point's trade-off and the points that stand out.
#[derive(Debug, Clone, PartialEq)]
pub struct HighTradeoffs {
    /// Per point, the least sacrifice per unit gain over its neighbours; `None` when no
    /// neighbour gives a finite ratio (every neighbour equal to it, or only worse).
    pub tradeoffs: Vec<Option<f64>>,
    /// The high trade-off points (knees), ascending; empty when no point stands out.
    pub knees: Vec<usize>,
}

/// The high trade-off points of `front` as pymoo's `HighTradeoffPoints()` finds them.
///
/// The neighbours of point i are the points within [`NEIGHBOURHOOD_RADIUS`] of it (i
/// included), or, when those are fewer than min(2 m, n − 1), its min(2 m, n − 1) + 1 nearest
/// points (i included; equal distances are taken in index order). Towards a neighbour j,
/// sacrifice is the sum of the objectives j is worse in, gain the sum of those it is better in;
/// point i's trade-off is the smallest sacrifice / gain over its neighbours (0 / 0 skipped).
/// Among the finite trade-offs, the knees are those at least 2 standard deviations (divisor n)
/// above their mean; when there is none, the largest one if it is more than 1 standard deviation
/// above. Fewer than 3 finite trade-offs, or all of them equal, means no knee.
pub fn high_tradeoffs(front: &[Vec<f64>]) -> Result<HighTradeoffs, OptimizeError> {
    let m = check_front(front)?;
    let n = front.len();
    // pymoo's n_min_neigbors = "auto"; for n = 1 it is 0 and the point is its own only neighbour.
    let min_neighbours = (2 * m).min(n.saturating_sub(1));
    let tradeoffs = (0..n)
        .map(|i| {
            let mut least = None::<f64>;
            for j in neighbours(front, i, min_neighbours) {
                let (mut sacrifice, mut gain) = (Vec::with_capacity(m), Vec::with_capacity(m));
                for (a, b) in front[j].iter().zip(&front[i]) {
                    let d = a - b;
                    sacrifice.push(d.max(0.0));
                    gain.push((-d).max(0.0));
                }
                let (sacrifice, gain) = (numpy_sum(&sacrifice), numpy_sum(&gain));
                if sacrifice == 0.0 && gain == 0.0 {
                    continue; // 0 / 0: this neighbour trades nothing.
                }
                let ratio = sacrifice / gain; // +inf when j is only worse
                least = Some(least.map_or(ratio, |l| l.min(ratio)));
            }
            least.filter(|t| t.is_finite())
        })
        .collect::<Vec<_>>();
    let knees = upper_tail_outliers(&tradeoffs);
    Ok(HighTradeoffs { tradeoffs, knees })
}

/// Point i's neighbourhood (i included), as pymoo's `NeighborFinder` with `consider_2d=False`.
fn neighbours(front: &[Vec<f64>], i: usize, min_neighbours: usize) -> Vec<usize> {
    let squared: Vec<f64> = front
        .iter()
        .map(|p| {
            numpy_sum(
                &p.iter()
                    .zip(&front[i])
                    .map(|(a, b)| (a - b) * (a - b))
                    .collect::<Vec<_>>(),
            )
        })
        .collect();
    let radius2 = NEIGHBOURHOOD_RADIUS * NEIGHBOURHOOD_RADIUS;
    let ball: Vec<usize> = (0..front.len())
        .filter(|&j| squared[j] <= radius2)
        .collect();
    if ball.len() >= min_neighbours {
        return ball;
    }
    let mut nearest: Vec<usize> = (0..front.len()).collect();
    nearest.sort_by(|&a, &b| squared[a].total_cmp(&squared[b]).then(a.cmp(&b)));
    nearest.truncate(min_neighbours + 1);
    nearest
}

/// pymoo's `find_outliers_upper_tail` over the finite values, without its failures and its
/// noise: fewer than 3 finite values is no outlier (pymoo raises on none; two values lie exactly
/// one deviation either side of their mean, so its "more than 1" is decided by rounding), and
/// neither are values all equal (pymoo divides by a zero deviation).
fn upper_tail_outliers(values: &[Option<f64>]) -> Vec<usize> {
    let finite: Vec<(usize, f64)> = values
        .iter()
        .enumerate()
        .filter_map(|(i, v)| v.map(|v| (i, v)))
        .collect();
    let xs: Vec<f64> = finite.iter().map(|&(_, v)| v).collect();
    let (lo, hi) = xs
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &x| {
            (lo.min(x), hi.max(x))
        });
    if xs.len() < 3 || lo == hi {
        return Vec::new();
    }
    let count = xs.len() as f64;
    let mean = numpy_sum(&xs) / count;
    let squares: Vec<f64> = xs.iter().map(|x| (x - mean) * (x - mean)).collect();
    let sigma = (numpy_sum(&squares) / count).sqrt();
    let deviation = |x: f64| (x - mean) / sigma;
    let outliers: Vec<usize> = finite
        .iter()
        .filter(|&&(_, v)| deviation(v) >= 2.0)
        .map(|&(i, _)| i)
        .collect();
    if !outliers.is_empty() {
        return outliers;
    }
    // The largest value, the first of equals, when it is more than one deviation out.
    let (top, value) = finite
        .iter()
        .fold(finite[0], |best, &c| if c.1 > best.1 { c } else { best });
    if deviation(value) > 1.0 {
        vec![top]
    } else {
        Vec::new()
    }
}

/// Every point's pseudo-weights (pymoo's `PseudoWeights`): per objective, the point's distance
/// to the worst value (nadir − f) / (nadir − ideal), divided by their sum over the objectives,
/// so each row sums to 1. An objective that does not vary over the front (ideal = nadir) has
/// every point at its best: distance 1. A point at the nadir in every objective (distances all
/// 0) gets equal weights 1/m.
pub fn pseudo_weights(front: &[Vec<f64>]) -> Result<Vec<Vec<f64>>, OptimizeError> {
    let m = check_front(front)?;
    let (ideal, nadir) = ideal_nadir(front, m);
    Ok(front
        .iter()
        .map(|p| {
            let distance: Vec<f64> = (0..m)
                .map(|k| {
                    if nadir[k] > ideal[k] {
                        (nadir[k] - p[k]) / (nadir[k] - ideal[k])
                    } else {
                        1.0
                    }
                })
                .collect();
            let total = numpy_sum(&distance);
            if total > 0.0 {
                distance.iter().map(|d| d / total).collect()
            } else {
                vec![1.0 / m as f64; m]
            }
        })
        .collect())
}

/// The point `PseudoWeights(w).do(F)` picks: the one whose pseudo-weights are nearest the
/// (normalised, see [`normalise_weights`]) `weights` in the L1 norm, the first of equals.
/// `None` for an empty front.
pub fn pseudo_weight_pick(
    front: &[Vec<f64>],
    weights: &[f64],
) -> Result<Option<usize>, OptimizeError> {
    let rows = pseudo_weights(front)?;
    let w = normalise_weights(weights, front.first().map_or(weights.len(), Vec::len))?;
    let distance: Vec<f64> = rows
        .iter()
        .map(|row| {
            numpy_sum(
                &row.iter()
                    .zip(&w)
                    .map(|(p, w)| (p - w).abs())
                    .collect::<Vec<_>>(),
            )
        })
        .collect();
    Ok(first_min(&distance))
}

/// Each point's achievement scalarising function for compromise programming, as pymoo's
/// getting-started guide computes it: `ASF().do(nF, 1 / w)` with nF = (F − ideal) / (nadir −
/// ideal) over the front, i.e. max over the objectives of nF_k / (1 / w_k) (plain ASF, not the
/// augmented AASF; utopian point 0). An objective that does not vary has nF = 0; a zero weight
/// makes its objective count 0. Weights are normalised ([`normalise_weights`]).
pub fn compromise_asf(front: &[Vec<f64>], weights: &[f64]) -> Result<Vec<f64>, OptimizeError> {
    let m = check_front(front)?;
    let w = normalise_weights(weights, if front.is_empty() { weights.len() } else { m })?;
    let (ideal, nadir) = ideal_nadir(front, m);
    Ok(front
        .iter()
        .map(|p| {
            (0..m)
                .map(|k| {
                    let normalised = if nadir[k] > ideal[k] {
                        (p[k] - ideal[k]) / (nadir[k] - ideal[k])
                    } else {
                        0.0
                    };
                    // Divided by 1 / w as pymoo does (not multiplied by w), for the same rounding.
                    normalised / (1.0 / w[k])
                })
                .fold(f64::NEG_INFINITY, f64::max)
        })
        .collect())
}

/// The compromise point: the smallest [`compromise_asf`], the first of equals; `None` for an
/// empty front.
pub fn compromise(front: &[Vec<f64>], weights: &[f64]) -> Result<Option<usize>, OptimizeError> {
    Ok(first_min(&compromise_asf(front, weights)?))
}

/// Checks the user's weights — one per objective, finite, ≥ 0, not all 0 — and scales them to
/// sum 1 (pymoo's guide asks for weights summing to one; `PseudoWeights` compares them as given
/// with pseudo-weights that do).
pub fn normalise_weights(weights: &[f64], objectives: usize) -> Result<Vec<f64>, OptimizeError> {
    let bad = |reason: String| OptimizeError::Weights { reason };
    if weights.len() != objectives {
        return Err(bad(format!(
            "{} given, one per objective needed ({objectives})",
            weights.len()
        )));
    }
    if let Some(w) = weights.iter().find(|w| !w.is_finite() || **w < 0.0) {
        return Err(bad(format!("{w} is not a finite number >= 0")));
    }
    let total = numpy_sum(weights);
    if total <= 0.0 {
        return Err(bad("all are 0; at least one must be positive".into()));
    }
    Ok(weights.iter().map(|w| w / total).collect())
}

/// Checks every point is finite and of one dimension with at least 2 objectives; returns that
/// dimension (2 for an empty front, which every rule answers with nothing).
fn check_front(front: &[Vec<f64>]) -> Result<usize, OptimizeError> {
    let Some(first) = front.first() else {
        return Ok(2);
    };
    let m = first.len();
    for (index, p) in front.iter().enumerate() {
        let reason = if p.len() != m {
            format!("has {} objectives, point 0 has {m}", p.len())
        } else if m < 2 {
            format!("has {m} objective; a front needs at least 2")
        } else if p.iter().any(|v| !v.is_finite()) {
            "has a non-finite objective".to_string()
        } else {
            continue;
        };
        return Err(OptimizeError::Point {
            what: "front",
            index,
            reason,
        });
    }
    Ok(m)
}

/// The front's ideal (best per objective) and nadir (worst per objective) points.
fn ideal_nadir(front: &[Vec<f64>], m: usize) -> (Vec<f64>, Vec<f64>) {
    let mut ideal = vec![f64::INFINITY; m];
    let mut nadir = vec![f64::NEG_INFINITY; m];
    for p in front {
        for k in 0..m {
            ideal[k] = ideal[k].min(p[k]);
            nadir[k] = nadir[k].max(p[k]);
        }
    }
    (ideal, nadir)
}

/// Position of the smallest value, the first of equals (numpy's `argmin`).
fn first_min(values: &[f64]) -> Option<usize> {
    (0..values.len()).reduce(|best, i| if values[i] < values[best] { i } else { best })
}

/// A sum in numpy's order (pairwise, 8 accumulators per block of up to 128), so means,
/// deviations and distances round as pymoo's do and thresholds and ties fall the same way.
fn numpy_sum(xs: &[f64]) -> f64 {
    let n = xs.len();
    if n < 8 {
        return xs.iter().fold(0.0, |s, x| s + x);
    }
    if n <= 128 {
        let mut r = [0.0; 8];
        r.copy_from_slice(&xs[..8]);
        let full = n - n % 8;
        for block in xs[8..full].chunks_exact(8) {
            for (acc, x) in r.iter_mut().zip(block) {
                *acc += x;
            }
        }
        let mut total = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        for x in &xs[full..] {
            total += x;
        }
        return total;
    }
    let half = n / 2 - (n / 2) % 8;
    numpy_sum(&xs[..half]) + numpy_sum(&xs[half..])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numpy_sum_rounds_as_numpy() {
        // The values np.sum gives (numpy 2.4): a sequential sum loses all fifteen 1.0s next
        // to 2^53 (numpy's blocks keep 14) and drifts on 200 × 0.1 (numpy's does not).
        let mut xs = vec![1.0; 16];
        xs[0] = 2f64.powi(53);
        assert_eq!(xs.iter().fold(0.0, |s, x| s + x), 2f64.powi(53));
        assert_eq!(numpy_sum(&xs), 2f64.powi(53) + 14.0);
        let tenths = vec![0.1; 200];
        assert_eq!(tenths.iter().fold(0.0, |s, x| s + x), 20.000000000000014);
        assert_eq!(numpy_sum(&tenths), 20.0);
        assert_eq!(numpy_sum(&[]), 0.0);
        assert_eq!(numpy_sum(&[1.5, 2.5]), 4.0);
    }
}
