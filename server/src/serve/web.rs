//! The built-in web page at `/`: static HTML and JavaScript compiled into the binary
//! (nothing fetched from elsewhere, no build step). It lists the jobs with their state and
//! live progress (from `/v1/events`) and shows one job's frame previews, with the check
//! overlays, its per-frame check results and the failed checks' reasons. With a token set,
//! open it as `/?access_token=TOKEN`; the page sends the token with its own requests.

use axum::http::header;
use axum::response::{IntoResponse, Response};

const INDEX: &str = include_str!("web/index.html");
const SCRIPT: &str = include_str!("web/app.js");

/// The page with its script inline: one request, so the `?access_token=` of the page's
/// address is all a browser needs (a separate script request would not carry it).
pub(crate) async fn index() -> Response {
    static PAGE: std::sync::LazyLock<String> = std::sync::LazyLock::new(|| {
        INDEX.replace("<script src=\"app.js\"></script>", &format!("<script>\n{SCRIPT}</script>"))
    });
    ([(header::CONTENT_TYPE, "text/html; charset=utf-8"), (header::CACHE_CONTROL, "no-cache")], PAGE.as_str())
        .into_response()
}

pub(crate) async fn openapi() -> Response {
    ([(header::CONTENT_TYPE, "application/json")], super::openapi::document()).into_response()
}
