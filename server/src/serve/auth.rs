//! The bearer token that guards every endpoint but `/healthz`. Browsers cannot put a header
//! on an `EventSource` or an `<img>`, so a GET may carry the token as `?access_token=`
//! instead (RFC 6750 2.3); the web page does.

use std::sync::Arc;

use axum::extract::{Request, State};
use axum::http::{HeaderValue, StatusCode, header};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};

use super::api::ApiError;

/// Compares in time independent of where the strings differ, so the token cannot be
/// guessed byte by byte from response times. (Hand-written: four lines, no crate needed.)
fn same(a: &[u8], b: &[u8]) -> bool {
    a.len() == b.len() && a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

fn query_token(query: &str) -> Option<&str> {
    query.split('&').find_map(|kv| kv.strip_prefix("access_token="))
}

pub(crate) async fn require_token(State(token): State<Arc<Option<String>>>, req: Request, next: Next) -> Response {
    let Some(token) = token.as_deref() else { return next.run(req).await };
    if req.uri().path() == "/healthz" {
        return next.run(req).await;
    }
    let from_header = req
        .headers()
        .get(header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.strip_prefix("Bearer "))
        .map(str::trim);
    let from_query =
        (req.method() == axum::http::Method::GET).then(|| req.uri().query().and_then(query_token)).flatten();
    let given = from_header.or(from_query);
    match given {
        Some(g) if same(g.as_bytes(), token.as_bytes()) => next.run(req).await,
        _ => {
            let why = if given.is_some() {
                "the access token is wrong"
            } else {
                "this server needs an access token: send `Authorization: Bearer <token>`"
            };
            let mut r = ApiError::new(StatusCode::UNAUTHORIZED, why).into_response();
            r.headers_mut().insert(header::WWW_AUTHENTICATE, HeaderValue::from_static("Bearer"));
            r
        }
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn tokens_compare_whole() {
        assert!(super::same(b"abc", b"abc"));
        assert!(!super::same(b"abc", b"abd"));
        assert!(!super::same(b"abc", b"abcd"));
        assert_eq!(super::query_token("a=1&access_token=xyz"), Some("xyz"));
    }
}
