//! What every response gets on its way out: one error body and one referrer policy.
//!
//! * Every 4xx and 5xx is an [`ApiError`] JSON body. The handlers answer that already; what
//!   axum and tower answer on their own (a multipart or JSON body that does not parse, a path
//!   or query that does not, a wrong method, a body over the limit) is plain text or empty,
//!   so [`finish`] rewrites such an answer into the same shape, keeping its status and
//!   headers (`Allow`, `Retry-After`, `WWW-Authenticate`) and its text as the `error`.
//!   A response-mapping layer (rather than a custom rejection on every extractor) also covers
//!   the layers added around the router and any extractor added later.
//! * `Referrer-Policy: no-referrer`: no address of the service leaves with a link.
//!
//! [`no_route`] is the router's fallback: an unknown route is a 404 saying so.

use axum::body::Body;
use axum::extract::Request;
use axum::http::{HeaderValue, Method, StatusCode, Uri, header};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};

use super::api_error::ApiError;

/// The most of a plain-text error body that is kept as the message.
const MAX_TEXT: usize = 16 * 1024;

/// The outermost layer: error bodies as [`ApiError`], and the referrer policy.
pub(crate) async fn finish(req: Request, next: Next) -> Response {
    let (method, path) = (req.method().clone(), req.uri().path().to_string());
    let mut r = next.run(req).await;
    let status = r.status();
    if (status.is_client_error() || status.is_server_error()) && !is_json(&r) {
        r = as_api_error(r, &method, &path).await;
    }
    r.headers_mut().insert(header::REFERRER_POLICY, HeaderValue::from_static("no-referrer"));
    r
}

fn is_json(r: &Response) -> bool {
    r.headers()
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|ct| ct.starts_with("application/json") || ct.starts_with("application/problem+json"))
}

/// The answer `r` as an [`ApiError`] of the same status and headers, its text the message.
async fn as_api_error(r: Response, method: &Method, path: &str) -> Response {
    let (parts, body) = r.into_parts();
    let text = match axum::body::to_bytes(body, MAX_TEXT).await {
        Ok(b) => String::from_utf8_lossy(&b).trim().to_string(),
        Err(_) => String::new(),
    };
    let message = if !text.is_empty() {
        text
    } else if parts.status == StatusCode::METHOD_NOT_ALLOWED {
        match parts.headers.get(header::ALLOW).and_then(|v| v.to_str().ok()).filter(|a| !a.is_empty()) {
            Some(allowed) => format!("{method} is not allowed on {path}; allowed: {allowed}"),
            None => format!("{method} is not allowed on {path}; its methods are listed in /openapi.json"),
        }
    } else {
        parts.status.canonical_reason().unwrap_or("error").to_string()
    };
    let mut out = ApiError::new(parts.status, message).into_response();
    for name in [header::ALLOW, header::RETRY_AFTER, header::WWW_AUTHENTICATE] {
        if let Some(v) = parts.headers.get(&name) {
            out.headers_mut().insert(name, v.clone());
        }
    }
    if *method == Method::HEAD {
        *out.body_mut() = Body::empty();
    }
    out
}

/// The router's fallback: no route at this path.
pub(crate) async fn no_route(method: Method, uri: Uri) -> ApiError {
    ApiError::new(
        StatusCode::NOT_FOUND,
        format!("no route {method} {}; the routes are listed in /openapi.json", uri.path()),
    )
}
