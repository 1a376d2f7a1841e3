//! The access token that guards every endpoint but `/healthz`, the page itself (`GET /` and
//! `/app.js`, static text with no data in it) and the session routes. A request proves it knows the token in one
//! of two ways:
//!
//! * `Authorization: Bearer <token>`, what programs send (`kinetrace submit`, the Python client);
//! * the session cookie the page's login form gets from `POST /v1/session` ([`super::session`]),
//!   which a browser sends with the page's own requests, its `EventSource` and its `<img>`s.
//!
//! The token is never taken from a URL (`?access_token=`): addresses end up in proxy logs,
//! browser history and shared links. The cookie holds a value derived from the token, not the
//! token itself, so a cookie read off a browser profile does not work as a bearer token.

use std::sync::Arc;

use axum::extract::{Request, State};
use axum::http::{HeaderMap, HeaderValue, Method, StatusCode, header};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use sha2::{Digest, Sha256};

use super::api_error::ApiError;

/// The name of the session cookie.
pub(crate) const SESSION_COOKIE: &str = "kinetrace_session";

/// Compares in time independent of where the strings differ, so the token cannot be
/// guessed byte by byte from response times. (Hand-written: four lines, no crate needed.)
pub(crate) fn same(a: &[u8], b: &[u8]) -> bool {
    a.len() == b.len() && a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

/// The session cookie's value for `token`: a sha256 of it under a fixed label, so the
/// cookie stays valid across restarts of a server with the same token and ends with it.
pub(crate) fn session_value(token: &str) -> String {
    let mut h = Sha256::new();
    h.update(b"kinetrace session v1\0");
    h.update(token.as_bytes());
    super::blobs::hex(&h.finalize())
}

/// The value of cookie `name` in the request's `Cookie` headers (RFC 6265 5.4: `a=1; b=2`).
/// Hand-written: a split on `;` and `=`, where a cookie crate would add a dependency for it.
pub(crate) fn cookie<'a>(headers: &'a HeaderMap, name: &str) -> Option<&'a str> {
    headers
        .get_all(header::COOKIE)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(';'))
        .find_map(|kv| kv.trim().strip_prefix(name)?.strip_prefix('='))
}

/// Whether the request carries the token: as a bearer header or as the session cookie.
pub(crate) fn authenticated(headers: &HeaderMap, token: &str) -> bool {
    bearer(headers).is_some_and(|g| same(g.as_bytes(), token.as_bytes()))
        || cookie(headers, SESSION_COOKIE).is_some_and(|c| same(c.as_bytes(), session_value(token).as_bytes()))
}

fn bearer(headers: &HeaderMap) -> Option<&str> {
    headers.get(header::AUTHORIZATION)?.to_str().ok()?.strip_prefix("Bearer ").map(str::trim)
}

/// What needs no token: liveness, the page (it holds no data; it asks for the token) and
/// the session routes that log in and out.
fn open_route(method: &Method, path: &str) -> bool {
    let page = path == "/" || path == "/app.js";
    path == "/healthz" || path == "/v1/session" || (page && (method == Method::GET || method == Method::HEAD))
}

pub(crate) async fn require_token(State(token): State<Arc<Option<String>>>, req: Request, next: Next) -> Response {
    let Some(token) = token.as_deref() else { return next.run(req).await };
    if open_route(req.method(), req.uri().path()) || authenticated(req.headers(), token) {
        return next.run(req).await;
    }
    let in_url = req.uri().query().is_some_and(|q| q.split('&').any(|kv| kv.starts_with("access_token=")));
    let why = if in_url {
        "the access token is not taken from URLs (they end up in logs and history): send \
         `Authorization: Bearer <token>`, or log in on the page"
    } else if bearer(req.headers()).is_some() || cookie(req.headers(), SESSION_COOKIE).is_some() {
        "the access token is wrong (or the session is from another token): log in again"
    } else {
        "this server needs an access token: send `Authorization: Bearer <token>`, or log in on the page"
    };
    let mut r = ApiError::new(StatusCode::UNAUTHORIZED, why).into_response();
    r.headers_mut().insert(header::WWW_AUTHENTICATE, HeaderValue::from_static("Bearer"));
    r
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tokens_compare_whole() {
        assert!(same(b"abc", b"abc"));
        assert!(!same(b"abc", b"abd"));
        assert!(!same(b"abc", b"abcd"));
    }

    #[test]
    fn a_bearer_header_or_the_session_cookie_proves_the_token() {
        let token = "0123456789abcdef-token";
        let mut h = HeaderMap::new();
        assert!(!authenticated(&h, token));
        h.insert(header::AUTHORIZATION, HeaderValue::from_str(&format!("Bearer {token}")).unwrap());
        assert!(authenticated(&h, token));
        let mut c = HeaderMap::new();
        c.insert(header::COOKIE, HeaderValue::from_str(&format!("a=1; {SESSION_COOKIE}={token}")).unwrap());
        assert!(!authenticated(&c, token), "the cookie holds the derived value, not the token");
        let v = session_value(token);
        c.insert(header::COOKIE, HeaderValue::from_str(&format!("a=1; {SESSION_COOKIE}={v}; b=2")).unwrap());
        assert_eq!(cookie(&c, SESSION_COOKIE), Some(v.as_str()));
        assert!(authenticated(&c, token));
        assert!(!authenticated(&c, "another-token-of-16+"));
        assert_ne!(session_value(token), token);
    }

    #[test]
    fn only_liveness_the_page_and_the_session_are_open() {
        assert!(open_route(&Method::GET, "/"));
        assert!(open_route(&Method::POST, "/v1/session"));
        assert!(open_route(&Method::GET, "/healthz"));
        assert!(open_route(&Method::GET, "/app.js"));
        assert!(!open_route(&Method::POST, "/"));
        assert!(!open_route(&Method::GET, "/v1/jobs"));
        assert!(!open_route(&Method::GET, "/openapi.json"));
    }
}
