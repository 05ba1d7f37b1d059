//! The variation spec: serde types of the TOML format (see the module docs of
//! [`crate::variation`]) and the expansion of `{s}` entries over the robot's sides.

use std::path::Path;

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::error::ModelError;

/// The iRonCub-Mk3 variation spec, embedded from `models/ironcub-mk3/variation.toml`.
pub const IRONCUB_MK3_TOML: &str = include_str!("../../../../models/ironcub-mk3/variation.toml");

/// Repository path of the embedded spec (named in robot records and error messages).
pub const IRONCUB_MK3_PATH: &str = "models/ironcub-mk3/variation.toml";

/// Placeholder replaced by a side's tag in every name of a spec entry.
pub const SIDE_PLACEHOLDER: &str = "{s}";

/// How the design parameters edit a robot, plus the screening's section data.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VariationSpec {
    /// Density of added structure (kg/m³).
    pub density_kg_m3: f64,
    /// Sides substituted for `{s}`; a mirrored side negates vector y components and angles.
    #[serde(rename = "side")]
    pub sides: Vec<Side>,
    /// One entry per design parameter.
    #[serde(rename = "parameter")]
    pub parameters: Vec<ParameterEdits>,
    pub screening: ScreeningSpec,
}

/// One side of the robot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Side {
    pub tag: String,
    #[serde(default)]
    pub mirror: bool,
}

/// The edits driven by one parameter, applied in the order translate, rotate, stretch.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParameterEdits {
    /// A name of [`PARAMETERS`].
    pub name: String,
    #[serde(default)]
    pub translate: Vec<Translate>,
    #[serde(default)]
    pub rotate: Vec<Rotate>,
    #[serde(default)]
    pub stretch: Vec<Stretch>,
}

/// Joint origins move by value · `direction` (given in `frame`; metres per metre of parameter).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Translate {
    pub joints: Vec<String>,
    pub frame: String,
    pub direction: [f64; 3],
}

/// Joint origins turn by value about `axis` (given in `frame`) through the origin of `pivot`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rotate {
    pub joints: Vec<String>,
    pub frame: String,
    pub axis: [f64; 3],
    pub pivot: String,
}

/// The part of `link` beyond a cut plane moves by value · `direction` (link frame); the gap is
/// filled by a prism of `area_mm2` starting at `point_mm`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Stretch {
    pub link: String,
    pub point_mm: [f64; 3],
    pub normal: [f64; 3],
    pub direction: [f64; 3],
    pub area_mm2: f64,
}

/// Limits and geometry of the structural and assembly screening.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScreeningSpec {
    pub thrust_n: f64,
    pub allowable_mpa: f64,
    pub min_safety_factor: f64,
    pub min_clearance_mm: f64,
    #[serde(rename = "cantilever", default)]
    pub cantilevers: Vec<Cantilever>,
    #[serde(rename = "capsule", default)]
    pub capsules: Vec<Capsule>,
}

/// Which structural part a cantilever models.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Part {
    JetpackBracket,
    Forearm,
}

impl Part {
    /// Human-readable name.
    pub fn label(self) -> &'static str {
        match self {
            Part::JetpackBracket => "jetpack bracket",
            Part::Forearm => "forearm",
        }
    }
}

/// A beam clamped at `root`, loaded by the full thrust of `jet` at the jet frame's origin along
/// its −z; solid rectangular section `width_mm` × `height_mm` with the height along `height_axis`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Cantilever {
    pub part: Part,
    pub jet: String,
    pub root: FramePoint,
    /// Frame of `axis` and `height_axis`.
    pub frame: String,
    /// Beam axis, from the root toward the load.
    pub axis: [f64; 3],
    pub height_axis: [f64; 3],
    pub width_mm: f64,
    pub height_mm: f64,
}

/// A point fixed in a frame (it follows the frame link's stretches).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FramePoint {
    pub frame: String,
    #[serde(default)]
    pub point_mm: [f64; 3],
}

/// A clearance capsule: the segment `from`–`to` swept by a sphere of `radius_mm`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Capsule {
    pub name: String,
    /// Capsules of one group (a limb) are not checked against each other.
    pub group: String,
    pub from: FramePoint,
    pub to: FramePoint,
    pub radius_mm: f64,
}

/// One expansion of a spec entry: a side (or none, for entries without `{s}`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Expansion<'a> {
    pub tag: Option<&'a str>,
    pub mirror: bool,
}

impl Expansion<'_> {
    /// The name with `{s}` replaced by the side's tag.
    pub fn name(&self, template: &str) -> String {
        match self.tag {
            Some(tag) => template.replace(SIDE_PLACEHOLDER, tag),
            None => template.to_string(),
        }
    }

    /// A vector or point of the spec on this side (y negated when mirrored).
    pub fn vector(&self, v: [f64; 3]) -> Vector3<f64> {
        let y = if self.mirror { -v[1] } else { v[1] };
        Vector3::new(v[0], y, v[2])
    }

    /// Sign of rotation angles on this side: reflecting the axis' y and the angle mirrors a rotation.
    pub fn angle_sign(&self) -> f64 {
        if self.mirror { -1.0 } else { 1.0 }
    }
}

impl VariationSpec {
    /// The built-in iRonCub-Mk3 spec: the one place the workspace parses it.
    pub fn ironcub_mk3() -> Self {
        Self::from_toml_str(IRONCUB_MK3_TOML, Path::new(IRONCUB_MK3_PATH))
            .expect("the embedded iRonCub-Mk3 variation spec parses (checked by a unit test)")
    }

    /// Parses a spec; `source` names the file in errors.
    pub fn from_toml_str(text: &str, source: &Path) -> Result<Self, ModelError> {
        toml::from_str(text).map_err(|e| ModelError::Description {
            path: source.to_path_buf(),
            message: e.to_string(),
        })
    }

    /// The expansions of an entry naming `names`: one per side when any name holds `{s}`,
    /// otherwise a single unmirrored one.
    pub fn expansions(&self, names: &[&str]) -> Vec<Expansion<'_>> {
        if names.iter().any(|n| n.contains(SIDE_PLACEHOLDER)) {
            self.sides
                .iter()
                .map(|s| Expansion {
                    tag: Some(s.tag.as_str()),
                    mirror: s.mirror,
                })
                .collect()
        } else {
            vec![Expansion {
                tag: None,
                mirror: false,
            }]
        }
    }
}
