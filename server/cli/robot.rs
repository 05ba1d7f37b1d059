//! The option group naming the robot being co-designed, flattened into every command that
//! realises designs: `--model builtin|URDF`, `--package-root DIR`, `--variation FILE`.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use jc_design::{RobotSource, Workbench};

/// Which robot: the built-in iRonCub-Mk3 or a URDF, and the variation spec applied to it.
#[derive(Args, Clone, Debug)]
pub(crate) struct RobotArgs {
    /// Base robot: `builtin` (iRonCub-Mk3) or a URDF path. A URDF without home posture or servo
    /// gains gets the built-in model's for the joints of the same name.
    #[arg(long, default_value = "builtin")]
    pub(crate) model: String,
    /// Root that `package://` mesh URIs of a URDF resolve against.
    #[arg(long)]
    pub(crate) package_root: Option<PathBuf>,
    /// Variation spec (TOML) mapping the parameters to edits; default: the iRonCub-Mk3 one.
    #[arg(long)]
    pub(crate) variation: Option<PathBuf>,
}

impl RobotArgs {
    /// Where the robot comes from.
    pub(crate) fn source(&self) -> anyhow::Result<RobotSource> {
        Ok(RobotSource::from_options(
            &self.model,
            self.package_root.as_deref(),
            self.variation.as_deref(),
        )?)
    }

    /// The robot, built once: base, variation spec, screener and record.
    pub(crate) fn workbench(&self) -> anyhow::Result<Workbench> {
        let source = self.source()?;
        Workbench::build(&source)
            .with_context(|| format!("cannot build the robot {}", source.describe()))
    }
}
