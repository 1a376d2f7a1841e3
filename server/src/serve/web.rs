//! The built-in web page at `/`: static HTML and JavaScript compiled into the binary
//! (nothing fetched from elsewhere, no build step; `web/index.html`, and the script
//! `/app.js` joined from `web/checks.js`, `web/viewer.js` and `web/app.js`). It lists the jobs with their state and
//! live progress (from `/v1/events`), and for one job: its settings and warnings, the frame
//! states with a legend, the running frame's progress and an ETA, a chart of every check
//! over the frames (thresholds drawn, failing frames marked), the frames filtered (failed
//! only, by check) with their check results worst first, and a frame viewer (the preview or
//! the check overlay, arrow keys to step, play at the job's fps). With a token set, it asks
//! for it once and logs in (`POST /v1/session`: an `HttpOnly` cookie); the token never
//! appears in a URL.

use axum::http::header;
use axum::response::{IntoResponse, Response};

const INDEX: &str = include_str!("web/index.html");
/// The page's script: its three files joined in order, one request (see each file's head).
const SCRIPT: &str = concat!(include_str!("web/checks.js"), include_str!("web/viewer.js"), include_str!("web/app.js"));

/// What the page may load: its own script and styles, images from the service; no other
/// origin, no framing.
const CSP: &str = "default-src 'self'; script-src 'self'; style-src 'self' 'unsafe-inline'; img-src 'self' data:; \
                   connect-src 'self'; frame-ancestors 'none'; base-uri 'none'; form-action 'self'";

pub(crate) async fn index() -> Response {
    (
        [
            (header::CONTENT_TYPE, "text/html; charset=utf-8"),
            (header::CACHE_CONTROL, "no-cache"),
            (header::CONTENT_SECURITY_POLICY, CSP),
            (header::X_FRAME_OPTIONS, "DENY"),
        ],
        INDEX,
    )
        .into_response()
}

/// The script, with the checks' constants it needs written in from the crate that owns them.
pub(crate) async fn script() -> Response {
    static TEXT: std::sync::LazyLock<String> =
        std::sync::LazyLock::new(|| SCRIPT.replace("__SLAB_ALLOWANCE__", &jobs::SLAB_ALLOWANCE.to_string()));
    ([(header::CONTENT_TYPE, "text/javascript; charset=utf-8"), (header::CACHE_CONTROL, "no-cache")], TEXT.as_str())
        .into_response()
}

pub(crate) async fn openapi() -> Response {
    ([(header::CONTENT_TYPE, "application/json")], super::openapi::document()).into_response()
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_script_gets_the_slab_allowance() {
        let text = super::SCRIPT.replace("__SLAB_ALLOWANCE__", &jobs::SLAB_ALLOWANCE.to_string());
        assert_eq!(super::SCRIPT.matches("__SLAB_ALLOWANCE__").count(), 1);
        assert!(text.contains(&format!("Number(\"{}\")", jobs::SLAB_ALLOWANCE)), "the placeholder moved");
    }
}
