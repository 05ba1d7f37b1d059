//! One flight evaluation with a chosen QP backend: the entry point the CLI, the study runner
//! and batch workers share.

use serde::{Deserialize, Serialize};

use jc_model::Robot;

use crate::flight::{FlightError, FlightResult, FlightSettings, fly};
use crate::qp::{ClarabelQp, ClarabelQpSettings};

/// Which QP solver the MPC uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum QpBackend {
    /// clarabel's interior-point solver on the sparse formulation (the reference backend).
    #[default]
    Clarabel,
}

impl std::str::FromStr for QpBackend {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "clarabel" => Ok(Self::Clarabel),
            other => Err(format!("unknown QP backend '{other}' (expected: clarabel)")),
        }
    }
}

/// Flies `robot` with the MPC solved by `backend`.
pub fn fly_with(
    robot: &Robot,
    settings: &FlightSettings,
    backend: QpBackend,
) -> Result<FlightResult, FlightError> {
    match backend {
        QpBackend::Clarabel => fly(
            robot,
            settings,
            ClarabelQp::new(ClarabelQpSettings::default()),
        ),
    }
}
