//! End to end: the built-in web page in headless Chromium (driven over WebDriver by
//! chromedriver). The page loads from the real service, sees a submitted job reach
//! `completed` through its live events, and shows the job's frame previews and checks; the
//! screenshot is kept in the target folder (`serve_web.png`) for people to look at.
//!
//! Needs the Debian packages `chromium` and `chromium-driver` (`.ci/run` installs them):
//! missing under CI the test fails, elsewhere it says SKIPPED and passes.

use crate::server_harness;

use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::{Value, json};
use server_harness::*;

fn which(name: &str) -> Option<std::path::PathBuf> {
    std::env::var_os("PATH")?.to_str()?.split(':').map(|d| std::path::Path::new(d).join(name)).find(|p| p.is_file())
}

struct Driver {
    child: Child,
    url: String,
}

impl Drop for Driver {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn webdriver(method: &str, url: &str, body: Option<Value>) -> Value {
    let r = ureq::request(method, url).timeout(Duration::from_secs(60));
    let resp = match body {
        Some(b) => r.send_json(b),
        None => r.call(),
    };
    let resp = match resp {
        Ok(r) => r,
        Err(ureq::Error::Status(s, r)) => {
            panic!("WebDriver {method} {url}: {s} {}", r.into_string().unwrap_or_default())
        }
        Err(e) => panic!("WebDriver {method} {url}: {e}"),
    };
    resp.into_json().unwrap()
}

/// Standard base64 (RFC 4648), for the WebDriver screenshot.
fn base64_decode(s: &str) -> Vec<u8> {
    let val = |c: u8| match c {
        b'A'..=b'Z' => c - b'A',
        b'a'..=b'z' => c - b'a' + 26,
        b'0'..=b'9' => c - b'0' + 52,
        b'+' => 62,
        b'/' => 63,
        _ => panic!("not base64: {c}"),
    };
    let bytes: Vec<u8> = s.bytes().filter(|c| !c.is_ascii_whitespace() && *c != b'=').map(val).collect();
    let mut out = Vec::with_capacity(bytes.len() * 3 / 4);
    for chunk in bytes.chunks(4) {
        let n = chunk.iter().enumerate().fold(0u32, |acc, (i, &v)| acc | (v as u32) << (18 - 6 * i));
        out.extend_from_slice(&n.to_be_bytes()[1..chunk.len()]);
    }
    out
}

#[test]
fn the_web_page_follows_a_job_to_completed_and_shows_its_previews() {
    let (Some(chromium), Some(chromedriver)) = (which("chromium"), which("chromedriver")) else {
        let msg = "chromium and chromedriver are not installed (apt-get install chromium chromium-driver)";
        if std::env::var_os("CI").is_some() {
            panic!("{msg}");
        }
        eprintln!("SKIPPED: {msg}");
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    let job = tiny_job(&tmp.path().join("job"), "1-3", 96, 72, 4);
    let server = Server::start(&tmp.path().join("data"), &[], Some(TOKEN));
    let (s, v) = server.submit(&tiny_parts(&job), &[]);
    assert_eq!(s, 201, "{v}");
    let id = v["id"].as_str().unwrap().to_string();

    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let child = Command::new(&chromedriver)
        .arg(format!("--port={port}"))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("chromedriver starts");
    let driver = Driver { child, url: format!("http://127.0.0.1:{port}") };
    let start = Instant::now();
    while ureq::get(&format!("{}/status", driver.url)).call().is_err() {
        assert!(start.elapsed() < Duration::from_secs(30), "chromedriver did not start");
        std::thread::sleep(Duration::from_millis(100));
    }
    let profile = tmp.path().join("profile");
    let session = webdriver(
        "POST",
        &format!("{}/session", driver.url),
        Some(json!({ "capabilities": { "alwaysMatch": { "goog:chromeOptions": {
            "binary": chromium.to_str().unwrap(),
            "args": ["--headless", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                     "--window-size=1280,1000", format!("--user-data-dir={}", profile.display())]
        }}}})),
    );
    let sid = session["value"]["sessionId"].as_str().expect("a WebDriver session").to_string();
    let s = format!("{}/session/{sid}", driver.url);
    webdriver(
        "POST",
        &format!("{s}/url"),
        Some(json!({ "url": format!("{}/?access_token={TOKEN}#job={id}", server.url) })),
    );
    assert_eq!(webdriver("GET", &format!("{s}/title"), None)["value"], "kinetrace jobs");

    // What the page shows, read from its DOM.
    let probe = format!(
        r#"const row = document.querySelector('tr[data-job="{id}"] [data-state]');
           const imgs = [...document.querySelectorAll('#detail img')];
           return {{ state: row ? row.dataset.state : null,
                    detail: (document.querySelector('#detail [data-state]') || {{}}).textContent || null,
                    loaded: imgs.filter(i => i.complete && i.naturalWidth > 0).length,
                    frames: document.querySelectorAll('#detail .frame').length,
                    checks: [...document.querySelectorAll('#detail .checks li')].map(l => l.textContent),
                    conn: document.getElementById('conn').textContent }};"#
    );
    let mut seen = Vec::new();
    let shown = loop {
        let v = webdriver("POST", &format!("{s}/execute/sync"), Some(json!({ "script": probe, "args": [] })))["value"]
            .clone();
        if let Some(st) = v["state"].as_str()
            && seen.last().map(String::as_str) != Some(st)
        {
            seen.push(st.to_string());
        }
        if v["state"] == "completed" && v["loaded"] == 3 {
            break v;
        }
        assert!(start.elapsed() < Duration::from_secs(240), "the page never showed the job completed: {v}");
        std::thread::sleep(Duration::from_millis(200));
    };
    eprintln!("states the page showed: {seen:?}; page: {shown}");
    assert_eq!(shown["detail"], "completed");
    assert_eq!(shown["frames"], 3);
    assert_eq!(shown["conn"], "live", "the page follows the events");
    let checks: Vec<&str> = shown["checks"].as_array().unwrap().iter().map(|c| c.as_str().unwrap()).collect();
    assert!(checks.iter().any(|c| c.starts_with("joint_limits")), "{checks:?}");

    let shot = webdriver("GET", &format!("{s}/screenshot"), None)["value"].as_str().unwrap().to_string();
    let png = base64_decode(&shot);
    let path = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("serve_web.png");
    std::fs::write(&path, &png).unwrap();
    eprintln!("screenshot: {}", path.display());
    let img = image::load_from_memory(&png).expect("the screenshot is a PNG").to_rgb8();
    assert!(img.width() >= 1000, "{}x{}", img.width(), img.height());
    let colours: std::collections::HashSet<[u8; 3]> = img.pixels().map(|p| p.0).collect();
    assert!(colours.len() > 200, "the screenshot has only {} colours: no rendered previews?", colours.len());
    webdriver("DELETE", &s, None);
}
