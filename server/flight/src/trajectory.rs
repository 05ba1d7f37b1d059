//! CoM reference tracks: waypoints (time, position offset, optional velocity/acceleration) joined by
//! minimum-jerk quintic segments that match position, velocity and acceleration at every join.
//!
//! Boundary values at a waypoint: given values are used as they are; `hover` waypoints and the
//! first/last waypoint (tracks start and end at rest) default to zero velocity and acceleration.
//! The remaining interior values follow the track's [`InteriorDerivatives`] rule:
//! - `central_difference` (default, local): velocity = (p₍ᵢ₊₁₎ − p₍ᵢ₋₁₎)/(t₍ᵢ₊₁₎ − t₍ᵢ₋₁₎), and
//!   acceleration = the same central difference of the neighbouring waypoint velocities;
//! - `minimum_jerk` (global): the free values minimise the total ∫‖jerk‖² dt of the whole track
//!   (a quintic spline; jerk and snap then are continuous too where both values are free).
//!
//! Both segments meeting at a waypoint share these values, so p, v, a are continuous by
//! construction. Before the first waypoint the track holds the first position, after the last one
//! the last position, both with zero velocity and acceleration.

use std::path::Path;

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Names accepted by [`Track::builtin`].
pub const BUILTIN_TRACKS: [&str; 2] = ["gates", "short"];

const GATES_TOML: &str = include_str!("../../../models/tracks/gates.toml");
const SHORT_TOML: &str = include_str!("../../../models/tracks/short.toml");

/// Errors while reading or validating a track.
#[derive(Debug, Error)]
pub enum TrackError {
    /// The track file could not be read.
    #[error("track {origin}: cannot read file: {source}")]
    Io {
        origin: String,
        #[source]
        source: std::io::Error,
    },
    /// The text is not valid TOML/JSON for a track (the message names the key or line).
    #[error("track {origin}: invalid {format}: {message}")]
    Parse {
        origin: String,
        format: &'static str,
        message: String,
    },
    /// A field has a value the track cannot use.
    #[error("track {origin}: {field}: {message}")]
    Invalid {
        origin: String,
        field: String,
        message: String,
    },
    /// No built-in track has this name.
    #[error("unknown built-in track '{name}' (available: gates, short)")]
    UnknownBuiltin { name: String },
}

/// One waypoint of a track file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Waypoint {
    /// Arrival time (s).
    pub time_s: f64,
    /// CoM position offset from the initial CoM (m, world axes).
    pub position_m: [f64; 3],
    /// Velocity at the waypoint (m/s); when absent: zero at rest points, else by the interior rule.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub velocity_m_s: Option<[f64; 3]>,
    /// Acceleration at the waypoint (m/s²); when absent: zero at rest points, else by the interior rule.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub acceleration_m_s2: Option<[f64; 3]>,
    /// Rest point: velocity and acceleration are zero here.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub hover: bool,
}

/// How velocities/accelerations not given at interior waypoints are chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InteriorDerivatives {
    /// Central differences of the neighbouring waypoints (local: a waypoint moves only its
    /// neighbouring segments).
    #[default]
    CentralDifference,
    /// Minimise the track's total squared jerk (global quintic spline).
    MinimumJerk,
}

/// A track as written in a file: a name, a description and the waypoints.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrackSpec {
    /// Short name (e.g. "gates").
    pub name: String,
    /// Free text shown to users.
    #[serde(default)]
    pub description: String,
    /// Rule for the interior velocities/accelerations that are not given.
    #[serde(default)]
    pub interior_derivatives: InteriorDerivatives,
    /// At least two waypoints with strictly increasing times.
    pub waypoints: Vec<Waypoint>,
}

/// One quintic piece per axis: p(t) = Σₖ coeffs[axis][k]·(t − t0_s)ᵏ on [t0_s, t0_s + duration_s].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct QuinticSegment {
    /// Start time (s).
    pub t0_s: f64,
    /// Length (s).
    pub duration_s: f64,
    /// Polynomial coefficients in local time, lowest order first, per axis.
    pub coeffs: [[f64; 6]; 3],
}

impl QuinticSegment {
    /// Minimum-jerk segment between two (p, v, a) boundary states per axis.
    pub fn new(
        t0_s: f64,
        duration_s: f64,
        start: [[f64; 3]; 3],
        end: [[f64; 3]; 3],
    ) -> QuinticSegment {
        let h = duration_s;
        let mut coeffs = [[0.0; 6]; 3];
        for (ax, c) in coeffs.iter_mut().enumerate() {
            let (p0, v0, a0) = (start[0][ax], start[1][ax], start[2][ax]);
            let (p1, v1, a1) = (end[0][ax], end[1][ax], end[2][ax]);
            let dp = p1 - p0;
            c[0] = p0;
            c[1] = v0;
            c[2] = 0.5 * a0;
            c[3] = (20.0 * dp - (8.0 * v1 + 12.0 * v0) * h - (3.0 * a0 - a1) * h * h)
                / (2.0 * h.powi(3));
            c[4] = (-30.0 * dp + (14.0 * v1 + 16.0 * v0) * h + (3.0 * a0 - 2.0 * a1) * h * h)
                / (2.0 * h.powi(4));
            c[5] = (12.0 * dp - 6.0 * (v1 + v0) * h + (a1 - a0) * h * h) / (2.0 * h.powi(5));
        }
        QuinticSegment {
            t0_s,
            duration_s,
            coeffs,
        }
    }

    /// Position, velocity and acceleration at absolute time `t_s` (not clamped to the segment).
    pub fn eval(&self, t_s: f64) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
        let s = t_s - self.t0_s;
        let mut p = Vector3::zeros();
        let mut v = Vector3::zeros();
        let mut a = Vector3::zeros();
        for ax in 0..3 {
            let c = &self.coeffs[ax];
            p[ax] = c[0] + s * (c[1] + s * (c[2] + s * (c[3] + s * (c[4] + s * c[5]))));
            v[ax] = c[1] + s * (2.0 * c[2] + s * (3.0 * c[3] + s * (4.0 * c[4] + s * 5.0 * c[5])));
            a[ax] = 2.0 * c[2] + s * (6.0 * c[3] + s * (12.0 * c[4] + s * 20.0 * c[5]));
        }
        (p, v, a)
    }

    /// Jerk (m/s³) and snap (m/s⁴) at absolute time `t_s` (not clamped to the segment).
    pub fn jerk_snap(&self, t_s: f64) -> (Vector3<f64>, Vector3<f64>) {
        let s = t_s - self.t0_s;
        let mut j = Vector3::zeros();
        let mut q = Vector3::zeros();
        for ax in 0..3 {
            let c = &self.coeffs[ax];
            j[ax] = 6.0 * c[3] + s * (24.0 * c[4] + s * 60.0 * c[5]);
            q[ax] = 24.0 * c[4] + s * 120.0 * c[5];
        }
        (j, q)
    }
}

/// ∫‖jerk‖² of one axis as a quadratic form bᵀHb in the boundary values b = (p0, v0, a0, p1, v1, a1).
fn segment_jerk_hessian(h: f64) -> [[f64; 6]; 6] {
    // Rows: c3, c4, c5 as linear maps of b (same formulas as QuinticSegment::new).
    let l = [
        [
            -10.0 / h.powi(3),
            -6.0 / h.powi(2),
            -1.5 / h,
            10.0 / h.powi(3),
            -4.0 / h.powi(2),
            0.5 / h,
        ],
        [
            15.0 / h.powi(4),
            8.0 / h.powi(3),
            1.5 / h.powi(2),
            -15.0 / h.powi(4),
            7.0 / h.powi(3),
            -1.0 / h.powi(2),
        ],
        [
            -6.0 / h.powi(5),
            -3.0 / h.powi(4),
            -0.5 / h.powi(3),
            6.0 / h.powi(5),
            -3.0 / h.powi(4),
            0.5 / h.powi(3),
        ],
    ];
    // jerk = 6c3 + 24c4·s + 60c5·s²  ⇒  ∫₀ʰ jerk² = cᵀ M c.
    let m = [
        [36.0 * h, 72.0 * h.powi(2), 120.0 * h.powi(3)],
        [72.0 * h.powi(2), 192.0 * h.powi(3), 360.0 * h.powi(4)],
        [120.0 * h.powi(3), 360.0 * h.powi(4), 720.0 * h.powi(5)],
    ];
    let mut out = [[0.0; 6]; 6];
    for (i, row) in out.iter_mut().enumerate() {
        for (j, o) in row.iter_mut().enumerate() {
            for r in 0..3 {
                for c in 0..3 {
                    *o += l[r][i] * m[r][c] * l[c][j];
                }
            }
        }
    }
    out
}

/// Fills the free entries (`free[k]`, k = 3·waypoint + {1: v, 2: a}) of `vals` (per axis, layout
/// p, v, a per waypoint) with the values minimising the total squared jerk.
fn minimum_jerk_fill(times: &[f64], free: &[bool], vals: &mut [Vec<f64>; 3]) -> Option<()> {
    let n = times.len();
    let dim = 3 * n;
    let mut hess = nalgebra::DMatrix::<f64>::zeros(dim, dim);
    for i in 0..n - 1 {
        let hs = segment_jerk_hessian(times[i + 1] - times[i]);
        for (a, row) in hs.iter().enumerate() {
            for (b, &x) in row.iter().enumerate() {
                hess[(3 * i + a, 3 * i + b)] += x;
            }
        }
    }
    let idx_free: Vec<usize> = (0..dim).filter(|&k| free[k]).collect();
    if idx_free.is_empty() {
        return Some(());
    }
    let idx_fixed: Vec<usize> = (0..dim).filter(|&k| !free[k]).collect();
    let hff = hess.select_rows(&idx_free).select_columns(&idx_free);
    let hfc = hess.select_rows(&idx_free).select_columns(&idx_fixed);
    let chol = hff.cholesky()?;
    for v in vals.iter_mut() {
        let xc = nalgebra::DVector::from_iterator(idx_fixed.len(), idx_fixed.iter().map(|&k| v[k]));
        let xf = chol.solve(&(-(&hfc * xc)));
        if xf.iter().any(|x| !x.is_finite()) {
            return None;
        }
        for (&k, &x) in idx_free.iter().zip(xf.iter()) {
            v[k] = x;
        }
    }
    Some(())
}

/// A validated track, ready to sample.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "TrackSpec", into = "TrackSpec")]
pub struct Track {
    spec: TrackSpec,
    segments: Vec<QuinticSegment>,
}

impl TryFrom<TrackSpec> for Track {
    type Error = TrackError;
    fn try_from(spec: TrackSpec) -> Result<Self, TrackError> {
        let origin = format!("'{}'", spec.name);
        Track::from_spec(spec, &origin)
    }
}

impl From<Track> for TrackSpec {
    fn from(t: Track) -> TrackSpec {
        t.spec
    }
}

fn check_finite(origin: &str, field: String, values: &[f64]) -> Result<(), TrackError> {
    for (k, v) in values.iter().enumerate() {
        if !v.is_finite() {
            let field = if values.len() == 1 {
                field
            } else {
                format!("{field}[{k}]")
            };
            return Err(TrackError::Invalid {
                origin: origin.to_string(),
                field,
                message: format!("{v} is not a finite number"),
            });
        }
    }
    Ok(())
}

fn central(prev: (f64, [f64; 3]), next: (f64, [f64; 3])) -> [f64; 3] {
    let dt = next.0 - prev.0;
    [0, 1, 2].map(|k| (next.1[k] - prev.1[k]) / dt)
}

impl Track {
    /// Validates a spec and builds its segments; `origin` (file path or name) is used in errors.
    pub fn from_spec(spec: TrackSpec, origin: &str) -> Result<Track, TrackError> {
        let invalid = |field: String, message: String| TrackError::Invalid {
            origin: origin.to_string(),
            field,
            message,
        };
        let wps = &spec.waypoints;
        if wps.len() < 2 {
            return Err(invalid(
                "waypoints".into(),
                format!("needs at least 2 waypoints, found {}", wps.len()),
            ));
        }
        for (i, w) in wps.iter().enumerate() {
            check_finite(origin, format!("waypoints[{i}].time_s"), &[w.time_s])?;
            check_finite(origin, format!("waypoints[{i}].position_m"), &w.position_m)?;
            if let Some(v) = &w.velocity_m_s {
                check_finite(origin, format!("waypoints[{i}].velocity_m_s"), v)?;
            }
            if let Some(a) = &w.acceleration_m_s2 {
                check_finite(origin, format!("waypoints[{i}].acceleration_m_s2"), a)?;
            }
            if w.hover {
                for (name, val) in [
                    ("velocity_m_s", &w.velocity_m_s),
                    ("acceleration_m_s2", &w.acceleration_m_s2),
                ] {
                    if val.is_some_and(|x| x != [0.0; 3]) {
                        return Err(invalid(
                            format!("waypoints[{i}].{name}"),
                            format!(
                                "{:?} must be zero (or left out) at a hover waypoint",
                                val.unwrap()
                            ),
                        ));
                    }
                }
            }
            if i > 0 && w.time_s <= wps[i - 1].time_s {
                return Err(invalid(
                    format!("waypoints[{i}].time_s"),
                    format!(
                        "{} s is not after the previous waypoint's {} s (times must increase strictly)",
                        w.time_s,
                        wps[i - 1].time_s
                    ),
                ));
            }
        }
        let n = wps.len();
        let at_rest = |i: usize| wps[i].hover || i == 0 || i == n - 1;
        let mut vel: Vec<[f64; 3]> = (0..n)
            .map(|i| match wps[i].velocity_m_s {
                Some(v) => v,
                None if at_rest(i) => [0.0; 3],
                None => central(
                    (wps[i - 1].time_s, wps[i - 1].position_m),
                    (wps[i + 1].time_s, wps[i + 1].position_m),
                ),
            })
            .collect();
        let mut acc: Vec<[f64; 3]> = (0..n)
            .map(|i| match wps[i].acceleration_m_s2 {
                Some(a) => a,
                None if at_rest(i) => [0.0; 3],
                None => central(
                    (wps[i - 1].time_s, vel[i - 1]),
                    (wps[i + 1].time_s, vel[i + 1]),
                ),
            })
            .collect();
        if spec.interior_derivatives == InteriorDerivatives::MinimumJerk {
            let times: Vec<f64> = wps.iter().map(|w| w.time_s).collect();
            let mut free = vec![false; 3 * n];
            for i in 0..n {
                free[3 * i + 1] = wps[i].velocity_m_s.is_none() && !at_rest(i);
                free[3 * i + 2] = wps[i].acceleration_m_s2.is_none() && !at_rest(i);
            }
            let mut vals: [Vec<f64>; 3] = [0, 1, 2].map(|ax| {
                (0..n)
                    .flat_map(|i| [wps[i].position_m[ax], vel[i][ax], acc[i][ax]])
                    .collect()
            });
            minimum_jerk_fill(&times, &free, &mut vals).ok_or_else(|| {
                invalid(
                    "interior_derivatives".into(),
                    "minimum_jerk: the jerk minimisation has no unique solution".into(),
                )
            })?;
            for i in 0..n {
                for ax in 0..3 {
                    vel[i][ax] = vals[ax][3 * i + 1];
                    acc[i][ax] = vals[ax][3 * i + 2];
                }
            }
        }
        let segments = (0..n - 1)
            .map(|i| {
                QuinticSegment::new(
                    wps[i].time_s,
                    wps[i + 1].time_s - wps[i].time_s,
                    [wps[i].position_m, vel[i], acc[i]],
                    [wps[i + 1].position_m, vel[i + 1], acc[i + 1]],
                )
            })
            .collect();
        Ok(Track { spec, segments })
    }

    /// Parses TOML text (`origin` names the source in errors).
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Track, TrackError> {
        let spec: TrackSpec = toml::from_str(text).map_err(|e| TrackError::Parse {
            origin: origin.to_string(),
            format: "TOML",
            message: e.to_string(),
        })?;
        Track::from_spec(spec, origin)
    }

    /// Parses JSON text (`origin` names the source in errors).
    pub fn from_json_str(text: &str, origin: &str) -> Result<Track, TrackError> {
        let spec: TrackSpec = serde_json::from_str(text).map_err(|e| TrackError::Parse {
            origin: origin.to_string(),
            format: "JSON",
            message: e.to_string(),
        })?;
        Track::from_spec(spec, origin)
    }

    /// Parses TOML or JSON, telling them apart by content (JSON starts with `{`).
    pub fn parse(text: &str, origin: &str) -> Result<Track, TrackError> {
        if text.trim_start().starts_with('{') {
            Track::from_json_str(text, origin)
        } else {
            Track::from_toml_str(text, origin)
        }
    }

    /// Reads a track file; `.toml`/`.json` choose the format, otherwise the content decides.
    pub fn load(path: impl AsRef<Path>) -> Result<Track, TrackError> {
        let path = path.as_ref();
        let origin = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| TrackError::Io {
            origin: origin.clone(),
            source,
        })?;
        match path
            .extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase())
            .as_deref()
        {
            Some("toml") => Track::from_toml_str(&text, &origin),
            Some("json") => Track::from_json_str(&text, &origin),
            _ => Track::parse(&text, &origin),
        }
    }

    /// One of the built-in tracks ([`BUILTIN_TRACKS`]).
    pub fn builtin(name: &str) -> Result<Track, TrackError> {
        let text = match name {
            "gates" => GATES_TOML,
            "short" => SHORT_TOML,
            _ => {
                return Err(TrackError::UnknownBuiltin {
                    name: name.to_string(),
                });
            }
        };
        Track::from_toml_str(text, &format!("builtin:{name}"))
    }

    /// The track as written (name, description, waypoints).
    pub fn spec(&self) -> &TrackSpec {
        &self.spec
    }

    /// Track name.
    pub fn name(&self) -> &str {
        &self.spec.name
    }

    /// The quintic pieces, one per pair of consecutive waypoints.
    pub fn segments(&self) -> &[QuinticSegment] {
        &self.segments
    }

    /// Time of the first waypoint (s).
    pub fn start_time_s(&self) -> f64 {
        self.spec.waypoints[0].time_s
    }

    /// Time of the last waypoint (s).
    pub fn end_time_s(&self) -> f64 {
        self.spec.waypoints[self.spec.waypoints.len() - 1].time_s
    }

    /// Length from the first to the last waypoint (s).
    pub fn duration_s(&self) -> f64 {
        self.end_time_s() - self.start_time_s()
    }

    /// Position (m), velocity (m/s) and acceleration (m/s²) offsets at time `t_s`, allocation-free.
    /// Outside the waypoint times (and for NaN) the nearest end point is held at rest.
    pub fn sample(&self, t_s: f64) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
        let wps = &self.spec.waypoints;
        if t_s.is_nan() || t_s <= self.start_time_s() {
            return (
                Vector3::from(wps[0].position_m),
                Vector3::zeros(),
                Vector3::zeros(),
            );
        }
        if t_s >= self.end_time_s() {
            let last = wps[wps.len() - 1].position_m;
            return (Vector3::from(last), Vector3::zeros(), Vector3::zeros());
        }
        // Index of the last segment starting at or before t (≥ 1 because t > start).
        let k = self.segments.partition_point(|s| s.t0_s <= t_s) - 1;
        self.segments[k].eval(t_s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err_field(e: TrackError) -> String {
        match e {
            TrackError::Invalid { field, .. } => field,
            other => panic!("expected a validation error, got {other}"),
        }
    }

    #[test]
    fn quintic_matches_boundary_conditions() {
        let start = [[1.0, -2.0, 0.5], [0.3, 0.0, -0.1], [0.05, -0.2, 0.0]];
        let end = [[4.0, 1.0, 2.5], [-0.2, 0.4, 0.0], [0.0, 0.1, -0.3]];
        let s = QuinticSegment::new(3.0, 7.5, start, end);
        let (p0, v0, a0) = s.eval(3.0);
        let (p1, v1, a1) = s.eval(10.5);
        for k in 0..3 {
            // Exact up to rounding of a degree-5 polynomial with O(10) coefficients.
            assert!((p0[k] - start[0][k]).abs() < 1e-12);
            assert!((v0[k] - start[1][k]).abs() < 1e-12);
            assert!((a0[k] - start[2][k]).abs() < 1e-12);
            assert!((p1[k] - end[0][k]).abs() < 1e-11);
            assert!((v1[k] - end[1][k]).abs() < 1e-11);
            assert!((a1[k] - end[2][k]).abs() < 1e-11);
        }
        // Rest-to-rest minimum jerk: midpoint velocity is 15/8 of the mean velocity.
        let r = QuinticSegment::new(
            0.0,
            4.0,
            [[0.0; 3]; 3],
            [[0.0, 0.0, 2.5], [0.0; 3], [0.0; 3]],
        );
        let (p, v, _) = r.eval(2.0);
        assert!((p[2] - 1.25).abs() < 1e-12);
        assert!((v[2] - 15.0 / 8.0 * 2.5 / 4.0).abs() < 1e-12);
    }

    #[test]
    fn builtin_tracks_load_with_stated_durations() {
        let g = Track::builtin("gates").unwrap();
        assert_eq!(g.name(), "gates");
        assert_eq!(g.duration_s(), 130.0);
        assert_eq!(g.segments().len(), 8);
        let s = Track::builtin("short").unwrap();
        assert_eq!(s.duration_s(), 15.0);
        // Waypoints are hit exactly at their times.
        for w in &g.spec().waypoints {
            let (p, _, _) = g.sample(w.time_s);
            assert!((p - Vector3::from(w.position_m)).norm() < 1e-12, "{w:?}");
        }
        // Hover phases really hold still.
        for t in [0.5, 1.9, 6.5, 9.9] {
            let (p, v, a) = g.sample(t);
            let hold = if t < 2.0 { 0.0 } else { 2.5 };
            assert!((p - Vector3::new(0.0, 0.0, hold)).norm() < 1e-12);
            assert!(v.norm() < 1e-12 && a.norm() < 1e-12);
        }
        assert!(matches!(
            Track::builtin("nope"),
            Err(TrackError::UnknownBuiltin { .. })
        ));
    }

    #[test]
    fn continuity_at_every_join() {
        for name in BUILTIN_TRACKS {
            let t = Track::builtin(name).unwrap();
            for pair in t.segments().windows(2) {
                let tj = pair[1].t0_s;
                let (pa, va, aa) = pair[0].eval(tj);
                let (pb, vb, ab) = pair[1].eval(tj);
                assert!(
                    (pa - pb).norm() < 1e-9,
                    "{name} p at {tj}: {}",
                    (pa - pb).norm()
                );
                assert!(
                    (va - vb).norm() < 1e-9,
                    "{name} v at {tj}: {}",
                    (va - vb).norm()
                );
                assert!(
                    (aa - ab).norm() < 1e-9,
                    "{name} a at {tj}: {}",
                    (aa - ab).norm()
                );
            }
        }
        // Also for a user track with given velocities/accelerations and estimated ones mixed,
        // under both interior rules.
        let t = Track::from_toml_str(USER_TOML, "user").unwrap();
        let mut mj_spec = t.spec().clone();
        mj_spec.interior_derivatives = InteriorDerivatives::MinimumJerk;
        let mj = Track::from_spec(mj_spec, "user-mj").unwrap();
        for tr in [&t, &mj] {
            for pair in tr.segments().windows(2) {
                let tj = pair[1].t0_s;
                let (pa, va, aa) = pair[0].eval(tj);
                let (pb, vb, ab) = pair[1].eval(tj);
                assert!(
                    (pa - pb).norm() < 1e-9 && (va - vb).norm() < 1e-9 && (aa - ab).norm() < 1e-9
                );
            }
        }
        // Given values stay given under minimum_jerk, free ones move.
        let (_, v1, a1) = mj.sample(1.0);
        assert!((v1 - Vector3::new(0.5, 0.0, 0.0)).norm() < 1e-12);
        assert!((a1 - Vector3::new(0.0, 0.1, 0.0)).norm() < 1e-12);
        assert!((mj.sample(3.0).1 - t.sample(3.0).1).norm() > 1e-3);
        // Given values are honoured, estimated ones follow the central-difference rule.
        let (_, v1, a1) = t.sample(1.0);
        assert!((v1 - Vector3::new(0.5, 0.0, 0.0)).norm() < 1e-12);
        assert!((a1 - Vector3::new(0.0, 0.1, 0.0)).norm() < 1e-12);
        let (_, v2, _) = t.sample(3.0);
        // Neighbours (1, [1,0,0]) and (6, [2,2,1]): (1, 2, 1)/5.
        assert!((v2 - Vector3::new(0.2, 0.4, 0.2)).norm() < 1e-12, "{v2}");
    }

    const USER_TOML: &str = r#"
name = "user"
[[waypoints]]
time_s = 0.0
position_m = [0.0, 0.0, 0.0]
[[waypoints]]
time_s = 1.0
position_m = [1.0, 0.0, 0.0]
velocity_m_s = [0.5, 0.0, 0.0]
acceleration_m_s2 = [0.0, 0.1, 0.0]
[[waypoints]]
time_s = 3.0
position_m = [1.5, 1.0, 0.5]
[[waypoints]]
time_s = 6.0
position_m = [2.0, 2.0, 1.0]
"#;

    #[test]
    fn derivatives_match_finite_differences() {
        let t = Track::builtin("gates").unwrap();
        let h = 1e-4;
        let mut max_v: f64 = 0.0;
        let mut max_a: f64 = 0.0;
        let mut k = 0.37;
        while k < 130.0 {
            let (pm, vm, _) = t.sample(k - h);
            let (pp, vp, _) = t.sample(k + h);
            let (_, v, a) = t.sample(k);
            max_v = max_v.max(((pp - pm) / (2.0 * h) - v).norm());
            max_a = max_a.max(((vp - vm) / (2.0 * h) - a).norm());
            k += 0.731;
        }
        // Central-difference truncation h²/6·|p'''| ≈ 1e-9 plus rounding 1e-16·10/h ≈ 1e-11.
        assert!(max_v < 1e-7, "velocity vs FD: {max_v}");
        assert!(max_a < 1e-7, "acceleration vs FD: {max_a}");
    }

    #[test]
    fn sampling_is_clamped_at_both_ends() {
        let t = Track::from_toml_str(USER_TOML, "user").unwrap();
        for time in [-5.0, 0.0, f64::NAN, f64::NEG_INFINITY] {
            let (p, v, a) = t.sample(time);
            assert_eq!(
                (p, v, a),
                (Vector3::zeros(), Vector3::zeros(), Vector3::zeros())
            );
        }
        for time in [6.0, 7.0, 1e9, f64::INFINITY] {
            let (p, v, a) = t.sample(time);
            assert_eq!(p, Vector3::new(2.0, 2.0, 1.0));
            assert_eq!((v, a), (Vector3::zeros(), Vector3::zeros()));
        }
        // Just inside the end, the last segment arrives at rest (default at the last waypoint).
        let (p, v, _) = t.sample(6.0 - 1e-9);
        assert!((p - Vector3::new(2.0, 2.0, 1.0)).norm() < 1e-8 && v.norm() < 1e-8);
    }

    #[test]
    fn validation_errors_name_the_field() {
        let base = |wps: &str| format!("name = \"x\"\n{wps}");
        let wp = |t: &str, p: &str| format!("[[waypoints]]\ntime_s = {t}\nposition_m = {p}\n");
        let one = base(&wp("0.0", "[0.0, 0.0, 0.0]"));
        assert_eq!(
            err_field(Track::from_toml_str(&one, "f").unwrap_err()),
            "waypoints"
        );
        let dup = base(
            &(wp("0.0", "[0.0, 0.0, 0.0]")
                + &wp("1.0", "[1.0, 0.0, 0.0]")
                + &wp("1.0", "[2.0, 0.0, 0.0]")),
        );
        let e = Track::from_toml_str(&dup, "dup.toml").unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.contains("dup.toml") && msg.contains("waypoints[2].time_s"),
            "{msg}"
        );
        let back = base(&(wp("0.0", "[0.0, 0.0, 0.0]") + &wp("-1.0", "[1.0, 0.0, 0.0]")));
        assert_eq!(
            err_field(Track::from_toml_str(&back, "f").unwrap_err()),
            "waypoints[1].time_s"
        );
        let nan = base(&(wp("0.0", "[0.0, nan, 0.0]") + &wp("1.0", "[1.0, 0.0, 0.0]")));
        assert_eq!(
            err_field(Track::from_toml_str(&nan, "f").unwrap_err()),
            "waypoints[0].position_m[1]"
        );
        let inf_t = base(&(wp("0.0", "[0.0, 0.0, 0.0]") + &wp("inf", "[1.0, 0.0, 0.0]")));
        assert_eq!(
            err_field(Track::from_toml_str(&inf_t, "f").unwrap_err()),
            "waypoints[1].time_s"
        );
        let bad_v = base(
            &(wp("0.0", "[0.0, 0.0, 0.0]")
                + "velocity_m_s = [0.0, 0.0, inf]\n"
                + &wp("1.0", "[1.0, 0.0, 0.0]")),
        );
        assert_eq!(
            err_field(Track::from_toml_str(&bad_v, "f").unwrap_err()),
            "waypoints[0].velocity_m_s[2]"
        );
        let hover_v = base(
            &(wp("0.0", "[0.0, 0.0, 0.0]")
                + "hover = true\nvelocity_m_s = [1.0, 0.0, 0.0]\n"
                + &wp("1.0", "[1.0, 0.0, 0.0]")),
        );
        assert_eq!(
            err_field(Track::from_toml_str(&hover_v, "f").unwrap_err()),
            "waypoints[0].velocity_m_s"
        );
        // Parse errors name the missing / unknown key.
        let missing = "name = \"x\"\n[[waypoints]]\nposition_m = [0.0, 0.0, 0.0]\n";
        let msg = Track::from_toml_str(missing, "m.toml")
            .unwrap_err()
            .to_string();
        assert!(msg.contains("time_s") && msg.contains("m.toml"), "{msg}");
        let typo = r#"{"name": "x", "waypoints": [{"time": 0, "position_m": [0,0,0]}]}"#;
        let msg = Track::parse(typo, "t.json").unwrap_err().to_string();
        assert!(msg.contains("JSON") && msg.contains("time"), "{msg}");
        // Missing file: an I/O error naming the path.
        let msg = Track::load("/nonexistent/track.toml")
            .unwrap_err()
            .to_string();
        assert!(msg.contains("/nonexistent/track.toml"), "{msg}");
    }

    #[test]
    fn json_toml_and_serde_round_trip() {
        let g = Track::builtin("gates").unwrap();
        let json = serde_json::to_string(&g).unwrap();
        let from_json = Track::parse(&json, "json").unwrap();
        assert_eq!(from_json, g);
        let toml_text = toml::to_string(g.spec()).unwrap();
        assert_eq!(Track::parse(&toml_text, "toml").unwrap(), g);
        // Deserialising a Track validates it.
        let bad = r#"{"name": "x", "waypoints": [{"time_s": 0, "position_m": [0,0,0]}]}"#;
        assert!(serde_json::from_str::<Track>(bad).is_err());
        // Files: extension picks the format, otherwise content.
        let dir = std::env::temp_dir().join(format!("jc-flight-track-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for (file, text) in [
            ("a.json", &json),
            ("a.toml", &toml_text),
            ("a.track", &json),
        ] {
            let p = dir.join(file);
            std::fs::write(&p, text).unwrap();
            assert_eq!(Track::load(&p).unwrap(), g, "{file}");
        }
        std::fs::write(dir.join("b.toml"), &json).unwrap();
        assert!(matches!(
            Track::load(dir.join("b.toml")),
            Err(TrackError::Parse { format: "TOML", .. })
        ));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// Deviation (max, rms, max at the waypoints) of a track's loop from the lab's 10 Hz
    /// minimum-jerk file: our loop starts at 10 s, the lab's at 28 s, waypoints 24 s apart.
    fn lab_loop_deviation(track: &Track) -> (f64, f64, f64) {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../../shared/reference/trajectories/lab_minimum_jerk_148s.csv"
        );
        let text = std::fs::read_to_string(path)
            .unwrap_or_else(|e| panic!("lab reference trajectory {path} is needed: {e}"));
        let mut max_dev: f64 = 0.0;
        let mut sum_sq = 0.0;
        let mut n = 0usize;
        let mut at_waypoints: f64 = 0.0;
        for line in text.lines().skip(1) {
            let f: Vec<f64> = line.split(',').map(|x| x.trim().parse().unwrap()).collect();
            let t_lab = f[0];
            if t_lab < 28.0 - 1e-9 {
                continue;
            }
            let (p, _, _) = track.sample(t_lab - 18.0);
            let d = (p - Vector3::new(f[1], f[2], f[3])).norm();
            max_dev = max_dev.max(d);
            sum_sq += d * d;
            n += 1;
            let rel = (t_lab - 28.0) / 24.0;
            if (rel - rel.round()).abs() < 1e-6 {
                at_waypoints = at_waypoints.max(d);
            }
        }
        assert_eq!(n, 1201, "28–148 s at 10 Hz");
        (max_dev, (sum_sq / n as f64).sqrt(), at_waypoints)
    }

    #[test]
    fn gates_loop_follows_lab_waypoints() {
        let g = Track::builtin("gates").unwrap();
        let (max_dev, rms, at_wp) = lab_loop_deviation(&g);
        let mut spec = g.spec().clone();
        spec.interior_derivatives = InteriorDerivatives::CentralDifference;
        let central = Track::from_spec(spec, "central").unwrap();
        let (c_max, c_rms, c_wp) = lab_loop_deviation(&central);
        println!(
            "lab loop vs gates: minimum_jerk max {max_dev:.3} m rms {rms:.3} m; \
             central_difference max {c_max:.3} m rms {c_rms:.3} m; at waypoints {:.1e} m",
            at_wp.max(c_wp)
        );
        // The CSV is rounded to 1e-6 m; the waypoints coincide.
        assert!(at_wp < 2e-6 && c_wp < 2e-6, "{at_wp} {c_wp}");
        // Between waypoints the paths differ because our loop starts and ends at rest (the lab's
        // starts with a velocity jump) and the lab's exact spline is unknown; measured 1.59 m max,
        // 0.74 m rms for minimum_jerk and 2.63 / 1.39 m for central differences.
        assert!(max_dev < 1.7 && rms < 0.8, "max {max_dev} rms {rms}");
        assert!(max_dev < c_max && rms < c_rms);
    }

    /// ∫‖jerk‖² dt of a track by 3-point Gauss–Legendre per segment (exact up to degree 5; the
    /// integrand has degree 4).
    fn jerk_cost_quadrature(t: &Track) -> f64 {
        let x = (3.0f64 / 5.0).sqrt();
        let nodes = [(-x, 5.0 / 9.0), (0.0, 8.0 / 9.0), (x, 5.0 / 9.0)];
        let mut total = 0.0;
        for s in t.segments() {
            let half = 0.5 * s.duration_s;
            let mid = s.t0_s + half;
            for (xi, w) in nodes {
                let (j, _) = s.jerk_snap(mid + xi * half);
                total += w * half * j.norm_squared();
            }
        }
        total
    }

    #[test]
    fn minimum_jerk_fill_is_optimal_and_c4() {
        let g = Track::builtin("gates").unwrap();
        // Jerk and snap are continuous at the four gates (the optimality conditions for a and v).
        for pair in g.segments()[4..].windows(2) {
            let tj = pair[1].t0_s;
            let (ja, sa) = pair[0].jerk_snap(tj);
            let (jb, sb) = pair[1].jerk_snap(tj);
            // Relative to typical jerk 1e-2 m/s³ and snap 1e-3 m/s⁴; rounding is ≈ 1e-15.
            assert!(
                (ja - jb).norm() < 1e-12 && (sa - sb).norm() < 1e-12,
                "at {tj}: {ja} {jb} {sa} {sb}"
            );
        }
        // Not so at the hover waypoint at 10 s, where v and a are pinned.
        let (ja, _) = g.segments()[2].jerk_snap(10.0);
        let (jb, _) = g.segments()[3].jerk_snap(10.0);
        assert!((ja - jb).norm() > 1e-4);
        // Perturbing any free gate velocity/acceleration raises the quadrature jerk cost.
        let best = jerk_cost_quadrature(&g);
        let spec = g.spec().clone();
        for i in 4..8 {
            for (dv, da) in [(1e-2, 0.0), (-1e-2, 0.0), (0.0, 1e-3), (0.0, -1e-3)] {
                let mut sp = spec.clone();
                sp.interior_derivatives = InteriorDerivatives::CentralDifference;
                // Pin every waypoint to the optimum's values, then nudge one of them.
                for w in sp.waypoints.iter_mut() {
                    let (_, v, a) = g.sample(w.time_s);
                    if !w.hover {
                        w.velocity_m_s = Some([v[0], v[1], v[2]]);
                        w.acceleration_m_s2 = Some([a[0], a[1], a[2]]);
                    }
                }
                let w = &mut sp.waypoints[i];
                w.velocity_m_s.as_mut().unwrap()[0] += dv;
                w.acceleration_m_s2.as_mut().unwrap()[1] += da;
                let cost = jerk_cost_quadrature(&Track::from_spec(sp, "perturbed").unwrap());
                assert!(cost > best, "waypoint {i}: {cost} <= {best}");
            }
        }
        let mut sp = spec;
        sp.interior_derivatives = InteriorDerivatives::CentralDifference;
        assert!(jerk_cost_quadrature(&Track::from_spec(sp, "c").unwrap()) > best);
    }
}
