//! End to end: one error body. Every 4xx and 5xx, axum's own rejections included (a JSON
//! body where a form is expected, a form that does not parse, a bad `/priority` body, a path
//! or query that does not parse, a wrong method, an unknown route), answers the `ApiError`
//! JSON (`{"error": ...}`) with its status, and every response says `Referrer-Policy:
//! no-referrer`.

use crate::server_harness::*;

use serde_json::Value;

/// Status, content type, Referrer-Policy and JSON body of a request.
fn answer(server: &Server, method: &str, path: &str, body: Option<(&str, &[u8])>) -> (u16, String, String, Value) {
    let resp = respond(server.request(method, path), body.map(|(ct, b)| (ct, b.to_vec())));
    let status = resp.status();
    let ct = resp.header("content-type").unwrap_or("").to_string();
    let referrer = resp.header("referrer-policy").unwrap_or("").to_string();
    let text = resp.into_string().unwrap();
    let v = serde_json::from_str(&text).unwrap_or_else(|_| panic!("{method} {path}: {status}, not JSON: {text:?}"));
    (status, ct, referrer, v)
}

/// (method, path, body (content type, bytes), status, what the error sentence says).
type Case<'a> = (&'a str, String, Option<(&'a str, &'a [u8])>, u16, &'a str);

#[test]
fn every_error_is_an_api_error_body_axum_s_own_rejections_included() {
    let tmp = tempfile::tempdir().unwrap();
    let job = tiny_job(&tmp.path().join("job"), "1", 24, 18, 1);
    let server = Server::start(&tmp.path().join("data"), &[], Some(TOKEN));
    let (s, v) = server.submit(&tiny_parts(&job), &[]);
    assert_eq!(s, 201, "{v}");
    let id = v["id"].as_str().unwrap().to_string();

    let cases: Vec<Case> = vec![
        // A JSON POST where the job form is expected.
        (
            "POST",
            "/v1/jobs".into(),
            Some(("application/json", br#"{"job": 1}"#)),
            400,
            "the body must be multipart/form-data (a part `job` and one part per file the job uses), got Content-Type: application/json",
        ),
        // A form whose boundary is not in the body.
        ("POST", "/v1/jobs".into(), Some(("multipart/form-data; boundary=x", b"garbage")), 400, ""),
        // A bad /priority body: wrong type, not JSON, no JSON content type.
        (
            "POST",
            format!("/v1/jobs/{id}/priority"),
            Some(("application/json", br#"{"priority": "high"}"#)),
            422,
            "priority",
        ),
        ("POST", format!("/v1/jobs/{id}/priority"), Some(("application/json", b"{not json")), 400, ""),
        ("POST", format!("/v1/jobs/{id}/priority"), Some(("text/plain", b"50")), 415, "application/json"),
        // A path and a query that do not parse.
        ("GET", format!("/v1/jobs/{id}/frames/one"), None, 400, "frame"),
        ("GET", format!("/v1/jobs/{id}/frames?limit=many"), None, 400, "limit"),
        // A wrong method, an unknown route.
        ("DELETE", "/openapi.json".into(), None, 405, "DELETE is not allowed on /openapi.json"),
        ("GET", "/v1/no-such-route".into(), None, 404, "no route GET /v1/no-such-route"),
        ("PUT", "/v1/jobs".into(), Some(("application/json", b"{}")), 405, "PUT is not allowed on /v1/jobs"),
        ("GET", "/v1/jobs/no-such-job".into(), None, 404, "no job with id 'no-such-job'"),
    ];
    for (method, path, body, status, says) in cases {
        let (s, ct, referrer, v) = answer(&server, method, &path, body);
        assert_eq!(s, status, "{method} {path}: {v}");
        assert!(ct.starts_with("application/json"), "{method} {path}: {ct}");
        assert_eq!(referrer, "no-referrer", "{method} {path}");
        let error = v["error"].as_str().unwrap_or_else(|| panic!("{method} {path}: no error sentence: {v}"));
        assert!(!error.is_empty() && error.contains(says), "{method} {path}: {error:?} does not say {says:?}");
    }
    // A wrong method keeps its Allow header.
    let r = server.request("DELETE", "/openapi.json").call();
    let Err(ureq::Error::Status(405, r)) = r else { panic!("not a 405") };
    assert_eq!(r.header("allow"), Some("GET,HEAD"));
    // Successes carry the policy too, the page included.
    let r = server.request("GET", "/").call().unwrap();
    assert_eq!(r.header("referrer-policy"), Some("no-referrer"));
    assert!(r.header("content-security-policy").unwrap().contains("default-src 'self'"));
    let r = server.request("GET", "/healthz").call().unwrap();
    assert_eq!(r.header("referrer-policy"), Some("no-referrer"));
}
