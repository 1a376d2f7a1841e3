//! The API's error answer, one shape for every 4xx and 5xx (`ApiError`, with each problem of a
//! refused submission as an `ApiProblem`), the schema-only types the OpenAPI document names,
//! and [`App::db`], the way handlers reach the store off the async threads.

use axum::Json;
use axum::http::{StatusCode, header};
use axum::response::{IntoResponse, Response};
use serde::Serialize;
use utoipa::ToSchema;

use super::App;
#[cfg(test)]
use super::store::JOB_STATES;
use super::store::StoreError;

/// An error answer: `{"error": "...", "errors": ["...", ...], "problems": [{...}, ...]}`.
/// A refused submission (422) lists every problem twice: in `errors` each worded as
/// `kinetrace render` words it, in `problems` with its parts apart (kind, file, line, field,
/// message) for programs.
#[derive(Debug, Serialize, ToSchema)]
pub(crate) struct ApiError {
    #[serde(skip)]
    pub(crate) status: StatusCode,
    /// One sentence for people.
    pub(crate) error: String,
    /// Every problem of a refused submission, as the CLI prints it.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub(crate) errors: Vec<String>,
    /// Every problem of a refused submission, in the order of `errors`, with its parts.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub(crate) problems: Vec<ApiProblem>,
}

/// One problem of a refused submission.
#[derive(Debug, Serialize, ToSchema)]
pub(crate) struct ApiProblem {
    /// What kind of problem: `io`, `syntax`, `shape` (wrong type, unknown or missing field),
    /// `invalid_value`, `not_found`, `unsupported`, `mismatch`.
    pub(crate) kind: &'static str,
    /// The file, as the job names it (`job` for the job document itself).
    pub(crate) file: Option<String>,
    /// 1-based line in `file`, for syntax errors.
    pub(crate) line: Option<usize>,
    /// The field's path, `render.lights[0].radius`; absent when the problem is not about one
    /// field.
    pub(crate) field: Option<String>,
    /// The same path as segments: object keys (strings) and array indices (integers).
    #[schema(value_type = Vec<PathSegment>)]
    pub(crate) path: Vec<jobs::Segment>,
    /// What is wrong, without the file and field.
    pub(crate) message: String,
}

/// One segment of a problem's field path, as sent: an object key or an array index. (The
/// schema of `jobs::Segment`'s serialisation; only the OpenAPI document uses it.)
#[derive(ToSchema)]
#[allow(dead_code)]
#[serde(untagged)]
pub(crate) enum PathSegment {
    /// An object member.
    Key(String),
    /// An array element, 0-based.
    Index(u64),
}

/// A job's state (for the OpenAPI document).
#[derive(ToSchema)]
#[allow(dead_code)]
#[serde(rename_all = "lowercase")]
pub(crate) enum JobStateName {
    Queued,
    Running,
    Completed,
    Failed,
    Canceled,
}

/// A frame's state (for the OpenAPI document).
#[derive(ToSchema)]
#[allow(dead_code)]
#[serde(rename_all = "lowercase")]
pub(crate) enum FrameStateName {
    Queued,
    Running,
    Done,
    Failed,
    Canceled,
}

/// The job states as the OpenAPI document lists them, in [`JOB_STATES`]'s order.
#[cfg(test)]
pub(crate) const JOB_STATE_NAMES: [&str; 5] = JOB_STATES;

impl From<&jobs::Problem> for ApiProblem {
    fn from(p: &jobs::Problem) -> Self {
        ApiProblem {
            kind: p.kind.as_str(),
            file: p.file.as_ref().map(|f| f.display().to_string()),
            line: p.line,
            field: (!p.field.is_empty()).then(|| p.field.to_string()),
            path: p.field.segments().to_vec(),
            message: p.message.clone(),
        }
    }
}

impl ApiError {
    pub(crate) fn new(status: StatusCode, error: impl Into<String>) -> ApiError {
        ApiError { status, error: error.into(), errors: Vec::new(), problems: Vec::new() }
    }

    /// 422: the submission is wrong; every problem is listed.
    pub(crate) fn invalid(problems: Vec<jobs::Problem>) -> ApiError {
        let errors: Vec<String> = problems.iter().map(ToString::to_string).collect();
        let error = match errors.len() {
            1 => format!("the job was refused: {}", errors[0]),
            n => format!("the job was refused: {n} problems"),
        };
        let problems = problems.iter().map(ApiProblem::from).collect();
        ApiError { status: StatusCode::UNPROCESSABLE_ENTITY, error, errors, problems }
    }

    /// 500, or 507 when the cause is a full disk. The message names paths relative to the
    /// data folder (where the server keeps its files is its own business).
    pub(crate) fn internal(e: impl std::fmt::Display) -> ApiError {
        let text = e.to_string();
        tracing::error!("internal error: {text}");
        let text = match DATA_FOLDER.get() {
            Some(d) => text.replace(&format!("{}/", d.display()), "").replace(&d.display().to_string(), "."),
            None => text,
        };
        if text.contains("No space left on device") || text.contains("database or disk is full") {
            return ApiError::new(
                StatusCode::INSUFFICIENT_STORAGE,
                format!("the server's disk is full; try again later ({text})"),
            );
        }
        ApiError::new(StatusCode::INTERNAL_SERVER_ERROR, format!("internal error: {text}"))
    }

    pub(crate) fn not_found(id: &str) -> ApiError {
        ApiError::new(StatusCode::NOT_FOUND, format!("no job with id '{id}'"))
    }

    /// 404 for a job named in the path (the path's id is in the request).
    pub(crate) fn not_found_job() -> ApiError {
        ApiError::new(StatusCode::NOT_FOUND, "no job with this id")
    }

    /// A 503 or 507 with `Retry-After`.
    pub(crate) fn retry_later(status: StatusCode, error: String, seconds: u32) -> Response {
        let mut r = ApiError::new(status, error).into_response();
        r.headers_mut().insert(header::RETRY_AFTER, header::HeaderValue::from(seconds));
        r
    }
}

impl From<StoreError> for ApiError {
    fn from(e: StoreError) -> Self {
        ApiError::internal(e)
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        (self.status, Json(&self)).into_response()
    }
}

pub(crate) type ApiResult<T> = Result<T, ApiError>;

/// The data folder, for [`ApiError::internal`] to strip from messages.
pub(crate) static DATA_FOLDER: std::sync::OnceLock<std::path::PathBuf> = std::sync::OnceLock::new();

impl App {
    /// Runs a store call on the blocking pool: SQLite waits for the disk (fsync) and for the
    /// writer's lock, which must not hold up the async threads.
    pub(crate) async fn db<T: Send + 'static>(
        &self,
        f: impl FnOnce(&super::store::Store) -> super::store::Result<T> + Send + 'static,
    ) -> ApiResult<T> {
        let store = self.store.clone();
        tokio::task::spawn_blocking(move || f(&store)).await.map_err(ApiError::internal)?.map_err(ApiError::from)
    }
}
