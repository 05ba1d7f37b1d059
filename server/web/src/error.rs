//! The API's error type: every failure becomes `{"error": "...", "field": ...}` with a status.

use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use jc_store::StoreError;
use jc_study::StudyError;

use crate::manager::ManagerError;

/// An API failure: the HTTP status, a message for people and the offending input, if any.
#[derive(Debug, Clone, PartialEq)]
pub struct ApiError {
    /// HTTP status (4xx for the client's mistakes, 5xx for the server's).
    pub status: StatusCode,
    /// What went wrong, in words.
    pub message: String,
    /// The request key, query parameter or header at fault.
    pub field: Option<String>,
}

impl ApiError {
    /// An error with a status and a message, no field.
    pub fn new(status: StatusCode, message: impl Into<String>) -> Self {
        Self {
            status,
            message: message.into(),
            field: None,
        }
    }

    /// Names the input at fault.
    pub fn field(mut self, field: impl Into<String>) -> Self {
        self.field = Some(field.into());
        self
    }

    /// 400: the request cannot be understood (malformed JSON, unknown key, bad query).
    pub fn bad_request(message: impl Into<String>) -> Self {
        Self::new(StatusCode::BAD_REQUEST, message)
    }

    /// 422: well-formed but invalid input.
    pub fn invalid(field: impl Into<String>, message: impl Into<String>) -> Self {
        Self::new(StatusCode::UNPROCESSABLE_ENTITY, message).field(field)
    }

    /// 404.
    pub fn not_found(message: impl Into<String>) -> Self {
        Self::new(StatusCode::NOT_FOUND, message)
    }

    /// 409: the request does not fit the resource's current state.
    pub fn conflict(message: impl Into<String>) -> Self {
        Self::new(StatusCode::CONFLICT, message)
    }

    /// 500: the server failed.
    pub fn internal(message: impl Into<String>) -> Self {
        Self::new(StatusCode::INTERNAL_SERVER_ERROR, message)
    }
}

impl std::fmt::Display for ApiError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} {}", self.status.as_u16(), self.message)?;
        if let Some(field) = &self.field {
            write!(f, " (field {field})")?;
        }
        Ok(())
    }
}

impl std::error::Error for ApiError {}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let body = serde_json::json!({ "error": self.message, "field": self.field });
        (self.status, axum::Json(body)).into_response()
    }
}

impl From<StoreError> for ApiError {
    fn from(e: StoreError) -> Self {
        match &e {
            StoreError::UnknownStudy { id, .. } => {
                Self::not_found(format!("no study with id {id}"))
            }
            StoreError::UnknownEvaluation { id, .. } => {
                Self::not_found(format!("no evaluation with id {id}"))
            }
            StoreError::UnknownCampaign { id, .. } => {
                Self::not_found(format!("no campaign with id {id}"))
            }
            // Busy database: the client may retry.
            StoreError::Locked { .. } => Self::new(StatusCode::SERVICE_UNAVAILABLE, e.to_string()),
            _ => Self::internal(e.to_string()),
        }
    }
}

impl From<StudyError> for ApiError {
    fn from(e: StudyError) -> Self {
        match e {
            StudyError::Setting { field, .. } => Self::invalid(field, e.to_string()),
            StudyError::Track(_) => Self::invalid("track", e.to_string()),
            // The study's robot files changed or vanished: nothing is run or written.
            StudyError::Robot { .. } => {
                Self::new(StatusCode::CONFLICT, e.to_string()).field("robot")
            }
            // A robust study's set file changed or vanished since the study was created.
            StudyError::ScenarioSet { .. } => Self::conflict(e.to_string()).field("scenarios"),
            // The study's database is this crate's SQLite store: map its errors as the store's.
            StudyError::Store(p) => match p.downcast::<StoreError>() {
                Ok(s) => s.into(),
                Err(p) => Self::internal(p.to_string()),
            },
            other => Self::internal(other.to_string()),
        }
    }
}

impl From<ManagerError> for ApiError {
    fn from(e: ManagerError) -> Self {
        match e {
            ManagerError::Store(s) => s.into(),
            // Refused work while stopping: the client may retry against the next server.
            ManagerError::ShuttingDown => Self::new(StatusCode::SERVICE_UNAVAILABLE, e.to_string()),
            // The action does not fit the study's state.
            ManagerError::NotActive { .. }
            | ManagerError::AlreadyRunning(_)
            | ManagerError::AlreadyQueued(_)
            | ManagerError::AlreadyFinished(_) => Self::conflict(e.to_string()).field("state"),
            ManagerError::MaxRunning(_) => Self::internal(e.to_string()),
            // The study's robot files changed or vanished (named): nothing was queued.
            ManagerError::Robot(e) => e.into(),
        }
    }
}

/// A blocking task that panicked or was cancelled.
impl From<tokio::task::JoinError> for ApiError {
    fn from(e: tokio::task::JoinError) -> Self {
        Self::internal(format!("a server task failed: {e}"))
    }
}

/// Runs blocking work (SQLite, sampling, flights) on tokio's blocking pool, never on the
/// async runtime's worker threads.
pub async fn blocking<T, F>(f: F) -> Result<T, ApiError>
where
    F: FnOnce() -> Result<T, ApiError> + Send + 'static,
    T: Send + 'static,
{
    tokio::task::spawn_blocking(f).await?
}

#[cfg(test)]
mod tests {
    use super::*;
    use jc_store::StudyState;

    #[test]
    fn manager_errors_map_to_their_statuses() {
        let cases = [
            (
                ManagerError::ShuttingDown,
                StatusCode::SERVICE_UNAVAILABLE,
                None,
            ),
            (
                ManagerError::NotActive {
                    id: 3,
                    state: StudyState::Finished,
                },
                StatusCode::CONFLICT,
                Some("state"),
            ),
            (
                ManagerError::AlreadyRunning(3),
                StatusCode::CONFLICT,
                Some("state"),
            ),
            (
                ManagerError::AlreadyQueued(3),
                StatusCode::CONFLICT,
                Some("state"),
            ),
            (
                ManagerError::AlreadyFinished(3),
                StatusCode::CONFLICT,
                Some("state"),
            ),
            (
                ManagerError::MaxRunning(0),
                StatusCode::INTERNAL_SERVER_ERROR,
                None,
            ),
        ];
        for (e, status, field) in cases {
            let message = e.to_string();
            let api = ApiError::from(e);
            assert_eq!(api.status, status, "{message}");
            assert_eq!(api.field.as_deref(), field, "{message}");
            assert_eq!(api.message, message);
        }
        let unknown = ManagerError::Store(StoreError::UnknownStudy {
            id: 9,
            path: "x.db".into(),
        });
        assert_eq!(ApiError::from(unknown).status, StatusCode::NOT_FOUND);
    }
}
