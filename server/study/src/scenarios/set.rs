//! A scenario set: which plant jet the scenarios fly and, per uncertainty, its distribution,
//! range and source (`docs/scenarios.md`). Parsed from TOML with errors that name the field,
//! and content-hashed over a canonical form so that whatever used a set can store which one.

use std::collections::BTreeMap;
use std::path::Path;

use jc_flight::JetPlantKind;
use serde::{Deserialize, Serialize};

use super::ScenarioError;

/// The built-in set `lab` (`models/scenarios/lab.toml`).
pub const LAB_TOML: &str = include_str!("../../../../models/scenarios/lab.toml");

/// Names of the built-in sets.
pub const BUILTIN_SETS: &[&str] = &["lab"];

/// How many components one uncertainty has.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shape {
    /// One value.
    One,
    /// x, y, z.
    Axes,
    /// One per jet, in the robot's jet order.
    Jets,
    /// Two per jet: tilts about the jet frame's x and y axes.
    JetTilts,
    /// One per link with mass, in the robot's link order.
    Links,
}

/// Which values an uncertainty may take.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Domain {
    /// Any finite value.
    Signed,
    /// A standard deviation, delay or amplitude: ≥ 0.
    NonNegative,
    /// A relative change `x` of a positive quantity (scaled by 1 + x): > −1.
    Relative,
}

/// One uncertainty a set may name.
#[derive(Debug, Clone, Copy)]
pub struct UncertaintyKind {
    pub key: &'static str,
    pub shape: Shape,
    pub domain: Domain,
    /// What a drawn value means.
    pub meaning: &'static str,
    /// The largest magnitude the plant accepts (`f64::INFINITY`: no bound).
    pub max_abs: f64,
}

const fn kind(
    key: &'static str,
    shape: Shape,
    domain: Domain,
    meaning: &'static str,
) -> UncertaintyKind {
    UncertaintyKind {
        key,
        shape,
        domain,
        meaning,
        max_abs: f64::INFINITY,
    }
}

const fn bounded(kind: UncertaintyKind, max_abs: f64) -> UncertaintyKind {
    UncertaintyKind { max_abs, ..kind }
}

/// Every uncertainty, in the order their dimensions enter the Latin hypercube.
pub const UNCERTAINTIES: &[UncertaintyKind] = &[
    kind(
        "thrust_gain",
        Shape::Jets,
        Domain::Relative,
        "relative error of each jet's thrust (applied thrust × (1 + x))",
    ),
    kind(
        "jet_lag",
        Shape::Jets,
        Domain::Relative,
        "relative change of each jet's time constant (× (1 + x))",
    ),
    bounded(
        kind(
            "thrust_misalignment_deg",
            Shape::JetTilts,
            Domain::Signed,
            "tilt of each jet's thrust axis about its frame's x, then y axis (deg)",
        ),
        45.0,
    ),
    kind(
        "total_mass",
        Shape::One,
        Domain::Relative,
        "relative change of every link's mass and inertia (× (1 + x))",
    ),
    kind(
        "link_mass",
        Shape::Links,
        Domain::Relative,
        "relative change of each link's mass and inertia (× (1 + x)), on top of total_mass",
    ),
    kind(
        "com_shift_m",
        Shape::Axes,
        Domain::Signed,
        "displacement of the whole robot's centre of mass in the root link's frame (m)",
    ),
    kind(
        "inertia_scale",
        Shape::One,
        Domain::Relative,
        "relative change of every link's rotational inertia about its CoM (× (1 + x))",
    ),
    kind(
        "servo_gain",
        Shape::One,
        Domain::Relative,
        "relative error of every joint servo's position gain (kp × (1 + x))",
    ),
    kind(
        "noise_base_position_m",
        Shape::One,
        Domain::NonNegative,
        "σ of white noise on the measured base position (m, each world axis)",
    ),
    kind(
        "noise_base_attitude_rad",
        Shape::One,
        Domain::NonNegative,
        "σ of white noise on the measured base attitude (rad, a rotation vector)",
    ),
    kind(
        "noise_base_velocity_mps",
        Shape::One,
        Domain::NonNegative,
        "σ of white noise on the measured base linear velocity (m/s)",
    ),
    kind(
        "noise_base_rate_radps",
        Shape::One,
        Domain::NonNegative,
        "σ of white noise on the measured base angular rate (rad/s)",
    ),
    kind(
        "noise_joints_rad",
        Shape::One,
        Domain::NonNegative,
        "σ of white noise on the measured joint positions (rad)",
    ),
    kind(
        "noise_thrust_n",
        Shape::One,
        Domain::NonNegative,
        "σ of white noise on the measured thrusts (N)",
    ),
    bounded(
        kind(
            "delay_ms",
            Shape::One,
            Domain::NonNegative,
            "age of the measurement the MPC receives (ms, rounded to whole 1 ms physics steps)",
        ),
        jc_flight::perturbation::MAX_DELAY_MS,
    ),
    kind(
        "wind_n",
        Shape::Axes,
        Domain::Signed,
        "constant force on the base, world axes (N)",
    ),
    kind(
        "gust_n",
        Shape::One,
        Domain::NonNegative,
        "stationary σ of the gust force on the base per world axis (N; its correlation time is the set's gust.time_scale_s)",
    ),
    kind(
        "initial_position_m",
        Shape::Axes,
        Domain::Signed,
        "offset of the base's start position from the trim, world axes (m)",
    ),
    bounded(
        kind(
            "initial_attitude_deg",
            Shape::Axes,
            Domain::Signed,
            "offset of the base's start attitude from the trim, a rotation vector in world axes (deg)",
        ),
        90.0,
    ),
];

/// The uncertainty named `key`, if any.
pub fn uncertainty(key: &str) -> Option<&'static UncertaintyKind> {
    UNCERTAINTIES.iter().find(|k| k.key == key)
}

/// A distribution over `[min, max]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "distribution", rename_all = "kebab-case")]
pub enum Distribution {
    Uniform,
    /// A normal of `mean` and `sigma` truncated to the range.
    Normal {
        mean: f64,
        sigma: f64,
    },
}

/// One uncertainty of a set: its distribution over `[min, max]` (every component drawn from
/// it independently) and where the range comes from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Range {
    #[serde(flatten)]
    pub distribution: Distribution,
    pub min: f64,
    pub max: f64,
    /// A short citation, or "assumption".
    pub source: String,
}

impl Range {
    /// The value at quantile `u` ∈ (0, 1): the inverse CDF of the (truncated) distribution.
    pub fn quantile(&self, u: f64) -> f64 {
        if self.max == self.min {
            return self.min;
        }
        let v = match self.distribution {
            Distribution::Uniform => self.min + u * (self.max - self.min),
            Distribution::Normal { mean, sigma } => {
                let cdf = |x: f64| crate::stats::normal_sf(-(x - mean) / sigma);
                let (lo, hi) = (cdf(self.min), cdf(self.max));
                mean + sigma * inverse_normal_cdf(lo + u * (hi - lo))
            }
        };
        v.clamp(self.min, self.max)
    }
}

/// Φ⁻¹(p) by bisection on Φ (to the last bits of f64; draws are few, so simplicity wins).
fn inverse_normal_cdf(p: f64) -> f64 {
    let (mut lo, mut hi) = (-40.0_f64, 40.0_f64);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid == lo || mid == hi {
            break;
        }
        if crate::stats::normal_sf(-mid) < p {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// The plant jet the scenarios fly.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JetChoice {
    pub kind: JetPlantKind,
    pub source: String,
}

/// The gusts' process: its correlation time (their σ is the uncertainty `gust_n`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GustProcess {
    pub time_scale_s: f64,
    pub source: String,
}

/// A parsed and checked scenario set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScenarioSet {
    pub name: String,
    pub description: String,
    pub jet_plant: JetChoice,
    /// Needed when the set names `gust_n`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gust: Option<GustProcess>,
    /// By uncertainty key; an uncertainty the set does not name stays at its nominal value.
    pub uncertainty: BTreeMap<String, Range>,
}

// The file's own shape: every field optional where the checks below give a better message
// than serde's.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SetFile {
    name: String,
    #[serde(default)]
    description: String,
    jet_plant: JetFile,
    gust: Option<GustFile>,
    #[serde(default)]
    uncertainty: BTreeMap<String, RangeFile>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct GustFile {
    time_scale_s: f64,
    source: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct JetFile {
    kind: String,
    source: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RangeFile {
    distribution: String,
    min: f64,
    max: f64,
    mean: Option<f64>,
    sigma: Option<f64>,
    source: String,
}

impl ScenarioSet {
    /// The built-in set `name`, or `None`.
    pub fn builtin(name: &str) -> Option<Result<Self, ScenarioError>> {
        let (text, file) = Self::builtin_text(name)?;
        Some(Self::parse(text, file))
    }

    /// The text of the built-in set `name` and the repository file it is (or `None`).
    pub fn builtin_text(name: &str) -> Option<(&'static str, &'static str)> {
        match name {
            "lab" => Some((LAB_TOML, "models/scenarios/lab.toml")),
            _ => None,
        }
    }

    /// A built-in set's name or a set file.
    pub fn load(name_or_path: &str) -> Result<Self, ScenarioError> {
        Self::load_with_text(name_or_path).map(|(set, _)| set)
    }

    /// [`ScenarioSet::load`] with the set's TOML text (the built-in text for a built-in set),
    /// which a stored stress result keeps.
    pub fn load_with_text(name_or_path: &str) -> Result<(Self, String), ScenarioError> {
        if let Some((text, file)) = Self::builtin_text(name_or_path) {
            return Self::parse(text, file).map(|s| (s, text.to_string()));
        }
        let path = Path::new(name_or_path);
        if !path.exists() {
            return Err(ScenarioError::NoSuchSet {
                name: name_or_path.to_string(),
                builtin: BUILTIN_SETS.join(", "),
            });
        }
        let text = std::fs::read_to_string(path).map_err(|e| ScenarioError::Read {
            file: path.display().to_string(),
            cause: e.to_string(),
        })?;
        Self::parse(&text, &path.display().to_string()).map(|s| (s, text))
    }

    /// Parses and checks a set; `file` names it in errors.
    pub fn parse(text: &str, file: &str) -> Result<Self, ScenarioError> {
        let raw: SetFile = toml::from_str(text).map_err(|e| ScenarioError::Syntax {
            file: file.to_string(),
            cause: e.to_string(),
        })?;
        let field = |field: String, reason: String| ScenarioError::Field {
            file: file.to_string(),
            field,
            reason,
        };
        if raw.name.trim().is_empty() {
            return Err(field("name".into(), "is empty".into()));
        }
        let kind: JetPlantKind = raw.jet_plant.kind.parse().map_err(|_| {
            field(
                "jet_plant.kind".into(),
                format!(
                    "'{}' is not a jet plant (polynomial, lab-nn)",
                    raw.jet_plant.kind
                ),
            )
        })?;
        check_source(&raw.jet_plant.source)
            .map_err(|r| field("jet_plant.source".into(), r.into()))?;
        let mut uncertainty = BTreeMap::new();
        for (key, r) in raw.uncertainty {
            let at = |name: &str| format!("uncertainty.{key}.{name}");
            let Some(k) = self::uncertainty(&key) else {
                return Err(field(
                    format!("uncertainty.{key}"),
                    format!(
                        "unknown uncertainty '{key}' (known: {})",
                        UNCERTAINTIES
                            .iter()
                            .map(|k| k.key)
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                ));
            };
            for (name, v) in [("min", r.min), ("max", r.max)] {
                if !v.is_finite() {
                    return Err(field(at(name), format!("{v} is not finite")));
                }
            }
            if r.min > r.max {
                return Err(field(
                    format!("uncertainty.{key}"),
                    format!("negative range: min {} is above max {}", r.min, r.max),
                ));
            }
            let largest = r.min.abs().max(r.max.abs());
            if largest > k.max_abs {
                return Err(field(
                    format!("uncertainty.{key}"),
                    format!("|{largest}| is above the plant's limit {}", k.max_abs),
                ));
            }
            match k.domain {
                Domain::NonNegative if r.min < 0.0 => {
                    return Err(field(
                        at("min"),
                        format!("{} is negative ({} is ≥ 0)", r.min, k.meaning),
                    ));
                }
                Domain::Relative if r.min <= -1.0 => {
                    return Err(field(
                        at("min"),
                        format!(
                            "{} is not above −1 (a relative change keeps the quantity positive)",
                            r.min
                        ),
                    ));
                }
                _ => {}
            }
            let distribution = match r.distribution.as_str() {
                "uniform" => {
                    for (name, v) in [("mean", r.mean), ("sigma", r.sigma)] {
                        if v.is_some() {
                            return Err(field(
                                at(name),
                                "is only used by distribution normal".into(),
                            ));
                        }
                    }
                    Distribution::Uniform
                }
                "normal" => {
                    let mean = r.mean.unwrap_or(0.5 * (r.min + r.max));
                    let Some(sigma) = r.sigma else {
                        return Err(field(at("sigma"), "distribution normal needs sigma".into()));
                    };
                    if !(sigma.is_finite() && sigma > 0.0) {
                        return Err(field(at("sigma"), format!("{sigma} is not positive")));
                    }
                    if !(r.min..=r.max).contains(&mean) {
                        return Err(field(
                            at("mean"),
                            format!("{mean} is outside the range {}..{}", r.min, r.max),
                        ));
                    }
                    Distribution::Normal { mean, sigma }
                }
                other => {
                    return Err(field(
                        at("distribution"),
                        format!("unknown distribution '{other}' (uniform, normal)"),
                    ));
                }
            };
            check_source(&r.source).map_err(|reason| field(at("source"), reason.into()))?;
            uncertainty.insert(
                key,
                Range {
                    distribution,
                    min: r.min,
                    max: r.max,
                    source: r.source,
                },
            );
        }
        let gust = match raw.gust {
            Some(g) => {
                if !(g.time_scale_s.is_finite() && g.time_scale_s > 0.0) {
                    return Err(field(
                        "gust.time_scale_s".into(),
                        format!("{} is not a positive time (s)", g.time_scale_s),
                    ));
                }
                check_source(&g.source).map_err(|r| field("gust.source".into(), r.into()))?;
                Some(GustProcess {
                    time_scale_s: g.time_scale_s,
                    source: g.source,
                })
            }
            None => None,
        };
        if gust.is_none()
            && uncertainty
                .get("gust_n")
                .is_some_and(|r: &Range| r.max > 0.0)
        {
            return Err(field(
                "gust".into(),
                "uncertainty.gust_n needs [gust] time_scale_s (the gusts' correlation time)".into(),
            ));
        }
        Ok(Self {
            name: raw.name,
            description: raw.description,
            jet_plant: JetChoice {
                kind,
                source: raw.jet_plant.source,
            },
            gust,
            uncertainty,
        })
    }

    /// The canonical form: compact JSON of the checked set, keys sorted, numbers in their
    /// shortest round-trip form (comments, layout and key order of the file do not matter).
    pub fn canonical(&self) -> String {
        serde_json::to_value(self)
            .unwrap_or(serde_json::Value::Null)
            .to_string()
    }

    /// SHA-256 (hex) of the canonical form.
    pub fn hash(&self) -> String {
        jc_design::digest::sha256_hex(self.canonical().as_bytes())
    }

    /// Whether every range is zero (the set draws only nominal scenarios).
    pub fn is_nominal(&self) -> bool {
        self.uncertainty
            .values()
            .all(|r| r.min == 0.0 && r.max == 0.0)
    }
}

fn check_source(source: &str) -> Result<(), &'static str> {
    if source.trim().is_empty() {
        Err("is empty: cite where the value comes from, or say \"assumption\"")
    } else {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const ONE: &str = r#"
name = "t"
[jet_plant]
kind = "polynomial"
source = "assumption"
[uncertainty.thrust_gain]
distribution = "uniform"
min = -0.05
max = 0.05
source = "assumption"
"#;

    fn error(text: &str) -> String {
        ScenarioSet::parse(text, "t.toml").unwrap_err().to_string()
    }

    #[test]
    fn the_builtin_lab_set_parses_and_names_every_source() {
        let lab = ScenarioSet::builtin("lab").unwrap().unwrap();
        assert_eq!(lab.name, "lab");
        assert_eq!(lab.jet_plant.kind, JetPlantKind::LabNn);
        assert!(lab.uncertainty.len() >= 15, "{:?}", lab.uncertainty.keys());
        assert!(lab.uncertainty.values().all(|r| !r.source.is_empty()));
        assert_eq!(lab.hash().len(), 64);
        assert!(ScenarioSet::builtin("gates").is_none());
    }

    #[test]
    fn the_hash_follows_the_content_not_the_layout() {
        let a = ScenarioSet::parse(ONE, "a").unwrap();
        let relaid = format!(
            "# a comment\n{}",
            ONE.replace("min = -0.05\n", "min = -5e-2\n")
        );
        assert_eq!(ScenarioSet::parse(&relaid, "b").unwrap().hash(), a.hash());
        let other = ONE.replace("max = 0.05", "max = 0.06");
        assert_ne!(ScenarioSet::parse(&other, "c").unwrap().hash(), a.hash());
        assert_eq!(
            a.canonical(),
            r#"{"description":"","jet_plant":{"kind":"polynomial","source":"assumption"},"name":"t","uncertainty":{"thrust_gain":{"distribution":"uniform","max":0.05,"min":-0.05,"source":"assumption"}}}"#
        );
    }

    #[test]
    fn bad_input_names_the_field() {
        let e = error(&ONE.replace("thrust_gain", "thrust_gian"));
        assert!(
            e.contains("t.toml: uncertainty.thrust_gian: unknown uncertainty 'thrust_gian'")
                && e.contains("thrust_gain, jet_lag"),
            "{e}"
        );
        let e = error(&ONE.replace("min = -0.05", "min = 0.1"));
        assert!(
            e.contains("uncertainty.thrust_gain: negative range: min 0.1 is above max 0.05"),
            "{e}"
        );
        let e = error(&ONE.replace("\"uniform\"", "\"gauss\""));
        assert!(
            e.contains("uncertainty.thrust_gain.distribution: unknown distribution 'gauss'"),
            "{e}"
        );
        let e = error(&ONE.replace("\"uniform\"", "\"normal\""));
        assert!(
            e.contains("uncertainty.thrust_gain.sigma: distribution normal needs sigma"),
            "{e}"
        );
        let e = error(&ONE.replace("min = -0.05", "min = -1.0"));
        assert!(
            e.contains("uncertainty.thrust_gain.min: -1 is not above −1"),
            "{e}"
        );
        let e = error(&ONE.replace("thrust_gain", "delay_ms"));
        assert!(
            e.contains("uncertainty.delay_ms.min: -0.05 is negative"),
            "{e}"
        );
        let e = error(&ONE.replace("kind = \"polynomial\"", "kind = \"nn\""));
        assert!(e.contains("jet_plant.kind: 'nn' is not a jet plant"), "{e}");
        let e = error(&ONE.replace("source = \"assumption\"\n[unc", "source = \" \"\n[unc"));
        assert!(e.contains("jet_plant.source: is empty"), "{e}");
        let e = error(&ONE.replace("name = \"t\"", "name = \"t\"\ncolour = 3"));
        assert!(e.contains("t.toml") && e.contains("colour"), "{e}");
        let e = error(
            &ONE.replace("thrust_gain", "gust_n")
                .replace("min = -0.05", "min = 0.0"),
        );
        assert!(
            e.contains("t.toml: gust: uncertainty.gust_n needs [gust] time_scale_s"),
            "{e}"
        );
        let e = error(
            &ONE.replace("thrust_gain", "delay_ms")
                .replace("min = -0.05", "min = 0.0")
                .replace("max = 0.05", "max = 250.0"),
        );
        assert!(
            e.contains("uncertainty.delay_ms: |250| is above the plant's limit 200"),
            "{e}"
        );
        let e = ScenarioSet::load("no-such-set").unwrap_err().to_string();
        assert!(e.contains("'no-such-set'") && e.contains("lab"), "{e}");
    }

    #[test]
    fn quantiles_of_uniform_and_truncated_normal() {
        let u = Range {
            distribution: Distribution::Uniform,
            min: -1.0,
            max: 3.0,
            source: String::new(),
        };
        assert_eq!(u.quantile(0.25), 0.0);
        let n = Range {
            distribution: Distribution::Normal {
                mean: 0.0,
                sigma: 1.0,
            },
            min: -10.0,
            max: 10.0,
            source: String::new(),
        };
        // Φ(1) = 0.841344746068543 (tables); truncation at ±10σ changes nothing visible.
        assert!((n.quantile(0.841344746068543) - 1.0).abs() < 1e-9);
        assert!(n.quantile(0.5).abs() < 1e-12);
        // Truncated to [0, 10]: the median is Φ⁻¹(0.75) = 0.6744897501960817.
        let half = Range {
            min: 0.0,
            ..n.clone()
        };
        assert!((half.quantile(0.5) - 0.6744897501960817).abs() < 1e-9);
        let zero = Range {
            min: 0.0,
            max: 0.0,
            ..n
        };
        assert_eq!(zero.quantile(0.3), 0.0);
    }
}
