//! `GET /v1/jobs/{id}/spec`: the job document as the pipeline reads it, every default filled
//! in (`checks.max_volume_change`, `fps`, `output.check_overlay`, ...), so a client learns a
//! job's settings and check thresholds without knowing the defaults. The page draws its
//! charts' thresholds and plays the frames at `fps` from it.

use std::sync::Arc;

use axum::Json;
use axum::extract::{Path, State};
use axum::http::StatusCode;

use super::App;
use super::api_error::ApiError;

/// The job's document with its defaults (the job's schema: `kinetrace schema`).
#[utoipa::path(get, path = "/v1/jobs/{id}/spec", tag = "jobs", params(("id" = String, Path)),
    responses((status = 200, description = "the job document, defaults filled in", body = Object),
        (status = 404, body = ApiError)),
    security(("bearer" = [])))]
pub(crate) async fn spec(
    State(app): State<Arc<App>>,
    Path(id): Path<String>,
) -> Result<Json<serde_json::Value>, ApiError> {
    let store = app.store.clone();
    let id2 = id.clone();
    let job = tokio::task::spawn_blocking(move || store.job(&id2)).await.map_err(ApiError::internal)??;
    let Some(job) = job else {
        return Err(ApiError::new(StatusCode::NOT_FOUND, format!("no job with id '{id}'")));
    };
    // The document was checked when it was accepted; it parses as it did then.
    let (spec, _) = jobs::spec::parse_spec(&job.spec, "job").map_err(ApiError::internal)?;
    Ok(Json(serde_json::to_value(&spec).map_err(ApiError::internal)?))
}
