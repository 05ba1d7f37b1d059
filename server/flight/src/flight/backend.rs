//! Choosing the QP backend of a flight by name (command line, JSON, study settings).

use jc_model::Robot;

use crate::flight::{FlightError, FlightResult, FlightSettings, fly_until};
use crate::objectives::ObjectiveBound;
use crate::qp::{ClarabelQp, ClarabelQpSettings};
use crate::qp_fast::{FastQp, FastQpSettings};

jc_model::named_enum! {
    /// Which QP solver the MPC uses (its name on the command line and in JSON).
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
    pub enum QpBackend("QP backend") {
        /// The structure-exploiting exact solver (qp_fast): same answers, far faster.
        #[default]
        Fast = "fast",
        /// clarabel's interior-point solver on the sparse formulation (the reference backend).
        Clarabel = "clarabel",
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
