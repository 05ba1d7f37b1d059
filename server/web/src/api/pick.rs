//! `GET /api/studies/{id}/pick?method=knee|compromise|pseudo-weights&weights=W1,W2`: one design
//! on a study's front, the report `jetcodesign study pick --json` prints ([`jc_study::pick`]).

use std::sync::Arc;

use axum::Json;
use axum::extract::{Path, RawQuery, State};
use jc_study::pick::{PickMethod, PickReport, parse_weights, pick as pick_on_front};

use crate::api::studies::read_store;
use crate::api::{parse_id, parse_query};
use crate::error::{ApiError, blocking};
use crate::state::AppState;

/// 200 the report (an empty `picked` with a `message` when the method finds nothing); 400 an
/// unknown parameter or malformed id, 404 an unknown study, 422 a missing or unknown `method`
/// or unusable `weights`.
pub async fn pick(
    State(state): State<Arc<AppState>>,
    Path(id): Path<String>,
    RawQuery(query): RawQuery,
) -> Result<Json<PickReport>, ApiError> {
    let id = parse_id(&id, "id")?;
    let mut method = None;
    let mut weights = None;
    for (key, value) in parse_query(query.as_deref(), &["method", "weights"])? {
        if key == "method" {
            method = Some(value.parse::<PickMethod>()?);
        } else {
            weights = Some(parse_weights(&value)?);
        }
    }
    let method = method.ok_or_else(|| {
        ApiError::invalid(
            "method",
            "method is required (knee, compromise or pseudo-weights)",
        )
    })?;
    let report = blocking(move || {
        let store = read_store(&state)?;
        Ok(pick_on_front(&store, id, method, weights.as_deref())?)
    })
    .await?;
    Ok(Json(report))
}
