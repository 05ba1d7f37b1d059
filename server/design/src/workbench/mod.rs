//! The robot being co-designed, as one value: the base [`Robot`], its [`VariationSpec`] and the
//! [`Screener`] resolved from them, built once from the built-in iRonCub-Mk3 or from a user's
//! URDF (with its package root) and variation spec, and passed down to every stage.
//!
//! A [`Workbench`] remembers where it came from ([`RobotSource`]) and what it was built from
//! ([`RobotRecord`]: a SHA-256 of every input file plus one hash over them all). A study stores
//! the record; rebuilding from it ([`Workbench::from_record`]) refuses a robot whose files
//! changed or vanished, naming the file, so a resumed study never flies another robot.
//!
//! Outside jc-model, this module is the only caller of the built-in robot's and spec's
//! constructors (`jc_model::builtin::ironcub_mk3`, `VariationSpec::ironcub_mk3`).

mod record;

use std::path::{Path, PathBuf};

use jc_model::variation::{IRONCUB_MK3_TOML, VariationSpec};
use jc_model::{DesignParams, Geometry, JointKind, ModelError, Robot};
use serde::{Deserialize, Serialize};

pub use record::{FileDigest, RobotRecord};

use crate::screening::Screener;
use crate::{Design, DesignError, DoeReport, DoeSettings};

/// Repository path of the embedded variation spec (named in records and errors).
pub const BUILTIN_VARIATION_PATH: &str = jc_model::variation::IRONCUB_MK3_PATH;

/// Which base model.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum ModelSource {
    /// The built-in iRonCub-Mk3 description (primitive visuals), embedded in the binary.
    Builtin,
    /// A URDF file; `package://` mesh URIs resolve against `package_root`.
    Urdf {
        path: PathBuf,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        package_root: Option<PathBuf>,
    },
}

/// Where the robot being co-designed comes from: the model and the variation spec (`None`:
/// the built-in iRonCub-Mk3 spec). Paths are absolute once a workbench is built from them.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSource {
    pub model: ModelSource,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub variation: Option<PathBuf>,
}

impl RobotSource {
    /// The built-in iRonCub-Mk3 with its own variation spec.
    pub fn builtin() -> Self {
        Self {
            model: ModelSource::Builtin,
            variation: None,
        }
    }

    /// The source named on a command line: `model` is `builtin` or a URDF path. A package
    /// root given with the built-in model is ignored (it has no `package://` URIs), so one
    /// option group can be passed to every command unchanged.
    pub fn from_options(
        model: &str,
        package_root: Option<&Path>,
        variation: Option<&Path>,
    ) -> Result<Self, RobotError> {
        let model = match model {
            "" => return Err(RobotError::Options("--model must not be empty".into())),
            "builtin" => ModelSource::Builtin,
            path => ModelSource::Urdf {
                path: PathBuf::from(path),
                package_root: package_root.map(Path::to_path_buf),
            },
        };
        Ok(Self {
            model,
            variation: variation.map(Path::to_path_buf),
        })
    }

    /// True for the built-in model with the built-in spec.
    pub fn is_builtin(&self) -> bool {
        self.model == ModelSource::Builtin && self.variation.is_none()
    }

    /// One line for people: `builtin` or the URDF path (and the spec when not the built-in).
    pub fn describe(&self) -> String {
        let model = match &self.model {
            ModelSource::Builtin => "builtin".to_string(),
            ModelSource::Urdf { path, .. } => path.display().to_string(),
        };
        match &self.variation {
            Some(v) => format!("{model} (variation {})", v.display()),
            None => model,
        }
    }

    /// The same source with every path made absolute (so a record works from any folder).
    fn absolute(&self) -> Result<Self, RobotError> {
        let abs = |p: &Path, what: &str| {
            std::fs::canonicalize(p).map_err(|cause| RobotError::Io {
                path: p.to_path_buf(),
                what: what.to_string(),
                cause,
            })
        };
        let model = match &self.model {
            ModelSource::Builtin => ModelSource::Builtin,
            ModelSource::Urdf { path, package_root } => ModelSource::Urdf {
                path: abs(path, "the URDF")?,
                package_root: package_root
                    .as_deref()
                    .map(|r| abs(r, "the package root"))
                    .transpose()?,
            },
        };
        let variation = self
            .variation
            .as_deref()
            .map(|v| abs(v, "the variation spec"))
            .transpose()?;
        Ok(Self { model, variation })
    }
}

/// Why the robot cannot be built or rebuilt; every message names the file or option at fault.
#[derive(Debug, thiserror::Error)]
pub enum RobotError {
    #[error("cannot read {what} {path}: {cause}")]
    Io {
        path: PathBuf,
        what: String,
        /// In the message, not returned by `source()`: the message is whole wherever it is
        /// shown (API replies, stored errors) and a chain printer shows the cause once.
        cause: std::io::Error,
    },
    #[error("{0}")]
    Options(String),
    #[error(transparent)]
    Model(#[from] ModelError),
    #[error(
        "{path} changed since the study was created (sha256 {recorded} then, {now} now); restore it or start a new study"
    )]
    Changed {
        path: String,
        recorded: String,
        now: String,
    },
    #[error("{path} is part of the study's robot but is missing: {reason}")]
    Missing { path: String, reason: String },
    #[error("the study's robot record does not fit this source: {0}")]
    Record(String),
}

/// The robot being co-designed: base robot, variation spec and screener, with their record.
#[derive(Debug, Clone)]
pub struct Workbench {
    source: RobotSource,
    record: RobotRecord,
    spec: VariationSpec,
    screener: Screener,
}

impl Workbench {
    /// The built-in iRonCub-Mk3 with its own variation spec (both embedded in the binary).
    pub fn builtin() -> Self {
        Self::build(&RobotSource::builtin())
            .expect("the embedded iRonCub-Mk3 model and spec are valid (checked by unit tests)")
    }

    /// Builds the robot of `source`: reads the model and the spec, hashes every file they
    /// consist of, resolves the spec and the screening against the base robot.
    pub fn build(source: &RobotSource) -> Result<Self, RobotError> {
        let source = source.absolute()?;
        let mut files = Vec::new();
        let base = match &source.model {
            ModelSource::Builtin => {
                files.push(FileDigest::of(
                    "model",
                    &format!("{} (built in)", jc_model::builtin::IRONCUB_MK3_PATH),
                    jc_model::builtin::IRONCUB_MK3_TOML.as_bytes(),
                ));
                builtin_base()
            }
            ModelSource::Urdf { path, package_root } => {
                let text = read(path, "the URDF")?;
                files.push(FileDigest::of("model", &path.display().to_string(), &text));
                let text = String::from_utf8(text).map_err(|_| {
                    RobotError::Model(ModelError::Urdf {
                        path: path.clone(),
                        message: "not UTF-8 text".into(),
                    })
                })?;
                let base_dir = path.parent().unwrap_or(Path::new("."));
                let robot = with_builtin_servos(jc_model::urdf::parse_urdf(
                    &text,
                    path,
                    base_dir,
                    package_root.as_deref(),
                )?);
                for mesh in mesh_files(&robot) {
                    let bytes = std::fs::read(&mesh).map_err(|e| RobotError::Missing {
                        path: mesh.display().to_string(),
                        reason: format!("a mesh of the URDF cannot be read: {e}"),
                    })?;
                    files.push(FileDigest::of("mesh", &mesh.display().to_string(), &bytes));
                }
                robot
            }
        };
        let spec = match &source.variation {
            None => {
                files.push(FileDigest::of(
                    "variation",
                    &format!("{BUILTIN_VARIATION_PATH} (built in)"),
                    IRONCUB_MK3_TOML.as_bytes(),
                ));
                VariationSpec::ironcub_mk3()
            }
            Some(path) => {
                let bytes = read(path, "the variation spec")?;
                files.push(FileDigest::of(
                    "variation",
                    &path.display().to_string(),
                    &bytes,
                ));
                VariationSpec::from_toml_str(&String::from_utf8_lossy(&bytes), path)?
            }
        };
        let screener = Screener::new(&base, &spec)?;
        let record = RobotRecord::new(source.clone(), files);
        Ok(Self {
            source,
            record,
            spec,
            screener,
        })
    }

    /// Rebuilds a stored robot and checks that it is the one recorded: a file that changed,
    /// vanished or is no longer part of the model is an error naming it.
    pub fn from_record(record: &RobotRecord) -> Result<Self, RobotError> {
        let bench = Self::build(&record.source).map_err(|e| match e {
            // The recorded paths are absolute, so a missing one is a file that vanished.
            RobotError::Io { path, cause, .. } => RobotError::Missing {
                path: path.display().to_string(),
                reason: cause.to_string(),
            },
            other => other,
        })?;
        record.check(&bench.record)?;
        Ok(bench)
    }

    /// Where the robot came from (absolute paths).
    pub fn source(&self) -> &RobotSource {
        &self.source
    }

    /// What it was built from: the record a study stores.
    pub fn record(&self) -> &RobotRecord {
        &self.record
    }

    /// The base robot (every parameter at zero).
    pub fn base(&self) -> &Robot {
        self.screener.variation().base()
    }

    /// The variation spec.
    pub fn spec(&self) -> &VariationSpec {
        &self.spec
    }

    /// The screener (which holds the resolved variation).
    pub fn screener(&self) -> &Screener {
        &self.screener
    }

    /// The resolved variation: realises designs.
    pub fn variation(&self) -> &jc_model::variation::Variation {
        self.screener.variation()
    }

    /// The robot of one design.
    pub fn realise(&self, params: &DesignParams) -> Result<Robot, ModelError> {
        self.screener.variation().realise(params)
    }

    /// The DoE sample of this robot: designs failing the structural and assembly screening
    /// are replaced, and the report carries the realised mass range.
    pub fn sample(&self, settings: &DoeSettings) -> Result<(Vec<Design>, DoeReport), DesignError> {
        let feasible = |p: &DesignParams| self.screener.feasibility(p);
        let mass = |p: &DesignParams| {
            self.screener
                .variation()
                .total_mass_kg(p)
                .map_err(|e| e.to_string())
        };
        crate::doe::generate(settings, &feasible, Some(&mass))
    }
}

fn read(path: &Path, what: &str) -> Result<Vec<u8>, RobotError> {
    std::fs::read(path).map_err(|cause| RobotError::Io {
        path: path.to_path_buf(),
        what: what.to_string(),
        cause,
    })
}

/// Every mesh file the robot's visuals use, once each, in link order.
fn mesh_files(robot: &Robot) -> Vec<PathBuf> {
    let mut out: Vec<PathBuf> = Vec::new();
    for link in &robot.links {
        for v in &link.visuals {
            if let Geometry::Mesh { path, .. } = &v.geometry
                && !out.contains(path)
            {
                out.push(path.clone());
            }
        }
    }
    out
}

/// The built-in iRonCub-Mk3 description: the one place the workspace builds it.
fn builtin_base() -> Robot {
    jc_model::builtin::ironcub_mk3()
}

/// A URDF carries neither a home posture nor position-servo gains: borrow the built-in
/// model's for the revolute joints of the same name (the iRonCub-Mk3 names).
fn with_builtin_servos(mut robot: Robot) -> Robot {
    let builtin = builtin_base();
    let revolute = |r: &Robot, name: &str| {
        r.joint_index(name)
            .map(|j| r.joints[j].kind == JointKind::Revolute)
            .unwrap_or(false)
    };
    if robot.home_posture.is_empty() {
        robot.home_posture = builtin
            .home_posture
            .iter()
            .filter(|(n, _)| revolute(&robot, n))
            .map(|(n, q)| (n.clone(), *q))
            .collect();
    }
    if robot.servos.is_empty() {
        robot.servos = builtin
            .servos
            .iter()
            .filter(|(n, _)| revolute(&robot, n))
            .map(|(n, g)| (n.clone(), *g))
            .collect();
    }
    robot
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtin_builds_and_its_record_round_trips() {
        let bench = Workbench::builtin();
        assert_eq!(bench.base().revolute_joints().count(), 26);
        assert_eq!(bench.spec().parameters.len(), 8);
        let record = bench.record();
        assert_eq!(record.files.len(), 2);
        assert_eq!(record.sha256.len(), 64);
        let json = serde_json::to_string(record).unwrap();
        let back: RobotRecord = serde_json::from_str(&json).unwrap();
        assert_eq!(&back, record);
        let again = Workbench::from_record(&back).unwrap();
        assert_eq!(again.record(), record);
        assert!(bench.source().is_builtin());
    }

    #[test]
    fn command_line_sources() {
        let s = RobotSource::from_options("builtin", Some(Path::new("/tmp")), None).unwrap();
        assert!(s.is_builtin());
        let e = RobotSource::from_options("", None, None)
            .unwrap_err()
            .to_string();
        assert!(e.contains("--model"), "{e}");
        let e = Workbench::build(&RobotSource::from_options("/no/such.urdf", None, None).unwrap())
            .unwrap_err()
            .to_string();
        assert!(e.contains("/no/such.urdf") && e.contains("URDF"), "{e}");
    }
}
