//! The built-in web page at `/`: static HTML and JavaScript compiled into the binary
//! (nothing fetched from elsewhere, no build step). It lists the jobs with their state and
//! live progress (from `/v1/events`) and shows one job's frame previews, with the check
//! overlays, its per-frame check results and the failed checks' reasons. With a token set,
//! open it as `/?access_token=TOKEN`; the page sends the token with its own requests.

use axum::http::header;
use axum::response::{IntoResponse, Response};

const INDEX: &str = include_str!("web/index.html");
const SCRIPT: &str = include_str!("web/app.js");

pub async fn index() -> Response {
    ([(header::CONTENT_TYPE, "text/html; charset=utf-8"), (header::CACHE_CONTROL, "no-cache")], INDEX).into_response()
}

pub async fn script() -> Response {
    ([(header::CONTENT_TYPE, "text/javascript; charset=utf-8"), (header::CACHE_CONTROL, "no-cache")], SCRIPT)
        .into_response()
}

pub async fn openapi() -> Response {
    ([(header::CONTENT_TYPE, "application/json")], super::openapi::document()).into_response()
}
