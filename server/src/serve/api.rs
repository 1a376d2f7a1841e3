//! The `/v1` handlers: submit, list, show, cancel, retry, priority, frames and report.

use std::sync::Arc;

use axum::Json;
use axum::body::Body;
use axum::extract::{Multipart, Path, Query, State};
use axum::http::{HeaderMap, StatusCode, header};
use axum::response::{IntoResponse, Response};
use serde::{Deserialize, Serialize};
use utoipa::{IntoParams, ToSchema};

use super::App;
#[cfg(test)]
pub(crate) use super::api_error::JOB_STATE_NAMES;
pub(crate) use super::api_error::{ApiError, ApiResult, DATA_FOLDER, FrameStateName, JobStateName};
use super::job_end::JobEnd;
use super::job_files::job_dir;
use super::outputs::{FrameFormat, mask_matte, missing_mask_reason, missing_reason};
use super::store::{FrameRow, Inserted, JOB_STATES, JobRow, NewJob};
use super::upload;
use super::views::{CachedView, JobView};

#[derive(Debug, Serialize, ToSchema)]
pub(crate) struct JobList {
    pub(crate) jobs: Vec<JobView>,
    /// Jobs matching the filter, over all pages.
    pub(crate) total: i64,
    pub(crate) limit: i64,
    pub(crate) offset: i64,
}

/// A page of one job's frames, in frame order.
#[derive(Debug, Serialize, ToSchema)]
pub(crate) struct FramePage {
    pub(crate) frames: Vec<FrameRow>,
    /// Frames matching the filter, over all pages.
    pub(crate) total: i64,
    pub(crate) limit: i64,
    pub(crate) offset: i64,
}

/// The job's current view (cached until the job changes), or 404.
async fn view(app: &Arc<App>, id: &str) -> ApiResult<Arc<CachedView>> {
    app.views.get(&app.store, id).await?.ok_or_else(|| ApiError::not_found(id))
}

/// A view as a JSON answer with its ETag.
fn view_response(status: StatusCode, v: &CachedView) -> Response {
    let mut r = Response::new(Body::from(v.body.clone()));
    *r.status_mut() = status;
    let h = r.headers_mut();
    h.insert(header::CONTENT_TYPE, header::HeaderValue::from_static("application/json"));
    h.insert(header::CACHE_CONTROL, header::HeaderValue::from_static("no-cache"));
    if let Ok(tag) = header::HeaderValue::from_str(&v.etag) {
        h.insert(header::ETAG, tag);
    }
    r
}

async fn job_or_404(app: &App, id: &str) -> ApiResult<JobRow> {
    let key = id.to_string();
    app.db(move |s| s.job(&key)).await?.ok_or_else(|| ApiError::not_found(id))
}

#[derive(Debug, Deserialize, IntoParams)]
#[into_params(parameter_in = Query)]
pub(crate) struct SubmitParams {
    /// 0 to 100 (default 50).
    #[param(minimum = 0, maximum = 100)]
    pub(crate) priority: Option<i64>,
}

/// The form of `POST /v1/jobs`.
#[derive(ToSchema)]
#[allow(dead_code)]
pub(crate) struct SubmitForm {
    /// The job document (JSON).
    job: String,
    /// One part per file the job uses, named by its relative path (`leg.rig.json`,
    /// `walk.clip.json`, the buffers and images of a .gltf, ...).
    #[schema(value_type = String, format = Binary)]
    files: Vec<u8>,
}

/// Submit a job with its files.
#[utoipa::path(post, path = "/v1/jobs", tag = "jobs",
    params(SubmitParams, ("Idempotency-Key" = Option<String>, Header, description = "a retried submission with the same key returns the same job")),
    request_body(content = inline(SubmitForm), content_type = "multipart/form-data"),
    responses(
        (status = 201, description = "accepted and queued", body = JobView),
        (status = 200, description = "the job this Idempotency-Key already made", body = JobView),
        (status = 400, description = "malformed form", body = ApiError),
        (status = 413, description = "upload over the size limit", body = ApiError),
        (status = 422, description = "the job is wrong: every problem is listed", body = ApiError),
        (status = 429, description = "the queue is full", body = ApiError),
        (status = 503, description = "the server is shutting down", body = ApiError)),
    security(("bearer" = [])))]
pub(crate) async fn submit(
    State(app): State<Arc<App>>,
    Query(params): Query<SubmitParams>,
    headers: HeaderMap,
    form: Result<Multipart, axum::extract::multipart::MultipartRejection>,
) -> ApiResult<Response> {
    let form = form.map_err(|e| {
        let given = headers.get(header::CONTENT_TYPE).and_then(|v| v.to_str().ok()).unwrap_or("none");
        ApiError::new(
            e.status(),
            format!(
                "the body must be multipart/form-data (a part `job` and one part per file the job uses), \
                 got Content-Type: {given} ({})",
                e.body_text()
            ),
        )
    })?;
    if app.stopping() {
        return Ok(ApiError::retry_later(
            StatusCode::SERVICE_UNAVAILABLE,
            "the server is shutting down; submit again later".into(),
            30,
        ));
    }
    if let Some(why) = app.disk.problem() {
        return Ok(ApiError::retry_later(StatusCode::INSUFFICIENT_STORAGE, format!("{why}; submit again later"), 300));
    }
    let key = match headers.get("idempotency-key").map(|v| v.to_str()) {
        None => None,
        Some(Ok(k)) if !k.trim().is_empty() && k.len() <= 256 => Some(k.trim().to_string()),
        Some(_) => {
            return Err(ApiError::new(StatusCode::BAD_REQUEST, "Idempotency-Key must be 1 to 256 visible characters"));
        }
    };
    let priority = params.priority.unwrap_or(50);
    if !(0..=100).contains(&priority) {
        return Err(ApiError::invalid(vec![jobs::Problem::field(
            "priority",
            format!("must be between 0 and 100, got {priority}"),
        )]));
    }
    let max_active = app.config.limits.max_queued_jobs;
    if let Some(r) = queue_full(app.db(|s| s.active_jobs()).await?, max_active) {
        return Ok(r);
    }
    let (job, files) = upload::read_form(&app, form).await?;
    let request_sha256 = request_fingerprint(job.as_deref(), &files);
    // A retried submission (same key, same content) gets its job back without being checked
    // again; the same key with other content is refused, as Stripe's API does.
    if let Some(k) = key.clone() {
        let existing = app.db(move |s| s.job_by_idempotency_key(&k)).await?;
        if let Some(existing) = existing {
            return idempotent_answer(&app, &existing.id, existing.request_sha256.as_deref() == Some(&request_sha256))
                .await;
        }
    }
    let id = uuid::Uuid::new_v4().to_string();
    let a = app.clone();
    let id2 = id.clone();
    let (name, spec, files, frames, warnings) = tokio::task::spawn_blocking(move || -> ApiResult<_> {
        let checked = upload::check(&a, job, files)?;
        let name = checked.name.clone();
        let (spec, files, frames, warnings) = upload::store_and_load(&a, &id2, checked)?;
        Ok((name, spec, files, frames, warnings))
    })
    .await
    .map_err(ApiError::internal)??;
    let (id2, name2, key2, sha2) = (id.clone(), name.clone(), key.clone(), request_sha256.clone());
    let inserted = app
        .db(move |s| {
            s.insert_job(
                &NewJob {
                    id: &id2,
                    name: &name2,
                    priority,
                    spec: &spec,
                    files: &files,
                    idempotency_key: key2.as_deref(),
                    request_sha256: &sha2,
                    frames: &frames,
                    warnings: &warnings,
                },
                max_active,
            )
        })
        .await;
    let inserted = match inserted {
        Ok(Inserted::Queued) => Ok(()),
        Ok(other) => Err(other),
        Err(e) => {
            let _ = tokio::fs::remove_dir_all(job_dir(&app.config.data, &id)).await;
            return Err(e);
        }
    };
    if let Err(refused) = inserted {
        let _ = tokio::fs::remove_dir_all(job_dir(&app.config.data, &id)).await;
        return match refused {
            Inserted::QueueFull { active } => Ok(queue_full(active, max_active).expect("the queue is full")),
            // Two submissions with one key at once: the other one won.
            Inserted::KeyTaken { id, same_request } => idempotent_answer(&app, &id, same_request).await,
            Inserted::Queued => unreachable!("handled above"),
        };
    }
    app.pool.notify();
    let frames_n = app
        .db({
            let id = id.clone();
            move |s| s.frame_counts(&id)
        })
        .await?
        .total;
    tracing::info!("job {id} ({name}): queued, {frames_n} frame(s)");
    let mut r = view_response(StatusCode::CREATED, &*view(&app, &id).await?);
    if let Ok(loc) = header::HeaderValue::from_str(&format!("/v1/jobs/{id}")) {
        r.headers_mut().insert(header::LOCATION, loc);
    }
    Ok(r)
}

/// 429 with `Retry-After` when `active` jobs fill the queue.
fn queue_full(active: i64, max_active: i64) -> Option<Response> {
    (active >= max_active).then(|| {
        let mut r = ApiError::new(
            StatusCode::TOO_MANY_REQUESTS,
            format!("the queue is full ({active} jobs queued or running, --max-queued); submit again later"),
        )
        .into_response();
        r.headers_mut().insert(header::RETRY_AFTER, header::HeaderValue::from_static("30"));
        r
    })
}

/// The answer to a submission whose Idempotency-Key job `id` already has.
async fn idempotent_answer(app: &Arc<App>, id: &str, same_request: bool) -> ApiResult<Response> {
    if !same_request {
        return Err(ApiError::invalid(vec![jobs::Problem::field(
            "Idempotency-Key",
            format!("was used for job {id}, submitted with a different job document or files; use a new key"),
        )]));
    }
    Ok(view_response(StatusCode::OK, &*view(app, id).await?))
}

/// sha256 over a submission: the job document and each file's name and content hash.
fn request_fingerprint(job: Option<&str>, files: &[(String, super::blobs::Staged)]) -> String {
    use sha2::{Digest, Sha256};
    let mut h = Sha256::new();
    h.update(b"kinetrace submission v1\0");
    let job = job.unwrap_or("");
    h.update((job.len() as u64).to_le_bytes());
    h.update(job.as_bytes());
    let mut names: Vec<(&str, &str)> = files.iter().map(|(k, s)| (k.as_str(), s.sha256.as_str())).collect();
    names.sort();
    for (name, sha) in names {
        h.update(name.as_bytes());
        h.update([0]);
        h.update(sha.as_bytes());
    }
    super::blobs::hex(&h.finalize())
}

#[derive(Debug, Deserialize, IntoParams)]
#[into_params(parameter_in = Query)]
pub(crate) struct ListParams {
    /// Only jobs in this state.
    #[param(value_type = Option<JobStateName>)]
    pub(crate) state: Option<String>,
    /// Page size, 1 to 500 (default 50).
    pub(crate) limit: Option<i64>,
    /// Jobs to skip (newest first).
    pub(crate) offset: Option<i64>,
}

/// List jobs, newest first.
#[utoipa::path(get, path = "/v1/jobs", tag = "jobs", params(ListParams),
    responses((status = 200, body = JobList), (status = 400, body = ApiError)), security(("bearer" = [])))]
pub(crate) async fn list(State(app): State<Arc<App>>, Query(p): Query<ListParams>) -> ApiResult<Json<JobList>> {
    if let Some(s) = &p.state
        && !JOB_STATES.contains(&s.as_str())
    {
        return Err(ApiError::new(
            StatusCode::BAD_REQUEST,
            format!("state: must be one of {}, got '{s}'", JOB_STATES.join(", ")),
        ));
    }
    let limit = p.limit.unwrap_or(50).clamp(1, 500);
    let offset = p.offset.unwrap_or(0).max(0);
    let state = p.state.clone();
    let (rows, total) = app.db(move |s| s.jobs(state.as_deref(), limit, offset)).await?;
    let ids: Vec<String> = rows.into_iter().map(|j| j.id).collect();
    let jobs = app.views.get_many(&app.store, &ids).await?.iter().map(|v| v.view.clone()).collect();
    Ok(Json(JobList { jobs, total, limit, offset }))
}

/// One job: state, frame counts, the frames' states as runs, progress, timings. Small
/// whatever the job's length (the frames are paged: `/v1/jobs/{id}/frames`), and cached
/// until the job changes. Carries an ETag: with `If-None-Match` an unchanged job answers
/// 304 with no body.
#[utoipa::path(get, path = "/v1/jobs/{id}", tag = "jobs",
    params(("id" = String, Path),
        ("If-None-Match" = Option<String>, Header, description = "the ETag of a view the client has: 304 while the job is unchanged")),
    responses((status = 200, body = JobView, headers(("ETag" = String, description = "the view's entity tag"))),
        (status = 304, description = "unchanged since the view with this ETag"),
        (status = 404, body = ApiError)),
    security(("bearer" = [])))]
pub(crate) async fn show(
    State(app): State<Arc<App>>,
    Path(id): Path<String>,
    headers: HeaderMap,
) -> ApiResult<Response> {
    let v = view(&app, &id).await?;
    if let Some(inm) = headers.get(header::IF_NONE_MATCH).and_then(|h| h.to_str().ok())
        && v.matches(inm)
    {
        let mut r = view_response(StatusCode::NOT_MODIFIED, &v);
        *r.body_mut() = Body::empty();
        r.headers_mut().remove(header::CONTENT_TYPE);
        return Ok(r);
    }
    Ok(view_response(StatusCode::OK, &v))
}

#[derive(Debug, Deserialize, IntoParams)]
#[into_params(parameter_in = Query)]
pub(crate) struct FramesParams {
    /// Only frames in this state (queued, running, done, failed, canceled).
    #[param(value_type = Option<FrameStateName>)]
    pub(crate) state: Option<String>,
    /// Only done frames whose checks all passed (`true`) or not (`false`).
    pub(crate) passed: Option<bool>,
    /// Page size, 1 to 1000 (default 100).
    pub(crate) limit: Option<i64>,
    /// Frames to skip, in frame order.
    pub(crate) offset: Option<i64>,
}

pub(crate) const FRAME_STATES: [&str; 5] = ["queued", "running", "done", "failed", "canceled"];

/// A page of one job's frames, in frame order: each frame's state, check results, stage
/// timings and file hashes.
#[utoipa::path(get, path = "/v1/jobs/{id}/frames", tag = "jobs", params(("id" = String, Path), FramesParams),
    responses((status = 200, body = FramePage), (status = 400, body = ApiError), (status = 404, body = ApiError)),
    security(("bearer" = [])))]
pub(crate) async fn frames(
    State(app): State<Arc<App>>,
    Path(id): Path<String>,
    Query(p): Query<FramesParams>,
) -> ApiResult<Json<FramePage>> {
    if app.store.job_version(&id).is_none() {
        return Err(ApiError::not_found(&id));
    }
    if let Some(s) = &p.state
        && !FRAME_STATES.contains(&s.as_str())
    {
        return Err(ApiError::new(
            StatusCode::BAD_REQUEST,
            format!("state: must be one of {}, got '{s}'", FRAME_STATES.join(", ")),
        ));
    }
    let limit = p.limit.unwrap_or(100).clamp(1, 1000);
    let offset = p.offset.unwrap_or(0).max(0);
    let store = app.store.clone();
    let (frames, total) =
        tokio::task::spawn_blocking(move || store.frames_page(&id, p.state.as_deref(), p.passed, limit, offset))
            .await
            .map_err(ApiError::internal)??;
    Ok(Json(FramePage { frames, total, limit, offset }))
}

/// Cancel a job: a queued one at once, a running one within two seconds (between tiles).
/// Finished frames stay downloadable.
#[utoipa::path(post, path = "/v1/jobs/{id}/cancel", tag = "jobs", params(("id" = String, Path)),
    responses((status = 202, body = JobView), (status = 404, body = ApiError), (status = 409, description = "already finished", body = ApiError)),
    security(("bearer" = [])))]
pub(crate) async fn cancel(State(app): State<Arc<App>>, Path(id): Path<String>) -> ApiResult<Response> {
    let key = id.clone();
    match app.db(move |s| s.request_cancel(&key)).await?.as_deref() {
        None => Err(ApiError::not_found(&id)),
        Some("queued") => Ok(view_response(StatusCode::ACCEPTED, &*view(&app, &id).await?)),
        Some("running") => {
            if !app.pool.cancel(&id) {
                // Running in the database, but no worker has it (its end could not be
                // recorded, e.g. on a full disk): nothing would stop it, so end it here.
                let key = id.clone();
                app.db(move |s| JobEnd::canceled().record(s, &key)).await?;
            }
            Ok(view_response(StatusCode::ACCEPTED, &*view(&app, &id).await?))
        }
        Some(state) => Err(ApiError::new(
            StatusCode::CONFLICT,
            format!("the job is {state}; only queued or running jobs can be canceled"),
        )),
    }
}

/// Run a failed or canceled job again: only its unfinished frames render.
#[utoipa::path(post, path = "/v1/jobs/{id}/retry", tag = "jobs", params(("id" = String, Path)),
    responses((status = 202, body = JobView), (status = 404, body = ApiError), (status = 409, description = "not failed or canceled", body = ApiError)),
    security(("bearer" = [])))]
pub(crate) async fn retry(State(app): State<Arc<App>>, Path(id): Path<String>) -> ApiResult<Response> {
    if app.stopping() {
        return Err(ApiError::new(StatusCode::SERVICE_UNAVAILABLE, "the server is shutting down"));
    }
    let key = id.clone();
    match app.db(move |s| s.retry(&key)).await?.as_deref() {
        None => Err(ApiError::not_found(&id)),
        Some("failed" | "canceled") => {
            app.pool.notify();
            Ok(view_response(StatusCode::ACCEPTED, &*view(&app, &id).await?))
        }
        Some(state) => Err(ApiError::new(
            StatusCode::CONFLICT,
            format!("the job is {state}; only failed or canceled jobs can be retried"),
        )),
    }
}

#[derive(Debug, Deserialize, ToSchema)]
pub(crate) struct PriorityBody {
    /// 0 to 100.
    #[schema(minimum = 0, maximum = 100)]
    pub(crate) priority: i64,
}

/// Change a job's priority (it counts when a worker next takes a job).
#[utoipa::path(post, path = "/v1/jobs/{id}/priority", tag = "jobs", params(("id" = String, Path)), request_body = PriorityBody,
    responses((status = 200, body = JobView), (status = 404, body = ApiError), (status = 422, body = ApiError)), security(("bearer" = [])))]
pub(crate) async fn priority(
    State(app): State<Arc<App>>,
    Path(id): Path<String>,
    Json(body): Json<PriorityBody>,
) -> ApiResult<Response> {
    if !(0..=100).contains(&body.priority) {
        return Err(ApiError::invalid(vec![jobs::Problem::field(
            "priority",
            format!("must be between 0 and 100, got {}", body.priority),
        )]));
    }
    let (key, priority) = (id.clone(), body.priority);
    if !app.db(move |s| s.set_priority(&key, priority)).await? {
        return Err(ApiError::not_found(&id));
    }
    Ok(view_response(StatusCode::OK, &*view(&app, &id).await?))
}

#[derive(Debug, Deserialize, IntoParams)]
#[into_params(parameter_in = Query)]
pub(crate) struct FrameParams {
    /// `exr` (default; every AOV and the validation masks the frame row lists as `masks`),
    /// `png` (the clean preview), `checks` (the preview with the failed checks drawn over
    /// it: the CLI's `<stem>.checks.png`), or a mask the row lists, `check.intersection` or
    /// `check.volume`, as a matte (grey PNG: 255 where the pixel's face is beyond the check's
    /// limit, 0 elsewhere).
    #[param(pattern = "^(exr|png|checks|check\\.intersection|check\\.volume)$")]
    pub(crate) format: Option<String>,
}

/// A file as the answer, streamed from disk (an EXR can be hundreds of MB).
async fn send_file(path: std::path::PathBuf, content_type: &'static str, name: &str) -> ApiResult<Response> {
    let file = tokio::fs::File::open(&path).await.map_err(ApiError::internal)?;
    let len = file.metadata().await.map_err(ApiError::internal)?.len();
    let mut r = Response::new(Body::from_stream(tokio_util::io::ReaderStream::new(file)));
    r.headers_mut().insert(header::CONTENT_LENGTH, header::HeaderValue::from(len));
    let h = r.headers_mut();
    h.insert(header::CONTENT_TYPE, header::HeaderValue::from_static(content_type));
    if let Ok(v) = header::HeaderValue::from_str(&format!("inline; filename=\"{name}\"")) {
        h.insert(header::CONTENT_DISPOSITION, v);
    }
    h.insert(header::CACHE_CONTROL, header::HeaderValue::from_static("private, max-age=31536000, immutable"));
    Ok(r)
}

/// Download a finished frame: the EXR, `?format=png` its preview, `?format=checks` its check
/// overlay, `?format=check.intersection|check.volume` a mask as a matte (404 naming the reason
/// when the frame has none).
#[utoipa::path(get, path = "/v1/jobs/{id}/frames/{frame}", tag = "jobs",
    params(("id" = String, Path), ("frame" = i64, Path), FrameParams),
    responses((status = 200, description = "the file", content(([u8] = "image/x-exr"), ([u8] = "image/png"))),
        (status = 400, description = "not a format", body = ApiError),
        (status = 404, description = "no such job or frame, or the frame has no such file (the reason says why)", body = ApiError),
        (status = 409, description = "not finished yet", body = ApiError)),
    security(("bearer" = [])))]
pub(crate) async fn frame(
    State(app): State<Arc<App>>,
    Path((id, frame)): Path<(String, String)>,
    Query(p): Query<FrameParams>,
) -> ApiResult<Response> {
    let Ok(frame) = frame.parse::<i64>() else {
        return Err(ApiError::new(StatusCode::BAD_REQUEST, format!("frame: must be a frame number, got '{frame}'")));
    };
    let job = job_or_404(&app, &id).await?;
    let key = id.clone();
    let Some(row) = app.db(move |s| s.frame(&key, frame)).await? else {
        return Err(ApiError::new(StatusCode::NOT_FOUND, format!("job '{id}' has no frame {frame}")));
    };
    if row.state != "done" {
        return Err(ApiError::new(StatusCode::CONFLICT, format!("frame {frame} is {}, not done", row.state)));
    }
    let asked = p.format.as_deref().unwrap_or("exr");
    let Some(format) = FrameFormat::parse(asked) else {
        return Err(ApiError::new(
            StatusCode::BAD_REQUEST,
            format!("format: must be exr, png, checks, check.intersection or check.volume, got '{asked}'"),
        ));
    };
    let name = format.file_name(&jobs::layout::FrameFiles::new(&job.name, frame));
    let Some(sha) = format.sha256(&row).filter(|s| app.blobs.contains(s)) else {
        return Err(ApiError::new(StatusCode::NOT_FOUND, missing_reason(format, &row, &job.spec)));
    };
    if let FrameFormat::Mask(channel) = format {
        return mask_response(&app, &job, &row, channel, sha, &name).await;
    }
    send_file(app.blobs.path_of(sha), format.content_type(), &name).await
}

/// A mask of the frame's EXR as a matte PNG (see `outputs::mask_matte`), made off the runtime.
async fn mask_response(
    app: &App,
    job: &JobRow,
    row: &FrameRow,
    channel: &'static str,
    exr_sha: &str,
    name: &str,
) -> ApiResult<Response> {
    if !row.masks.contains(&channel) {
        return Err(ApiError::new(StatusCode::NOT_FOUND, missing_mask_reason(channel, row)));
    }
    let limit = jobs::spec::parse_spec(&job.spec, "job")
        .map(|(spec, _)| spec.checks.max_local_volume_change.unwrap_or(0.1))
        .map_err(ApiError::internal)?;
    let exr = app.blobs.path_of(exr_sha);
    let png = tokio::task::spawn_blocking(move || mask_matte(&exr, channel, limit))
        .await
        .map_err(ApiError::internal)?
        .map_err(ApiError::internal)?;
    let mut r = Response::new(Body::from(png));
    let h = r.headers_mut();
    h.insert(header::CONTENT_TYPE, header::HeaderValue::from_static("image/png"));
    if let Ok(v) = header::HeaderValue::from_str(&format!("inline; filename=\"{name}\"")) {
        h.insert(header::CONTENT_DISPOSITION, v);
    }
    h.insert(header::CACHE_CONTROL, header::HeaderValue::from_static("private, max-age=31536000, immutable"));
    Ok(r)
}

/// The job's report (report.json), as `kinetrace render` writes it.
#[utoipa::path(get, path = "/v1/jobs/{id}/report", tag = "jobs", params(("id" = String, Path)),
    responses((status = 200, description = "report.json", body = String, content_type = "application/json"), (status = 404, body = ApiError)),
    security(("bearer" = [])))]
pub(crate) async fn report(State(app): State<Arc<App>>, Path(id): Path<String>) -> ApiResult<Response> {
    let job = job_or_404(&app, &id).await?;
    let path = job_dir(&app.config.data, &id).join("out").join(jobs::layout::report(&job.name, None));
    if !path.is_file() {
        return Err(ApiError::new(
            StatusCode::NOT_FOUND,
            format!("job '{id}' has no report yet (it is {})", job.state),
        ));
    }
    send_file(path, "application/json", "report.json").await
}

/// The service's health (no token needed).
#[derive(Debug, Serialize, ToSchema)]
pub(crate) struct Health {
    /// `ok`; `degraded` while it cannot take work (a nearly full disk: see `problems`);
    /// `stopping` after SIGTERM.
    pub(crate) status: &'static str,
    /// Why it is degraded.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub(crate) problems: Vec<String>,
    pub(crate) version: &'static str,
}

/// Liveness: 200 while the server runs, with `degraded` and the reason while it cannot take
/// work (no token needed).
#[utoipa::path(get, path = "/healthz", tag = "service", responses((status = 200, body = Health)))]
pub(crate) async fn healthz(State(app): State<Arc<App>>) -> Json<Health> {
    let problems: Vec<String> = app.disk.problem().into_iter().collect();
    let status = if app.stopping() {
        "stopping"
    } else if problems.is_empty() {
        "ok"
    } else {
        "degraded"
    };
    Json(Health { status, problems, version: env!("CARGO_PKG_VERSION") })
}

/// Prometheus metrics (OpenMetrics text).
#[utoipa::path(get, path = "/metrics", tag = "service", responses((status = 200, description = "metrics", body = String, content_type = "application/openmetrics-text")),
    security(("bearer" = [])))]
pub(crate) async fn metrics(State(app): State<Arc<App>>) -> ApiResult<Response> {
    let by_state = app.db(|s| s.count_by_state()).await?;
    for s in JOB_STATES {
        let n = by_state.get(s).copied().unwrap_or(0);
        app.metrics.jobs.get_or_create(&super::metrics::StateLabel { state: s.into() }).set(n);
    }
    app.metrics.queue_depth.set(by_state.get("queued").copied().unwrap_or(0));
    let mut r = Response::new(Body::from(app.metrics.encode()));
    r.headers_mut().insert(
        header::CONTENT_TYPE,
        header::HeaderValue::from_static("application/openmetrics-text; version=1.0.0; charset=utf-8"),
    );
    Ok(r)
}
