//! End to end: the built-in web page in headless Chromium (driven over WebDriver by
//! chromedriver). The page loads from the real service and asks for the token; the login
//! form sets the session cookie (the token never appears in the address, the page's storage
//! or a cookie the script can read); the page sees a submitted job reach `completed` through
//! its live events and shows its previews and checks worst first, a chart per check with a
//! point per frame (failing frames marked, thresholds drawn), the failed-only filter, and the
//! frame viewer (opened from a chart point, the overlay toggled, stepped with the arrow
//! keys). The screenshots are kept in the target folder (`serve_web.png`,
//! `serve_web_viewer.png`) for people to look at.
//!
//! Needs the Debian packages `chromium` and `chromium-driver` (`tests/run` installs them):
//! missing under CI the test fails, elsewhere it says SKIPPED and passes (`test_support::require_tool`).

use crate::server_harness;

use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::{Value, json};
use server_harness::*;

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
    try_webdriver(method, url, body).unwrap_or_else(|e| panic!("{e}"))
}

fn try_webdriver(method: &str, url: &str, body: Option<Value>) -> Result<Value, String> {
    let r = ureq::request(method, url).timeout(Duration::from_secs(60));
    let resp = match body {
        Some(b) => r.send_json(b),
        None => r.call(),
    };
    match resp {
        Ok(r) => Ok(r.into_json().unwrap()),
        Err(ureq::Error::Status(s, r)) => {
            Err(format!("WebDriver {method} {url}: {s} {}", r.into_string().unwrap_or_default()))
        }
        Err(e) => Err(format!("WebDriver {method} {url}: {e}")),
    }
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

struct Session {
    url: String,
}

impl Session {
    fn run(&self, script: &str) -> Value {
        webdriver("POST", &format!("{}/execute/sync", self.url), Some(json!({ "script": script, "args": [] })))["value"]
            .clone()
    }

    /// Polls `script` until `done` holds of its value; panics after `timeout` with `what`.
    fn wait(&self, script: &str, timeout: Duration, what: &str, done: impl Fn(&Value) -> bool) -> Value {
        let start = Instant::now();
        loop {
            let v = self.run(script);
            if done(&v) {
                return v;
            }
            assert!(start.elapsed() < timeout, "{what}: {v}");
            std::thread::sleep(Duration::from_millis(200));
        }
    }

    fn element(&self, css: &str) -> String {
        let v =
            webdriver("POST", &format!("{}/element", self.url), Some(json!({ "using": "css selector", "value": css })));
        v["value"].as_object().and_then(|o| o.values().next()).and_then(Value::as_str).expect("an element").to_string()
    }

    /// Clicks the element, finding it again when the page redrew it between the two calls
    /// (the page redraws a job as its frames finish).
    fn click(&self, css: &str) {
        for _ in 0..10 {
            let e = self.element(css);
            match try_webdriver("POST", &format!("{}/element/{e}/click", self.url), Some(json!({}))) {
                Ok(_) => return,
                Err(why) if why.contains("stale element") => std::thread::sleep(Duration::from_millis(50)),
                Err(why) => panic!("{why}"),
            }
        }
        panic!("{css} went stale ten times in a row");
    }

    fn type_into(&self, css: &str, text: &str) {
        let e = self.element(css);
        webdriver("POST", &format!("{}/element/{e}/value", self.url), Some(json!({ "text": text })));
    }

    /// Presses and releases one key (a WebDriver key code such as `\u{E014}`, the right arrow).
    fn key(&self, key: &str) {
        let actions = json!({ "actions": [{ "type": "key", "id": "keyboard", "actions": [
            { "type": "keyDown", "value": key }, { "type": "keyUp", "value": key }] }] });
        webdriver("POST", &format!("{}/actions", self.url), Some(actions));
    }

    fn screenshot(&self, name: &str) -> image::RgbImage {
        let shot = webdriver("GET", &format!("{}/screenshot", self.url), None)["value"].as_str().unwrap().to_string();
        let png = base64_decode(&shot);
        let path = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
        std::fs::write(&path, &png).unwrap();
        eprintln!("screenshot: {}", path.display());
        image::load_from_memory(&png).expect("the screenshot is a PNG").to_rgb8()
    }
}

#[test]
fn the_web_page_logs_in_follows_a_job_charts_its_checks_and_views_its_frames() {
    let what = "chromium and chromedriver (Debian: apt-get install chromium chromium-driver)";
    let Some(chromium) = test_support::require_tool(&["chromium"], "--version", what) else { return };
    let Some(chromedriver) = test_support::require_tool(&["chromedriver"], "--version", what) else { return };
    let tmp = tempfile::tempdir().unwrap();
    // A volume limit of 0 fails the walking frames, so the page has failures to show.
    let job = tiny_job(&tmp.path().join("job"), "1-3", 96, 72, 4);
    let mut doc: Value = serde_json::from_slice(&std::fs::read(&job).unwrap()).unwrap();
    doc["checks"]["max_volume_change"] = 0.0.into();
    std::fs::write(&job, serde_json::to_vec_pretty(&doc).unwrap()).unwrap();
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
                     "--window-size=1400,1100", format!("--user-data-dir={}", profile.display())]
        }}}})),
    );
    let sid = session["value"]["sessionId"].as_str().expect("a WebDriver session").to_string();
    let s = Session { url: format!("{}/session/{sid}", driver.url) };
    webdriver("POST", &format!("{}/url", s.url), Some(json!({ "url": format!("{}/#job={id}", server.url) })));
    assert_eq!(webdriver("GET", &format!("{}/title", s.url), None)["value"], "kinetrace jobs");

    // The page asks for the token; a wrong one is refused, the right one logs in.
    let login = "return { login: !document.getElementById('login').hidden, app: !document.getElementById('app').hidden,
                          error: document.getElementById('login-error').textContent };";
    s.wait(login, Duration::from_secs(30), "the login form never showed", |v| v["login"] == true);
    s.type_into("#token", "not-the-token-at-all");
    s.click("#login-form button");
    s.wait(login, Duration::from_secs(30), "a wrong token was not refused", |v| v["error"] != "");
    s.run("document.getElementById('token').value = ''; return null;");
    s.type_into("#token", TOKEN);
    s.click("#login-form button");
    s.wait(login, Duration::from_secs(30), "the right token did not log in", |v| {
        v["app"] == true && v["login"] == false
    });

    // What the page shows, read from its DOM.
    let probe = format!(
        r#"const row = document.querySelector('tr[data-job="{id}"] [data-state]');
           const imgs = [...document.querySelectorAll('#detail .frame img')];
           const points = (m) => document.querySelectorAll(`svg[data-chart="${{m}}"] circle.point`).length;
           return {{ state: row ? row.dataset.state : null,
                    detail: (document.querySelector('#detail h2 [data-state]') || {{}}).textContent || null,
                    loaded: imgs.filter(i => i.complete && i.naturalWidth > 0).length,
                    frames: document.querySelectorAll('#detail .frame').length,
                    checks: [...document.querySelectorAll('#detail .frame .checks li')].map(l => l.textContent),
                    charts: [...document.querySelectorAll('#detail svg[data-chart]')].map(c => c.dataset.chart),
                    frame_time_points: points('frame_time'), volume_points: points('volume'),
                    volume_failing: document.querySelectorAll('svg[data-chart="volume"] circle.point.fail').length,
                    volume_thresholds: document.querySelectorAll('svg[data-chart="volume"] line.threshold').length,
                    legend: (document.querySelector('#detail .legend') || {{}}).textContent || "",
                    settings: (document.querySelector('#detail .settings') || {{}}).textContent || "",
                    conn: document.getElementById('conn').textContent,
                    href: location.href, cookie: document.cookie, stored: localStorage.length + sessionStorage.length }};"#
    );
    let mut seen = Vec::new();
    let shown = loop {
        let v = s.run(&probe);
        if let Some(st) = v["state"].as_str()
            && seen.last().map(String::as_str) != Some(st)
        {
            seen.push(st.to_string());
        }
        if v["state"] == "completed" && v["loaded"] == 3 && v["frame_time_points"] == 3 {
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
    // Failed checks come first and read worst first: a subject and its value, not the whole message.
    let volume = checks.iter().find(|c| c.starts_with("volume")).expect("a volume check");
    assert!(volume.starts_with("volume: ") && volume.len() < 120, "{volume}");
    // A chart per check, a point per frame; failing frames marked, the thresholds drawn.
    let charts: Vec<&str> = shown["charts"].as_array().unwrap().iter().map(|c| c.as_str().unwrap()).collect();
    for c in ["volume", "local_volume", "cross_section", "intersection", "joint_limits", "frame_time"] {
        assert!(charts.contains(&c), "no {c} chart: {charts:?}");
    }
    assert_eq!(shown["volume_points"], 3);
    let failed = server.get_json(&format!("/v1/jobs/{id}"))["frames"]["checks_failed"].as_i64().unwrap();
    assert!(failed > 0);
    assert_eq!(shown["volume_failing"], failed);
    assert_eq!(shown["volume_thresholds"], 2, "1 - max and 1 + max");
    assert!(
        shown["legend"].as_str().unwrap().contains("queued")
            && shown["legend"].as_str().unwrap().contains("check failed")
    );
    assert!(shown["settings"].as_str().unwrap().contains("96 \u{d7} 72, 4 spp"), "{}", shown["settings"]);
    // The token is nowhere the page's script or address can show it.
    assert!(!shown["href"].as_str().unwrap().contains(TOKEN), "{}", shown["href"]);
    assert_eq!(shown["cookie"], "", "the session cookie is HttpOnly");
    assert_eq!(shown["stored"], 0, "nothing in localStorage or sessionStorage");

    let img = s.screenshot("serve_web.png");
    assert!(img.width() >= 1000, "{}x{}", img.width(), img.height());
    let colours: std::collections::HashSet<[u8; 3]> = img.pixels().map(|p| p.0).collect();
    assert!(colours.len() > 200, "the screenshot has only {} colours: no rendered previews?", colours.len());

    // Failed only: the filter keeps the frames with a failed check.
    s.click("#filter-failed");
    let count = s.wait(
        "return document.querySelectorAll('#detail .frame').length;",
        Duration::from_secs(10),
        "the filter did not apply",
        |v| v.as_i64() == Some(failed),
    );
    assert_eq!(count, failed);
    s.click("#filter-failed");
    s.wait(
        "return document.querySelectorAll('#detail .frame').length;",
        Duration::from_secs(10),
        "the filter did not clear",
        |v| v.as_i64() == Some(3),
    );

    // The viewer: a click on a chart point opens that frame, with its overlay when it has one.
    let first_failing = s.run(
        "const p = document.querySelector('svg[data-chart=\"volume\"] circle.point.fail'); \
         p.dispatchEvent(new MouseEvent('click', { bubbles: true })); return Number(p.dataset.frame);",
    );
    let viewer = "const i = document.getElementById('viewer-img');
                  return { open: !document.getElementById('viewer').hidden, frame: Number(i.dataset.frame),
                           format: i.dataset.format, loaded: i.complete && i.naturalWidth > 0,
                           label: document.getElementById('viewer-label').textContent };";
    let v = s.wait(viewer, Duration::from_secs(30), "the viewer did not open the frame", |v| {
        v["open"] == true && v["loaded"] == true && v["frame"] == first_failing
    });
    assert_eq!(v["format"], "checks", "a failing frame opens with its overlay: {v}");
    let outputs = s.run("return [...document.querySelectorAll('#viewer-info .outputs a')].map(a => a.dataset.format);");
    assert_eq!(outputs, json!(["exr", "png", "checks", "check.intersection", "check.volume"]), "the frame's files");
    s.screenshot("serve_web_viewer.png");
    // The overlay toggles off to the clean preview ("o"), and the arrow keys step.
    s.key("o");
    s.wait(viewer, Duration::from_secs(10), "the overlay did not toggle", |v| {
        v["format"] == "png" && v["loaded"] == true
    });
    let all_frames: Vec<i64> = server.frame_list(&id).iter().map(|f| f["frame"].as_i64().unwrap()).collect();
    s.key("\u{E014}");
    let next = s.wait(viewer, Duration::from_secs(10), "the right arrow did not step", |v| v["frame"] != first_failing);
    assert!(all_frames.contains(&next["frame"].as_i64().unwrap()), "{next}");
    s.key("\u{E012}");
    s.wait(viewer, Duration::from_secs(10), "the left arrow did not step back", |v| v["frame"] == first_failing);
    // Space plays at the job's fps (24) and pauses again.
    s.key(" ");
    let playing = "return { fps: document.getElementById('viewer-play').dataset.fps || null,
                            label: document.getElementById('viewer-play').textContent,
                            frame: Number(document.getElementById('viewer-img').dataset.frame) };";
    let p = s.wait(playing, Duration::from_secs(10), "space did not play", |v| v["label"] == "Pause");
    assert_eq!(p["fps"], "24", "{p}");
    let first = p["frame"].clone();
    s.wait(playing, Duration::from_secs(10), "playing did not move", |v| v["frame"] != first);
    s.key(" ");
    s.wait(playing, Duration::from_secs(10), "space did not pause", |v| v["label"] == "Play");
    s.key("\u{E00C}");
    s.wait(viewer, Duration::from_secs(10), "Escape did not close the viewer", |v| v["open"] == false);

    // A longer job: the page shows the running frame's progress and an ETA once a frame is
    // done, and its Cancel button (a POST with the session cookie) cancels it.
    let long = tiny_job(&tmp.path().join("long"), "1-40", 96, 72, 64);
    let (st, v) = server.submit(&tiny_parts(&long), &[]);
    assert_eq!(st, 201, "{v}");
    let long_id = v["id"].as_str().unwrap().to_string();
    let row = format!("tr[data-job=\"{long_id}\"]");
    s.wait(
        &format!("return !!document.querySelector('{row}');"),
        Duration::from_secs(30),
        "the new job is not listed",
        |v| v == true,
    );
    s.click(&row);
    let running = "const r = document.querySelector('#detail .run-progress');
                   const e = r && r.querySelector('[data-eta]');
                   return r ? { frames: r.dataset.running, eta: e.dataset.eta, text: r.textContent } : null;";
    // A snapshot with a frame running and an ETA (between one frame's end and the next one's
    // start, a refresh can show none running: short frames make that moment common).
    let r = s.wait(running, Duration::from_secs(120), "no running frame with an ETA", |v| {
        v["eta"].as_str().is_some_and(|e| e.parse::<f64>().is_ok_and(|e| e > 0.0))
            && v["frames"].as_str().is_some_and(|f| !f.is_empty())
    });
    let text = r["text"].as_str().unwrap();
    assert!(text.contains("rendering") && text.contains("ETA") && text.contains("frame(s) to go"), "{text}");
    // One script finds and clicks it: the detail is redrawn as frames finish, so an element
    // found in one WebDriver call may be gone by the next.
    let clicked = s.run(
        "const b = [...document.querySelectorAll('#detail button')].find(b => b.textContent === 'Cancel'); \
                         if (b) b.click(); return !!b;",
    );
    assert_eq!(clicked, true, "no Cancel button");
    server.wait_state(&long_id, "canceled", Duration::from_secs(60));
    s.wait(
        &format!("return (document.querySelector('{row} [data-state]') || {{}}).textContent || null;"),
        Duration::from_secs(30),
        "the page did not show the job canceled",
        |v| v == "canceled",
    );
    webdriver("DELETE", &s.url, None);
}
