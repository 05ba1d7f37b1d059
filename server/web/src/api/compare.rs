//! `GET /api/compare?ids=1,2,3`: studies compared against one common reference point, the
//! same JSON as `jetcodesign study compare --json` ([`jc_study::compare`]).

use std::sync::Arc;

use axum::Json;
use axum::extract::{RawQuery, State};
use jc_study::compare::{Comparison, MAX_COMPARED, compare as compare_studies};

use crate::api::studies::read_store;
use crate::api::{parse_id, parse_query};
use crate::error::{ApiError, blocking};
use crate::state::AppState;

/// Parses `ids=1,2,3` (also `ids=1&ids=2`): positive integers, each once, at least one.
pub fn parse_ids(raw: Option<&str>) -> Result<Vec<i64>, ApiError> {
    let mut ids: Vec<i64> = Vec::new();
    for (_, value) in parse_query(raw, &["ids"])? {
        for part in value.split(',') {
            let id = parse_id(part.trim(), "ids")?;
            if ids.contains(&id) {
                return Err(
                    ApiError::bad_request(format!("ids names study {id} twice")).field("ids")
                );
            }
            ids.push(id);
        }
    }
    if ids.is_empty() {
        return Err(ApiError::bad_request("ids: name at least one study (ids=1,2,3)").field("ids"));
    }
    if ids.len() > MAX_COMPARED {
        return Err(ApiError::bad_request(format!(
            "ids names {} studies, at most {MAX_COMPARED}",
            ids.len()
        ))
        .field("ids"));
    }
    Ok(ids)
}

/// `GET /api/compare?ids=…`: 200 the comparison; 400 a malformed or repeated id, 404 an
/// unknown study, 422 when none of the studies has a feasible evaluation yet.
pub async fn compare(
    State(state): State<Arc<AppState>>,
    RawQuery(raw): RawQuery,
) -> Result<Json<Comparison>, ApiError> {
    let ids = parse_ids(raw.as_deref())?;
    let comparison = blocking(move || {
        let store = read_store(&state)?;
        Ok(compare_studies(&store, &ids)?)
    })
    .await?;
    Ok(Json(comparison))
}
