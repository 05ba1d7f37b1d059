//! Error type of studies.

use thiserror::Error;

use jc_optimize::OptimizeError;

/// Everything that can go wrong configuring, running or reading a study.
#[derive(Debug, Error)]
pub enum StudyError {
    /// A study setting is out of range.
    #[error("{field} = {value}: {reason}")]
    Setting {
        field: &'static str,
        value: String,
        reason: String,
    },
    /// The track cannot be loaded.
    #[error(transparent)]
    Track(#[from] jc_flight::TrackError),
    /// The study database failed.
    #[error(transparent)]
    Store(#[from] crate::persist::PersistError),
    /// The optimiser refused its input.
    #[error(transparent)]
    Optimize(#[from] OptimizeError),
    /// Sampling or clustering the designs failed.
    #[error(transparent)]
    Design(#[from] jc_design::DesignError),
    /// The robot model cannot be built.
    #[error(transparent)]
    Model(#[from] jc_model::ModelError),
    /// A study's robot cannot be rebuilt from its record (a file changed or is missing).
    /// The cause is in the message and not returned by `source()`, so a message is whole
    /// wherever it is shown (API replies, stored errors) and a chain printer (the CLI's)
    /// shows it once; the same holds for `Json`.
    #[error("study {study}: {cause}")]
    Robot {
        study: i64,
        cause: jc_design::RobotError,
    },
    /// A flight could not be set up.
    #[error(transparent)]
    Flight(#[from] jc_flight::FlightError),
    /// A stored study does not match what this build regenerates from its configuration.
    #[error("study {study}: {reason}")]
    Inconsistent { study: i64, reason: String },
    /// A survey was asked for, but the study is a co-design study.
    #[error("study {0} is not a design survey (see `jetcodesign study show {0}`)")]
    NotASurvey(i64),
    /// An evaluator returned something that is neither a clean success nor a clean failure.
    #[error("study {study}: generation {generation}, index {index}: unusable evaluation: {reason}")]
    Outcome {
        study: i64,
        generation: u64,
        index: usize,
        reason: String,
    },
    /// An evaluation panicked (a bug; the study is marked failed and can be resumed).
    #[error("study {study}: an evaluation panicked: {message}")]
    Panicked { study: i64, message: String },
    /// The Slurm executor cannot submit, follow or read back a generation's array tasks.
    #[error("study {study}: Slurm: {message}")]
    Slurm { study: i64, message: String },
    /// The hand-off bundle of an evaluation cannot be written.
    #[error("bundle of evaluation {evaluation}: {reason}")]
    Bundle { evaluation: i64, reason: String },
    /// A robust study's scenario set file cannot be read again as the study hashed it (the
    /// hand-off bundle copies it).
    #[error("study {study}: scenario set {file}: {reason}")]
    ScenarioSet {
        study: i64,
        file: String,
        reason: String,
    },
    /// JSON (de)serialisation of a study record failed.
    #[error("{what}: {cause}")]
    Json {
        what: String,
        cause: serde_json::Error,
    },
}

impl StudyError {
    pub(crate) fn json(what: impl Into<String>) -> impl FnOnce(serde_json::Error) -> Self {
        let what = what.into();
        move |cause| Self::Json { what, cause }
    }
}

#[cfg(test)]
mod tests {
    use std::error::Error;
    use std::path::Path;

    use super::*;
    use crate::protocol::ProtocolError;

    /// The messages of `e` and its sources, outermost first (what a chain printer shows).
    fn chain(e: &(dyn Error + 'static)) -> Vec<String> {
        std::iter::successors(Some(e), |&e| e.source())
            .map(|e| e.to_string())
            .collect()
    }

    #[test]
    fn every_cause_is_printed_once() {
        let missing = Path::new("/nonexistent/robot.urdf");
        let model = jc_model::urdf::load_urdf(missing, None).unwrap_err();
        let robot = jc_design::Workbench::build(
            &jc_design::RobotSource::from_options("/nonexistent/robot.urdf", None, None).unwrap(),
        )
        .unwrap_err();
        let json = serde_json::from_str::<u32>("x").unwrap_err();
        let errors: Vec<Box<dyn Error>> = vec![
            Box::new(StudyError::Model(model)),
            Box::new(StudyError::Robot {
                study: 3,
                cause: robot,
            }),
            Box::new(StudyError::json("study 3 configuration")(json)),
            Box::new(ProtocolError::from(
                jc_model::urdf::load_urdf(missing, None).unwrap_err(),
            )),
        ];
        for e in &errors {
            let messages = chain(e.as_ref());
            let text = messages.join("\nCaused by: ");
            // The OS's reason (or serde's) is in the message, and only once in the chain.
            let reason = if text.contains("expected value") {
                "expected value"
            } else {
                "No such file or directory"
            };
            assert_eq!(text.matches(reason).count(), 1, "{text}");
            assert!(messages[0].contains(reason), "{text}");
        }
    }
}
