//! A design survey's statistics: `GET /api/surveys/{id}`.

use std::sync::Arc;

use axum::Json;
use axum::extract::{Path, State};
use jc_study::StudyError;
use jc_study::survey::{SurveyReport, survey_report};

use crate::api::parse_id;
use crate::api::studies::read_store;
use crate::error::{ApiError, blocking};
use crate::state::AppState;

/// `GET /api/surveys/{id}`: the survey's settings, statistics and every flight so far; 404 for
/// an unknown study or a co-design study (not a survey), 400 for a malformed id.
pub async fn show(
    State(state): State<Arc<AppState>>,
    Path(id): Path<String>,
) -> Result<Json<SurveyReport>, ApiError> {
    let id = parse_id(&id, "id")?;
    blocking(move || {
        let store = read_store(&state)?;
        match survey_report(&store, id) {
            Ok(report) => Ok(Json(report)),
            Err(e @ StudyError::NotASurvey(_)) => Err(ApiError::not_found(e.to_string())),
            Err(e) => Err(e.into()),
        }
    })
    .await
}
