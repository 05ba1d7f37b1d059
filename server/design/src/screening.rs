//! Structural and assembly screening of a design, the project's documented substitute for the
//! paper's FEM (docs/model.md): the jetpack brackets and forearms as cantilevers under the full thrust
//! at the nozzle (safety factor = allowable / peak bending + axial stress), and the clearance
//! between capsules around turbines, arms and legs at the home posture.
//!
//! A [`Screener`] resolves the base robot and spec once; each [`Screener::screen`] then costs one
//! forward-kinematics sweep and a few dozen segment distances (microseconds), so a DoE can screen
//! thousands of designs.

use jc_model::kinematics::Posture;
use jc_model::variation::{Part, TrackedPoint, Variation, VariationSpec, resolve_link};
use jc_model::{DesignParams, ModelError, Robot};
use nalgebra::{Isometry3, Unit, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// Screening verdict of one design.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScreeningReport {
    /// Smallest safety factor over the jetpack brackets (infinite when the spec has none).
    pub bracket_safety_factor: f64,
    /// Smallest safety factor over the forearms (infinite when the spec has none).
    pub forearm_safety_factor: f64,
    /// Smallest surface distance between capsules of different groups (mm; infinite when none).
    pub min_clearance_mm: f64,
    /// The capsules at `min_clearance_mm`.
    pub closest_pair: [String; 2],
    pub feasible: bool,
    /// Why the design is infeasible, one line per failed check (empty when feasible).
    pub reasons: Vec<String>,
}

/// A cantilever resolved against the robot (SI units, axes in `frame`'s link frame).
#[derive(Debug, Clone)]
struct Beam {
    part: Part,
    label: String,
    jet: usize,
    root: TrackedPoint,
    frame: usize,
    axis: Unit<Vector3<f64>>,
    height_axis: Unit<Vector3<f64>>,
    area_m2: f64,
    /// Second moments about the width axis (bending across the height) and the height axis.
    i_width_m4: f64,
    i_height_m4: f64,
    half_width_m: f64,
    half_height_m: f64,
}

#[derive(Debug, Clone)]
struct Cap {
    name: String,
    a: TrackedPoint,
    b: TrackedPoint,
    radius_m: f64,
}

/// Screens designs of one base robot and spec.
#[derive(Debug, Clone)]
pub struct Screener {
    variation: Variation,
    /// Rotation of each joint at the home posture (identity for fixed joints).
    motions: Vec<UnitQuaternion<f64>>,
    beams: Vec<Beam>,
    caps: Vec<Cap>,
    /// Capsule index pairs of different groups.
    pairs: Vec<(usize, usize)>,
    thrust_n: f64,
    allowable_pa: f64,
    min_safety_factor: f64,
    min_clearance_m: f64,
}

fn spec_err(context: &str, message: String) -> ModelError {
    ModelError::Variation {
        context: context.to_string(),
        message,
    }
}

fn positive(value: f64, what: &str) -> Result<f64, ModelError> {
    if value > 0.0 && value.is_finite() {
        Ok(value)
    } else {
        Err(spec_err(
            "screening",
            format!("{what} = {value} must be a positive number"),
        ))
    }
}

fn unit(v: Vector3<f64>, what: &str, context: &str) -> Result<Unit<Vector3<f64>>, ModelError> {
    let n = v.norm();
    if n > 1e-12 && n.is_finite() {
        Ok(Unit::new_normalize(v))
    } else {
        Err(spec_err(
            context,
            format!(
                "{what} {:?} must be a finite non-zero vector",
                [v.x, v.y, v.z]
            ),
        ))
    }
}

impl Screener {
    /// Resolves `spec` (parameters and screening section) against `base`; the home posture is
    /// `base.home_posture`.
    pub fn new(base: &Robot, spec: &VariationSpec) -> Result<Self, ModelError> {
        let variation = Variation::new(base, spec)?;
        let s = &spec.screening;
        let thrust_n = positive(s.thrust_n, "thrust_n")?;
        let allowable_pa = positive(s.allowable_mpa, "allowable_mpa")? * 1e6;
        let min_safety_factor = positive(s.min_safety_factor, "min_safety_factor")?;
        if !(s.min_clearance_mm.is_finite()) {
            return Err(spec_err(
                "screening",
                format!("min_clearance_mm = {} must be finite", s.min_clearance_mm),
            ));
        }
        jc_model::kinematics::validate_posture(base, &base.home_posture)?;
        let motions = home_motions(base, &base.home_posture);

        let mut beams = Vec::new();
        for (i, c) in s.cantilevers.iter().enumerate() {
            let context = format!("screening cantilever #{} ({})", i + 1, c.part.label());
            let width_m = positive(c.width_mm, "width_mm")? * 1e-3;
            let height_m = positive(c.height_mm, "height_mm")? * 1e-3;
            for side in spec.expansions(&[&c.jet, &c.root.frame, &c.frame]) {
                let jet = resolve_link(base, &side.name(&c.jet), &context)?;
                let root_link = resolve_link(base, &side.name(&c.root.frame), &context)?;
                let frame = resolve_link(base, &side.name(&c.frame), &context)?;
                let axis = unit(side.vector(c.axis), "axis", &context)?;
                let height_axis = unit(side.vector(c.height_axis), "height_axis", &context)?;
                if axis.dot(&height_axis).abs() > 1e-6 {
                    return Err(spec_err(
                        &context,
                        "height_axis must be perpendicular to axis".into(),
                    ));
                }
                let label = match side.tag {
                    Some(tag) => format!("{} ({tag})", c.part.label()),
                    None => c.part.label().to_string(),
                };
                beams.push(Beam {
                    part: c.part,
                    label,
                    jet,
                    root: variation.track_point(root_link, side.vector(c.root.point_mm) * 1e-3),
                    frame,
                    axis,
                    height_axis,
                    area_m2: width_m * height_m,
                    i_width_m4: width_m * height_m.powi(3) / 12.0,
                    i_height_m4: height_m * width_m.powi(3) / 12.0,
                    half_width_m: width_m / 2.0,
                    half_height_m: height_m / 2.0,
                });
            }
        }

        let mut caps = Vec::new();
        let mut groups = Vec::new();
        for (i, c) in s.capsules.iter().enumerate() {
            let context = format!("screening capsule #{} ({})", i + 1, c.name);
            let radius_m = positive(c.radius_mm, "radius_mm")? * 1e-3;
            for side in spec.expansions(&[&c.name, &c.group, &c.from.frame, &c.to.frame]) {
                let from = resolve_link(base, &side.name(&c.from.frame), &context)?;
                let to = resolve_link(base, &side.name(&c.to.frame), &context)?;
                caps.push(Cap {
                    name: side.name(&c.name),
                    a: variation.track_point(from, side.vector(c.from.point_mm) * 1e-3),
                    b: variation.track_point(to, side.vector(c.to.point_mm) * 1e-3),
                    radius_m,
                });
                groups.push(side.name(&c.group));
            }
        }
        let mut pairs = Vec::new();
        for i in 0..caps.len() {
            for j in i + 1..caps.len() {
                if groups[i] != groups[j] {
                    pairs.push((i, j));
                }
            }
        }
        Ok(Self {
            variation,
            motions,
            beams,
            caps,
            pairs,
            thrust_n,
            allowable_pa,
            min_safety_factor,
            min_clearance_m: s.min_clearance_mm * 1e-3,
        })
    }

    /// The resolved variation (for realising designs or their masses).
    pub fn variation(&self) -> &Variation {
        &self.variation
    }

    /// Screens one design.
    pub fn screen(&self, params: &DesignParams) -> Result<ScreeningReport, ModelError> {
        let si = Variation::si_values(params)?;
        let base = self.variation.base();
        let mut origins = Vec::with_capacity(base.joints.len());
        self.variation.joint_origins_into(&si, &mut origins);
        let mut poses: Vec<Isometry3<f64>> = Vec::with_capacity(base.links.len());
        poses.push(Isometry3::identity());
        for (k, joint) in base.joints.iter().enumerate() {
            poses.push(poses[joint.parent] * origins[k] * self.motions[k]);
        }

        let mut reasons = Vec::new();
        let mut bracket = f64::INFINITY;
        let mut forearm = f64::INFINITY;
        for beam in &self.beams {
            let sf = self.allowable_pa / self.peak_stress_pa(beam, &poses, &si);
            if sf < self.min_safety_factor {
                reasons.push(format!(
                    "{} stress: safety factor {sf:.2} < {}",
                    beam.label, self.min_safety_factor
                ));
            }
            match beam.part {
                Part::JetpackBracket => bracket = bracket.min(sf),
                Part::Forearm => forearm = forearm.min(sf),
            }
        }

        let mut min_clearance = f64::INFINITY;
        let mut closest = None;
        let ends: Vec<(Vector3<f64>, Vector3<f64>)> = self
            .caps
            .iter()
            .map(|c| {
                (
                    world_point(&poses, &c.a, &si),
                    world_point(&poses, &c.b, &si),
                )
            })
            .collect();
        for &(i, j) in &self.pairs {
            let d = segment_distance(&ends[i].0, &ends[i].1, &ends[j].0, &ends[j].1)
                - self.caps[i].radius_m
                - self.caps[j].radius_m;
            if d < self.min_clearance_m {
                reasons.push(format!(
                    "clearance {}–{}: {:.1} mm < {} mm",
                    self.caps[i].name,
                    self.caps[j].name,
                    d * 1e3,
                    self.min_clearance_m * 1e3
                ));
            }
            if d < min_clearance {
                min_clearance = d;
                closest = Some((i, j));
            }
        }
        let closest_pair = match closest {
            Some((i, j)) => [self.caps[i].name.clone(), self.caps[j].name.clone()],
            None => [String::new(), String::new()],
        };
        Ok(ScreeningReport {
            bracket_safety_factor: bracket,
            forearm_safety_factor: forearm,
            min_clearance_mm: min_clearance * 1e3,
            closest_pair,
            feasible: reasons.is_empty(),
            reasons,
        })
    }

    /// DoE feasibility: `Err` with a short category ("jetpack bracket stress", "forearm stress",
    /// "clearance A–B") for the first failed check.
    pub fn feasibility(&self, params: &DesignParams) -> Result<(), String> {
        let report = self.screen(params).map_err(|e| e.to_string())?;
        if report.feasible {
            return Ok(());
        }
        if report.bracket_safety_factor < self.min_safety_factor {
            Err(format!("{} stress", Part::JetpackBracket.label()))
        } else if report.forearm_safety_factor < self.min_safety_factor {
            Err(format!("{} stress", Part::Forearm.label()))
        } else {
            Err(format!(
                "clearance {}–{}",
                report.closest_pair[0], report.closest_pair[1]
            ))
        }
    }

    /// Peak normal stress at the clamped root: |N|/A plus the bending stress at the section corner.
    fn peak_stress_pa(&self, beam: &Beam, poses: &[Isometry3<f64>], si: &[f64; 8]) -> f64 {
        let jet = &poses[beam.jet];
        let force = jet.rotation * Vector3::new(0.0, 0.0, -self.thrust_n);
        let lever = jet.translation.vector - world_point(poses, &beam.root, si);
        let moment = lever.cross(&force);
        let rot = poses[beam.frame].rotation;
        let axis = rot * beam.axis.into_inner();
        let height = rot * beam.height_axis.into_inner();
        let width = height.cross(&axis);
        let axial = force.dot(&axis).abs() / beam.area_m2;
        let bending = moment.dot(&width).abs() * beam.half_height_m / beam.i_width_m4
            + moment.dot(&height).abs() * beam.half_width_m / beam.i_height_m4;
        axial + bending
    }
}

fn world_point(poses: &[Isometry3<f64>], p: &TrackedPoint, si: &[f64; 8]) -> Vector3<f64> {
    poses[p.link].transform_point(&p.at(si).into()).coords
}

fn home_motions(robot: &Robot, posture: &Posture) -> Vec<UnitQuaternion<f64>> {
    robot
        .joints
        .iter()
        .map(|j| j.motion(posture.get(&j.name).copied().unwrap_or(0.0)))
        .collect()
}

/// Shortest distance between segments p1–q1 and p2–q2 (either may be a point).
pub fn segment_distance(
    p1: &Vector3<f64>,
    q1: &Vector3<f64>,
    p2: &Vector3<f64>,
    q2: &Vector3<f64>,
) -> f64 {
    // Minimise |p1 + s d1 − p2 − t d2| over s, t ∈ [0, 1] (closest points of two segments).
    let d1 = q1 - p1;
    let d2 = q2 - p2;
    let r = p1 - p2;
    let a = d1.dot(&d1);
    let e = d2.dot(&d2);
    let f = d2.dot(&r);
    let eps = 1e-18;
    let (s, t) = if a <= eps && e <= eps {
        (0.0, 0.0)
    } else if a <= eps {
        (0.0, (f / e).clamp(0.0, 1.0))
    } else {
        let c = d1.dot(&r);
        if e <= eps {
            ((-c / a).clamp(0.0, 1.0), 0.0)
        } else {
            let b = d1.dot(&d2);
            let denom = a * e - b * b;
            // Parallel segments (denom 0): any s works; start from s = 0.
            let mut s = if denom > eps * a * e {
                ((b * f - c * e) / denom).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let mut t = (b * s + f) / e;
            if t < 0.0 {
                t = 0.0;
                s = (-c / a).clamp(0.0, 1.0);
            } else if t > 1.0 {
                t = 1.0;
                s = ((b - c) / a).clamp(0.0, 1.0);
            }
            (s, t)
        }
    };
    ((p1 + d1 * s) - (p2 + d2 * t)).norm()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(x: f64, y: f64, z: f64) -> Vector3<f64> {
        Vector3::new(x, y, z)
    }

    #[test]
    fn segment_distances_match_analytic_cases() {
        // Skew perpendicular segments crossing over each other 2 apart.
        assert!(
            (segment_distance(
                &v(-1., 0., 0.),
                &v(1., 0., 0.),
                &v(0., -1., 2.),
                &v(0., 1., 2.)
            ) - 2.0)
                .abs()
                < 1e-15
        );
        // Parallel, overlapping in x, 3 apart.
        assert!(
            (segment_distance(
                &v(0., 0., 0.),
                &v(2., 0., 0.),
                &v(1., 3., 0.),
                &v(5., 3., 0.)
            ) - 3.0)
                .abs()
                < 1e-15
        );
        // Collinear, gap of 1 between the ends.
        assert!(
            (segment_distance(
                &v(0., 0., 0.),
                &v(1., 0., 0.),
                &v(2., 0., 0.),
                &v(4., 0., 0.)
            ) - 1.0)
                .abs()
                < 1e-15
        );
        // Endpoint to interior: (0,0,0)-(0,0,1) vs the x-segment (−1..1, 5, 0.5) → 5.
        assert!(
            (segment_distance(
                &v(0., 0., 0.),
                &v(0., 0., 1.),
                &v(-1., 5., 0.5),
                &v(1., 5., 0.5)
            ) - 5.0)
                .abs()
                < 1e-15
        );
        // Closest at both ends: (0,0,0)-(1,0,0) vs (2,1,0)-(3,5,0) → |(1,0,0)-(2,1,0)| = √2.
        assert!(
            (segment_distance(
                &v(0., 0., 0.),
                &v(1., 0., 0.),
                &v(2., 1., 0.),
                &v(3., 5., 0.)
            ) - 2f64.sqrt())
            .abs()
                < 1e-15
        );
        // Degenerate: point to segment, point to point.
        assert!(
            (segment_distance(
                &v(0., 3., 0.),
                &v(0., 3., 0.),
                &v(-1., 0., 0.),
                &v(1., 0., 0.)
            ) - 3.0)
                .abs()
                < 1e-15
        );
        assert!(
            (segment_distance(
                &v(0., 0., 0.),
                &v(0., 0., 0.),
                &v(3., 4., 0.),
                &v(3., 4., 0.)
            ) - 5.0)
                .abs()
                < 1e-15
        );
        // Intersecting segments.
        assert!(
            segment_distance(
                &v(-1., 0., 0.),
                &v(1., 0., 0.),
                &v(0., -1., 0.),
                &v(0., 1., 0.)
            )
            .abs()
                < 1e-15
        );
    }

    #[test]
    fn segment_distance_agrees_with_brute_force_sampling() {
        // Deterministic pseudo-random segments; a fine (s, t) grid bounds the true minimum from above,
        // and the exact answer is never larger than the grid minimum nor more than the grid spacing below it.
        let mut x = 0x2545F4914F6CDD1Du64;
        let mut rnd = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        for _ in 0..50 {
            let (p1, q1, p2, q2) = (
                v(rnd(), rnd(), rnd()),
                v(rnd(), rnd(), rnd()),
                v(rnd(), rnd(), rnd()),
                v(rnd(), rnd(), rnd()),
            );
            let exact = segment_distance(&p1, &q1, &p2, &q2);
            let n = 400;
            let mut grid = f64::INFINITY;
            for i in 0..=n {
                let a = p1 + (q1 - p1) * (i as f64 / n as f64);
                for j in 0..=n {
                    let b = p2 + (q2 - p2) * (j as f64 / n as f64);
                    grid = grid.min((a - b).norm());
                }
            }
            // Segments are at most 2√3 long, so grid points are ≤ 2√3/400 apart: the grid minimum
            // exceeds the true one by at most that spacing.
            assert!(
                exact <= grid + 1e-12 && grid - exact < 2.0 * 3f64.sqrt() / n as f64,
                "{exact} vs {grid}"
            );
        }
    }
}
