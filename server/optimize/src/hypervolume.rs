//! Quality indicators: exact 2-D hypervolume and inverted generational distance (IGD).

use crate::error::OptimizeError;

/// Exact hypervolume (area) dominated by 2-objective `points` (minimisation) and bounded
/// by `reference`; points that do not strictly dominate the reference add nothing.
pub fn hypervolume_2d(points: &[Vec<f64>], reference: [f64; 2]) -> Result<f64, OptimizeError> {
    for (index, &r) in reference.iter().enumerate() {
        if !r.is_finite() {
            return Err(OptimizeError::Point {
                what: "reference",
                index,
                reason: format!("coordinate {r} is not finite"),
            });
        }
    }
    let mut inside: Vec<[f64; 2]> = Vec::with_capacity(points.len());
    for (index, p) in points.iter().enumerate() {
        if p.len() != 2 {
            return Err(OptimizeError::Point {
                what: "points",
                index,
                reason: format!("has {} coordinates, hypervolume_2d needs 2", p.len()),
            });
        }
        if p.iter().any(|v| v.is_nan()) {
            return Err(OptimizeError::Point {
                what: "points",
                index,
                reason: "has a NaN coordinate".into(),
            });
        }
        if p[0] < reference[0] && p[1] < reference[1] {
            inside.push([p[0], p[1]]);
        }
    }
    // Sweep in increasing f0: each point that lowers the running best f1 adds the strip
    // between its f1 and the previous best, as wide as its distance to reference[0].
    inside.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    let mut best_f1 = reference[1];
    let mut area = 0.0;
    for p in &inside {
        if p[1] < best_f1 {
            area += (reference[0] - p[0]) * (best_f1 - p[1]);
            best_f1 = p[1];
        }
    }
    Ok(area)
}

/// Inverted generational distance: mean Euclidean distance from each point of
/// `reference_front` to its nearest point of `front`.
pub fn igd(front: &[Vec<f64>], reference_front: &[Vec<f64>]) -> Result<f64, OptimizeError> {
    let dimension = check_points("front", front, None)?;
    check_points("reference_front", reference_front, Some(dimension))?;
    let total: f64 = reference_front
        .iter()
        .map(|r| {
            front
                .iter()
                .map(|p| p.iter().zip(r).map(|(a, b)| (a - b) * (a - b)).sum::<f64>())
                .fold(f64::INFINITY, f64::min)
                .sqrt()
        })
        .sum();
    Ok(total / reference_front.len() as f64)
}

/// Checks a point set is non-empty, finite and of one dimension; returns that dimension.
fn check_points(
    what: &'static str,
    points: &[Vec<f64>],
    dimension: Option<usize>,
) -> Result<usize, OptimizeError> {
    let Some(first) = points.first() else {
        return Err(OptimizeError::Length {
            what,
            expected: 1,
            got: 0,
        });
    };
    let dimension = dimension.unwrap_or(first.len());
    for (index, p) in points.iter().enumerate() {
        if p.len() != dimension || dimension == 0 {
            return Err(OptimizeError::Point {
                what,
                index,
                reason: format!("has {} coordinates, expected {dimension} (> 0)", p.len()),
            });
        }
        if p.iter().any(|v| !v.is_finite()) {
            return Err(OptimizeError::Point {
                what,
                index,
                reason: "has a non-finite coordinate".into(),
            });
        }
    }
    Ok(dimension)
}
