//! `GET /v1/jobs/{id}/motion.html`: the motion checks' plots of a job, the very page that
//! `jobs::motion_plot` writes into the job's output folder when its run starts (one
//! implementation for the CLI and the service). Served as it is, with a content security
//! policy that allows no script and nothing from elsewhere (the page is inline SVG and CSS).

use std::sync::Arc;

use axum::body::Body;
use axum::extract::{Path, State};
use axum::http::{StatusCode, header};
use axum::response::Response;

use super::App;
use super::api_error::ApiError;
use super::job_files::job_dir;

/// The motion checks' plots (foot slide, floor, pops, jitter) as a self-contained HTML page.
#[utoipa::path(get, path = "/v1/jobs/{id}/motion.html", tag = "jobs", params(("id" = String, Path)),
    responses((status = 200, description = "the plots, self-contained HTML (inline SVG, no script)", body = String, content_type = "text/html"),
              (status = 404, description = "no such job, or its run has not analysed the motion yet", body = ApiError)),
    security(("bearer" = [])))]
pub(crate) async fn motion_html(State(app): State<Arc<App>>, Path(id): Path<String>) -> Result<Response, ApiError> {
    let job = app.store.job(&id)?.ok_or_else(|| ApiError::new(StatusCode::NOT_FOUND, format!("no job '{id}'")))?;
    let path = job_dir(&app.config.data, &id).join("out").join(jobs::layout::motion_html(&job.name));
    let bytes = match tokio::fs::read(&path).await {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return Err(ApiError::new(
                StatusCode::NOT_FOUND,
                format!("job '{id}' has no motion plots yet (it is {}; the motion checks may be off)", job.state),
            ));
        }
        Err(e) => return Err(ApiError::internal(e)),
    };
    let mut r = Response::new(Body::from(bytes));
    let h = r.headers_mut();
    h.insert(header::CONTENT_TYPE, header::HeaderValue::from_static("text/html; charset=utf-8"));
    h.insert(
        header::CONTENT_SECURITY_POLICY,
        header::HeaderValue::from_static("default-src 'none'; style-src 'unsafe-inline'; img-src data:"),
    );
    h.insert(header::CACHE_CONTROL, header::HeaderValue::from_static("no-cache"));
    Ok(r)
}
