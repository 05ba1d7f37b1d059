//! Design space for jetcodesign: DoE sampling of the 8-parameter grid, structural screening,
//! clustering into representative designs, and the design/cluster file formats.

pub mod cluster;
pub mod digest;
pub mod doe;
pub mod error;
pub mod io;
pub mod screening;
pub mod spread;
pub mod workbench;

pub use cluster::{
    Cluster, ClusterSettings, Clustering, ParamSensitivity, ParamSpread, cluster, sensitivity,
};
pub use doe::{DoeReport, DoeSettings, LevelCounts, MassRange, generate};
pub use error::DesignError;
pub use io::{
    DesignSet, Format, Generation, read_design_set, read_designs, write_design_set, write_designs,
};
pub use spread::Spread;
pub use workbench::{ModelSource, RobotError, RobotRecord, RobotSource, Workbench};

use jc_model::DesignParams;
use serde::{Deserialize, Serialize};

/// One sampled design: a stable id (its index in the DoE) and its 8 parameter increments.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(into = "io::DesignRecord", from = "io::DesignRecord")]
pub struct Design {
    pub id: u32,
    pub params: DesignParams,
}
