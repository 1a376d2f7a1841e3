//! Which hosts and origins may talk to the service.
//!
//! * **Host**: every request must name, in its `Host` header (or HTTP/2 authority), a host the
//!   server answers to: the loopback names by default (`localhost`, `127.0.0.1`, `[::1]`), the
//!   address it listens on when that is a specific one, and each `--allowed-host`. This is what
//!   defeats DNS rebinding: a page on `evil.example` whose name is made to resolve to
//!   127.0.0.1 still sends `Host: evil.example`.
//! * **Origin**: a request that changes something (any method but GET, HEAD, OPTIONS) coming
//!   from a browser carries `Origin`; it must be one of the same hosts, and a browser's
//!   `Sec-Fetch-Site: cross-site` is refused outright. So a web page the user visits cannot
//!   submit, cancel or delete jobs, even on a loopback server without a token (a
//!   cross-site form POST is a "simple request": no CORS preflight stops it).
//!
//! Refusals are `403` with the API's error body, naming the header and the flag that allows it.

use std::net::{IpAddr, SocketAddr};
use std::sync::Arc;

use axum::extract::{Request, State};
use axum::http::{Method, StatusCode, header};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};

use super::api_error::ApiError;

/// The hosts the server answers to, lower case, without ports.
#[derive(Debug, Clone)]
pub(crate) struct AllowedHosts {
    names: Vec<String>,
    /// `--allowed-host '*'`: any host (behind a proxy that checks it).
    any: bool,
}

impl AllowedHosts {
    /// The loopback names, `addr`'s IP when it is a specific address, and `extra`.
    pub(crate) fn new(addr: SocketAddr, extra: &[String]) -> AllowedHosts {
        let mut names: Vec<String> = ["localhost", "127.0.0.1", "[::1]"].map(String::from).to_vec();
        let ip = addr.ip();
        if !ip.is_unspecified() && !ip.is_loopback() {
            names.push(host_of_ip(ip));
        }
        let mut any = false;
        for e in extra {
            let e = e.trim().to_ascii_lowercase();
            if e == "*" {
                any = true;
            } else if !e.is_empty() {
                names.push(strip_port(&e).to_string());
            }
        }
        AllowedHosts { names, any }
    }

    /// Whether `host` (a `Host` header's value, port and all) is one of ours. Any 127.x.y.z
    /// is loopback.
    pub(crate) fn allows(&self, host: &str) -> bool {
        if self.any {
            return true;
        }
        let h = strip_port(host.trim()).to_ascii_lowercase();
        if let Ok(ip) = h.trim_start_matches('[').trim_end_matches(']').parse::<IpAddr>()
            && ip.is_loopback()
        {
            return true;
        }
        self.names.contains(&h)
    }
}

fn host_of_ip(ip: IpAddr) -> String {
    match ip {
        IpAddr::V4(v4) => v4.to_string(),
        IpAddr::V6(v6) => format!("[{v6}]"),
    }
}

/// `host:port` -> `host`; `[v6]:port` -> `[v6]`; a bare IPv6 address stays whole.
fn strip_port(host: &str) -> &str {
    if let Some(end) = host.find(']') {
        return &host[..=end];
    }
    match host.rsplit_once(':') {
        Some((h, port)) if !h.contains(':') && port.bytes().all(|b| b.is_ascii_digit()) => h,
        _ => host,
    }
}

/// The host of an `Origin` header (`https://host:port` -> `host:port`), `None` for `null` or
/// something that is no origin.
fn origin_host(origin: &str) -> Option<&str> {
    let rest = origin.split_once("://")?.1;
    Some(rest.split('/').next().unwrap_or(rest)).filter(|h| !h.is_empty())
}

fn forbidden(message: String) -> Response {
    ApiError::new(StatusCode::FORBIDDEN, message).into_response()
}

/// The middleware: checks `Host` on every request, `Origin` and `Sec-Fetch-Site` on requests
/// that change something.
pub(crate) async fn check_host_and_origin(
    State(allowed): State<Arc<AllowedHosts>>,
    req: Request,
    next: Next,
) -> Response {
    let host = req
        .headers()
        .get(header::HOST)
        .and_then(|h| h.to_str().ok())
        .or_else(|| req.uri().authority().map(|a| a.as_str()));
    match host {
        Some(h) if allowed.allows(h) => {}
        Some(h) => {
            return forbidden(format!(
                "Host '{h}' is not a name this server answers to; start it with --allowed-host {} to allow it",
                strip_port(h)
            ));
        }
        None => return forbidden("the request has no Host header".into()),
    }
    let safe = matches!(*req.method(), Method::GET | Method::HEAD | Method::OPTIONS);
    if !safe {
        if req.headers().get("sec-fetch-site").and_then(|v| v.to_str().ok()) == Some("cross-site") {
            return forbidden(
                "a cross-site request from a web page cannot change jobs (Sec-Fetch-Site: cross-site)".into(),
            );
        }
        if let Some(origin) = req.headers().get(header::ORIGIN).and_then(|o| o.to_str().ok()) {
            match origin_host(origin) {
                Some(h) if allowed.allows(h) => {}
                _ => {
                    return forbidden(format!(
                        "Origin '{origin}' may not change jobs here; only pages served by this server's own hosts may \
                         (--allowed-host adds one)"
                    ));
                }
            }
        }
    }
    next.run(req).await
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn loopback_names_and_configured_hosts_are_allowed_and_others_not() {
        let a = AllowedHosts::new("127.0.0.1:8080".parse().unwrap(), &["render.studio.lan".into()]);
        for ok in ["localhost:8080", "127.0.0.1", "127.0.0.2:9", "[::1]:8080", "LOCALHOST", "render.studio.lan:8080"] {
            assert!(a.allows(ok), "{ok}");
        }
        for bad in ["evil.example", "evil.example:8080", "localhost.evil.example", "10.0.0.5:8080", ""] {
            assert!(!a.allows(bad), "{bad}");
        }
        let public = AllowedHosts::new("10.0.0.5:8080".parse().unwrap(), &[]);
        assert!(public.allows("10.0.0.5:8080"), "the address it listens on");
        assert!(AllowedHosts::new("0.0.0.0:1".parse().unwrap(), &["*".into()]).allows("anything"));
    }

    #[test]
    fn origins_and_ports_are_parsed() {
        assert_eq!(origin_host("http://localhost:8080"), Some("localhost:8080"));
        assert_eq!(origin_host("https://evil.example"), Some("evil.example"));
        assert_eq!(origin_host("null"), None);
        assert_eq!(strip_port("[::1]:80"), "[::1]");
        assert_eq!(strip_port("::1"), "::1");
        assert_eq!(strip_port("a.b:80"), "a.b");
    }
}
