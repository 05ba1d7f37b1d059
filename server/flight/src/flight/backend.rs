//! Choosing the QP backend of a flight by name (command line, JSON, study settings).

use serde::{Deserialize, Serialize};

use jc_model::Robot;

use crate::flight::{FlightError, FlightResult, FlightSettings, fly_until};
use crate::objectives::ObjectiveBound;
use crate::qp::{ClarabelQp, ClarabelQpSettings};
use crate::qp_fast::{FastQp, FastQpSettings};

/// Which QP solver the MPC uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum QpBackend {
    /// The structure-exploiting exact solver (qp_fast): same answers, far faster.
    #[default]
    Fast,
    /// clarabel's interior-point solver on the sparse formulation (the reference backend).
    Clarabel,
}

impl QpBackend {
    /// The name used on the command line and in JSON.
    pub fn name(self) -> &'static str {
        match self {
            Self::Fast => "fast",
            Self::Clarabel => "clarabel",
        }
    }
}

impl std::fmt::Display for QpBackend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for QpBackend {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "fast" => Ok(Self::Fast),
            "clarabel" => Ok(Self::Clarabel),
            other => Err(format!(
                "unknown QP backend '{other}' (expected: fast, clarabel)"
            )),
        }
    }
}

/// Flies `robot` with the MPC solved by `backend`.
pub fn fly_with(
    robot: &Robot,
    settings: &FlightSettings,
    backend: QpBackend,
) -> Result<FlightResult, FlightError> {
    fly_with_until(robot, settings, backend, |_| false)
}

/// [`fly_with`] with [`fly_until`]'s early stop.
pub fn fly_with_until(
    robot: &Robot,
    settings: &FlightSettings,
    backend: QpBackend,
    stop: impl FnMut(&ObjectiveBound) -> bool,
) -> Result<FlightResult, FlightError> {
    match backend {
        QpBackend::Fast => fly_until(
            robot,
            settings,
            FastQp::new(FastQpSettings::default()),
            stop,
        ),
        QpBackend::Clarabel => fly_until(
            robot,
            settings,
            ClarabelQp::new(ClarabelQpSettings::default()),
            stop,
        ),
    }
}
