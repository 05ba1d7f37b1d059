//! The statistics of a design survey, as pure functions on plain numbers: the ANOVA
//! decomposition of a response into within- and between-cluster parts and standardised
//! regression coefficients (SRC, the linear-regression measure of Saltelli's
//! global sensitivity analysis). The formulas are in `docs/optimization.md`, "Design survey".

use jc_design::Spread;
use serde::{Deserialize, Serialize};

/// The arithmetic mean; `None` for an empty sample.
pub fn mean(values: &[f64]) -> Option<f64> {
    (!values.is_empty()).then(|| values.iter().sum::<f64>() / values.len() as f64)
}

/// Mean absolute deviation of `values` from `reference`: Σ |y_i − r| / n; `None` when empty.
pub fn mean_abs_deviation(values: &[f64], reference: f64) -> Option<f64> {
    mean(
        &values
            .iter()
            .map(|v| (v - reference).abs())
            .collect::<Vec<_>>(),
    )
}

/// The within-group fraction of the variance of `values` (grouped by `groups`, the same
/// length): Σ_c Σ_{i∈c} (y_i − ȳ_c)² / Σ_i (y_i − ȳ)², in [0, 1]. `None` when the lengths
/// differ, the sample is empty, or the total sum of squares is 0.
pub fn within_group_fraction(values: &[f64], groups: &[usize]) -> Option<f64> {
    if values.len() != groups.len() {
        return None;
    }
    let grand = mean(values)?;
    let mut sums: std::collections::BTreeMap<usize, (f64, usize)> = Default::default();
    for (&v, &g) in values.iter().zip(groups) {
        let e = sums.entry(g).or_insert((0.0, 0));
        e.0 += v;
        e.1 += 1;
    }
    let total: f64 = values.iter().map(|v| (v - grand) * (v - grand)).sum();
    let within: f64 = values
        .iter()
        .zip(groups)
        .map(|(v, g)| {
            let (s, n) = sums[g];
            let d = v - s / n as f64;
            d * d
        })
        .sum();
    (total > 0.0).then(|| within / total)
}

/// Standardised regression coefficients of `y` on the columns of `x`, with the fit's R².
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Src {
    /// Samples fitted.
    pub n: usize,
    /// One per column of `x`: the least-squares coefficient of the standardised column in the
    /// fit of the standardised `y`; `None` for a constant column (left out of the fit).
    pub coefficients: Vec<Option<f64>>,
    /// Coefficient of determination of the fit: 1 − SS_res / SS_tot.
    pub r_squared: f64,
}

/// SRC: every column of `x` (rows are samples) and `y` standardised to mean 0 and population
/// standard deviation 1, then `y` fitted by least squares (Householder QR) on the non-constant
/// columns. `None` when the rows do not match `y`, `y` is constant, there are no more samples
/// than fitted columns, or the columns are linearly dependent.
pub fn standardised_regression(x: &[Vec<f64>], y: &[f64]) -> Option<Src> {
    let n = y.len();
    let p = x.first().map_or(0, Vec::len);
    if x.len() != n || x.iter().any(|r| r.len() != p) {
        return None;
    }
    let standardise = |col: &[f64]| -> Option<Vec<f64>> {
        let s = Spread::of(col)?;
        (s.std > 0.0).then(|| col.iter().map(|v| (v - s.mean) / s.std).collect())
    };
    let z = standardise(y)?;
    let columns: Vec<Option<Vec<f64>>> = (0..p)
        .map(|j| standardise(&x.iter().map(|r| r[j]).collect::<Vec<_>>()))
        .collect();
    let fitted: Vec<&Vec<f64>> = columns.iter().flatten().collect();
    if n <= fitted.len() {
        return None;
    }
    let beta = least_squares(&fitted, &z)?;
    let residual: f64 = (0..n)
        .map(|i| {
            let f: f64 = fitted.iter().zip(&beta).map(|(c, b)| c[i] * b).sum();
            (z[i] - f) * (z[i] - f)
        })
        .sum();
    let total: f64 = z.iter().map(|v| v * v).sum();
    let mut next = beta.into_iter();
    Some(Src {
        n,
        coefficients: columns
            .iter()
            .map(|c| c.as_ref().and_then(|_| next.next()))
            .collect(),
        r_squared: 1.0 - residual / total,
    })
}

/// The least-squares solution of `Σ_j columns[j] b_j ≈ y` by Householder QR; `None` when the
/// columns are (numerically) linearly dependent.
fn least_squares(columns: &[&Vec<f64>], y: &[f64]) -> Option<Vec<f64>> {
    let n = y.len();
    let p = columns.len();
    let mut a: Vec<Vec<f64>> = columns.iter().map(|c| c.to_vec()).collect();
    let mut b = y.to_vec();
    let scale = a
        .iter()
        .map(|c| c.iter().map(|v| v * v).sum::<f64>().sqrt())
        .fold(0.0, f64::max);
    for k in 0..p {
        let norm = a[k][k..].iter().map(|v| v * v).sum::<f64>().sqrt();
        if norm <= 1e-12 * scale {
            return None;
        }
        let alpha = if a[k][k] > 0.0 { -norm } else { norm };
        let mut v: Vec<f64> = a[k][k..].to_vec();
        v[0] -= alpha;
        let vv: f64 = v.iter().map(|x| x * x).sum();
        if vv == 0.0 {
            continue;
        }
        let reflect = |col: &mut [f64]| {
            let d: f64 = v.iter().zip(col.iter()).map(|(a, b)| a * b).sum::<f64>() * 2.0 / vv;
            for (c, vi) in col.iter_mut().zip(&v) {
                *c -= d * vi;
            }
        };
        for col in a.iter_mut().skip(k) {
            reflect(&mut col[k..]);
        }
        reflect(&mut b[k..n]);
    }
    let mut beta = vec![0.0; p];
    for k in (0..p).rev() {
        let s: f64 = (k + 1..p).map(|j| a[j][k] * beta[j]).sum();
        beta[k] = (b[k] - s) / a[k][k];
    }
    Some(beta)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn survey_stats_exact_cases() {
        // Two groups {1, 3} and {10, 12}: within 2 + 2 = 4, total 4·(... ) = 1 + 9 + ... .
        let y = [1.0, 3.0, 10.0, 12.0];
        let g = [0, 0, 1, 1];
        let grand = 6.5;
        let total: f64 = y.iter().map(|v| (v - grand) * (v - grand)).sum();
        assert!((within_group_fraction(&y, &g).unwrap() - 4.0 / total).abs() < 1e-15);
        assert_eq!(within_group_fraction(&[2.0, 2.0], &[0, 1]), None);
        assert_eq!(within_group_fraction(&[1.0], &[0, 1]), None);
        // An exact linear response: R² = 1 and the SRCs are b_j σ_j / σ_y.
        let x: Vec<Vec<f64>> = (0..20)
            .map(|i| vec![i as f64, ((i * 7) % 5) as f64, 3.0])
            .collect();
        let y: Vec<f64> = x.iter().map(|r| 2.0 * r[0] - 5.0 * r[1] + 1.0).collect();
        let src = standardised_regression(&x, &y).unwrap();
        assert!((src.r_squared - 1.0).abs() < 1e-12, "{src:?}");
        assert_eq!(src.coefficients[2], None);
        let sd = |j: usize| {
            Spread::of(&x.iter().map(|r| r[j]).collect::<Vec<_>>())
                .unwrap()
                .std
        };
        let sy = Spread::of(&y).unwrap().std;
        assert!((src.coefficients[0].unwrap() - 2.0 * sd(0) / sy).abs() < 1e-12);
        assert!((src.coefficients[1].unwrap() + 5.0 * sd(1) / sy).abs() < 1e-12);
        assert_eq!(standardised_regression(&x[..2], &y[..2]), None);
    }
}
