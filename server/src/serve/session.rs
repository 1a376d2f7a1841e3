//! `/v1/session`: the page's login. `POST` with `{"token": "..."}` checks the token and sets
//! the session cookie (`HttpOnly`: the page's script never holds it; `SameSite=Strict`: no
//! other site's page can send it, so a cross-site form cannot act as the user; `Path=/`),
//! `GET` says whether the request is logged in, `DELETE` logs out. Only JSON is taken, so a
//! plain HTML form on another site cannot log a browser in with someone else's token.

use std::sync::Arc;

use axum::Json;
use axum::extract::State;
use axum::http::{HeaderMap, HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

use super::App;
use super::api_error::ApiError;
use super::auth::{SESSION_COOKIE, authenticated, same, session_value};

/// The login form's body.
#[derive(Debug, Deserialize, ToSchema)]
pub(crate) struct LoginBody {
    /// The server's access token.
    pub(crate) token: String,
}

/// Whether a request is logged in.
#[derive(Debug, Serialize, ToSchema)]
pub(crate) struct SessionState {
    /// The request may use every route.
    pub(crate) authenticated: bool,
    /// The server has an access token (without one, every request is authenticated).
    pub(crate) token_required: bool,
}

/// The cookie, `Secure` too when the request came through a TLS-terminating proxy
/// (`X-Forwarded-Proto: https`; trusting it only narrows where the browser sends the cookie).
fn cookie_header(value: &str, max_age: Option<u32>, headers: &HeaderMap) -> HeaderValue {
    let age = max_age.map_or(String::new(), |s| format!("; Max-Age={s}"));
    let tls = headers.get("x-forwarded-proto").and_then(|v| v.to_str().ok()) == Some("https");
    let secure = if tls { "; Secure" } else { "" };
    HeaderValue::from_str(&format!("{SESSION_COOKIE}={value}; HttpOnly; SameSite=Strict; Path=/{age}{secure}"))
        .expect("a hex value and fixed attributes are a valid header")
}

/// Log in: checks the token and sets the session cookie.
#[utoipa::path(post, path = "/v1/session", tag = "service", request_body = LoginBody,
    responses((status = 200, description = "logged in; the session cookie is set", body = SessionState,
            headers(("Set-Cookie" = String, description = "kinetrace_session=...; HttpOnly; SameSite=Strict; Path=/"))),
        (status = 401, description = "the token is wrong", body = ApiError)))]
pub(crate) async fn login(
    State(app): State<Arc<App>>,
    headers: HeaderMap,
    Json(body): Json<LoginBody>,
) -> Result<Response, ApiError> {
    let Some(token) = app.config.token.as_deref() else {
        return Ok(Json(SessionState { authenticated: true, token_required: false }).into_response());
    };
    if !same(body.token.trim().as_bytes(), token.as_bytes()) {
        return Err(ApiError::new(StatusCode::UNAUTHORIZED, "the access token is wrong"));
    }
    let mut r = Json(SessionState { authenticated: true, token_required: true }).into_response();
    r.headers_mut().insert(header::SET_COOKIE, cookie_header(&session_value(token), None, &headers));
    Ok(r)
}

/// Whether this request is logged in (needs no token).
#[utoipa::path(get, path = "/v1/session", tag = "service", responses((status = 200, body = SessionState)))]
pub(crate) async fn state(State(app): State<Arc<App>>, headers: HeaderMap) -> Json<SessionState> {
    Json(match app.config.token.as_deref() {
        None => SessionState { authenticated: true, token_required: false },
        Some(t) => SessionState { authenticated: authenticated(&headers, t), token_required: true },
    })
}

/// Log out: the session cookie is removed.
#[utoipa::path(delete, path = "/v1/session", tag = "service",
    responses((status = 204, description = "logged out; the cookie is cleared")))]
pub(crate) async fn logout(headers: HeaderMap) -> Response {
    let mut r = StatusCode::NO_CONTENT.into_response();
    r.headers_mut().insert(header::SET_COOKIE, cookie_header("", Some(0), &headers));
    r
}
