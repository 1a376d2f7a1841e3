//! End to end: the page's login. `POST /v1/session` with the token sets an `HttpOnly;
//! SameSite=Strict; Path=/` cookie that opens every route a browser uses (the API, the event
//! stream, the frame images); the cookie is not the token, the token is never taken from a
//! URL, only JSON logs in (no cross-site form can), and `DELETE` logs out.

use crate::server_harness::*;

use std::time::Duration;

fn call(r: ureq::Request, body: Option<&str>) -> (u16, Option<String>, String) {
    let resp = respond(r, body.map(|b| ("application/json", b.as_bytes().to_vec())));
    let cookie = resp.header("set-cookie").map(String::from);
    (resp.status(), cookie, resp.into_string().unwrap_or_default())
}

#[test]
fn the_login_cookie_opens_the_page_s_routes_and_the_token_never_rides_in_a_url() {
    let tmp = tempfile::tempdir().unwrap();
    let job = tiny_job(&tmp.path().join("job"), "1", 24, 18, 1);
    let server = Server::start(&tmp.path().join("data"), &[], Some(TOKEN));
    let (s, v) = server.submit(&tiny_parts(&job), &[]);
    assert_eq!(s, 201, "{v}");
    let id = v["id"].as_str().unwrap().to_string();
    server.wait_state(&id, "completed", Duration::from_secs(120));
    let url = |p: &str| format!("{}{p}", server.url);

    let (s, _, body) = call(ureq::get(&url("/v1/session")), None);
    assert_eq!((s, body.as_str()), (200, r#"{"authenticated":false,"token_required":true}"#));

    let (s, cookie, body) = call(ureq::post(&url("/v1/session")), Some(r#"{"token": "not-the-token-at-all"}"#));
    assert_eq!(s, 401, "{body}");
    assert!(cookie.is_none());
    assert!(body.contains("the access token is wrong"), "{body}");
    // A form post (what another site's page could send) does not log in.
    let r = ureq::post(&url("/v1/session")).set("Content-Type", "application/x-www-form-urlencoded");
    let (s, cookie, _) = match r.send_string(&format!("token={TOKEN}")) {
        Ok(r) => (r.status(), r.header("set-cookie").map(String::from), ()),
        Err(ureq::Error::Status(s, r)) => (s, r.header("set-cookie").map(String::from), ()),
        Err(e) => panic!("{e}"),
    };
    assert_eq!((s, cookie), (415, None));

    let (s, cookie, body) = call(ureq::post(&url("/v1/session")), Some(&format!(r#"{{"token": "{TOKEN}"}}"#)));
    assert_eq!(s, 200, "{body}");
    let cookie = cookie.expect("a session cookie");
    for attr in ["HttpOnly", "SameSite=Strict", "Path=/"] {
        assert!(cookie.split("; ").any(|a| a == attr), "{cookie} lacks {attr}");
    }
    assert!(!cookie.contains("Secure"), "plain HTTP: {cookie}");
    let pair = cookie.split(';').next().unwrap().to_string();
    // Behind a TLS-terminating proxy the cookie is Secure too.
    let proxied = ureq::post(&url("/v1/session")).set("X-Forwarded-Proto", "https");
    let (_, secure, _) = call(proxied, Some(&format!(r#"{{"token": "{TOKEN}"}}"#)));
    assert!(secure.unwrap().ends_with("; Secure"));
    let value = pair.strip_prefix("kinetrace_session=").expect("named kinetrace_session");
    assert!(value.len() >= 32 && !value.contains(TOKEN), "the cookie is not the token: {value}");

    // With the cookie: the API, the image and download URLs, the event stream.
    let with = |p: &str| ureq::get(&url(p)).set("Cookie", &pair).timeout(Duration::from_secs(30));
    for p in ["/v1/jobs".to_string(), format!("/v1/jobs/{id}/frames/1?format=png"), format!("/v1/jobs/{id}/report")] {
        assert_eq!(call(with(&p), None).0, 200, "{p}");
    }
    let events = with(&format!("/v1/jobs/{id}/events")).call().unwrap();
    assert_eq!(events.header("content-type"), Some("text/event-stream"));
    let (s, _, body) = call(with("/v1/session"), None);
    assert_eq!((s, body.as_str()), (200, r#"{"authenticated":true,"token_required":true}"#));
    // A POST with the cookie works too (the page's cancel and retry buttons).
    let (s, _, _) = call(ureq::post(&url(&format!("/v1/jobs/{id}/retry"))).set("Cookie", &pair), Some("{}"));
    assert_eq!(s, 409, "a completed job cannot be retried, but the request got through");

    // The cookie's value is no bearer token, and the token is not taken from a URL.
    let (s, _, _) = call(ureq::get(&url("/v1/jobs")).set("Authorization", &format!("Bearer {value}")), None);
    assert_eq!(s, 401);
    let (s, _, body) = call(ureq::get(&url(&format!("/v1/jobs?access_token={TOKEN}"))), None);
    assert_eq!(s, 401);
    assert!(body.contains("not taken from URLs"), "{body}");
    let (s, _, _) = call(ureq::get(&url("/v1/events?access_token=x")).set("Cookie", "kinetrace_session=forged"), None);
    assert_eq!(s, 401);

    // Logging out clears the cookie.
    let (s, cookie, _) = call(ureq::delete(&url("/v1/session")).set("Cookie", &pair), None);
    assert_eq!(s, 204);
    let cookie = cookie.expect("a cleared cookie");
    assert!(cookie.starts_with("kinetrace_session=;") && cookie.contains("Max-Age=0"), "{cookie}");
}

#[test]
fn without_a_token_the_page_needs_no_login() {
    let tmp = tempfile::tempdir().unwrap();
    let server = Server::start(&tmp.path().join("data"), &[], None);
    let (s, _, body) = call(ureq::get(&format!("{}/v1/session", server.url)), None);
    assert_eq!((s, body.as_str()), (200, r#"{"authenticated":true,"token_required":false}"#));
    let (s, cookie, _) = call(ureq::post(&format!("{}/v1/session", server.url)), Some(r#"{"token": "anything"}"#));
    assert_eq!((s, cookie), (200, None));
}
