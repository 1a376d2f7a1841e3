//! Helpers of the service's end-to-end tests: start the real `kinetrace serve` on a loopback
//! port with a temporary data folder, talk to it over HTTP, and write small jobs.
#![allow(dead_code)]

use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

pub(crate) const TOKEN: &str = "test-token-0123456789abcdef";

pub(crate) struct Server {
    child: Option<Child>,
    pub(crate) url: String,
    pub(crate) data: PathBuf,
    pub(crate) token: Option<String>,
}

/// A running `kinetrace serve`; killed when dropped.
impl Server {
    pub(crate) fn start(data: &Path, args: &[&str], token: Option<&str>) -> Server {
        let mut c = Command::new(env!("CARGO_BIN_EXE_kinetrace"));
        c.args(["serve", "--addr", "127.0.0.1:0", "--data", data.to_str().unwrap(), "--threads", "2"])
            .args(args)
            .env("KINETRACE_LOG", "warn")
            .env_remove("KINETRACE_TOKEN")
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit());
        if let Some(t) = token {
            c.env("KINETRACE_TOKEN", t);
        }
        let mut child = c.spawn().expect("kinetrace serve starts");
        let stdout = child.stdout.take().unwrap();
        let mut line = String::new();
        BufReader::new(stdout).read_line(&mut line).unwrap();
        let url = line
            .trim()
            .strip_prefix("kinetrace: listening on ")
            .unwrap_or_else(|| panic!("unexpected first line from kinetrace serve: {line:?}"))
            .to_string();
        Server { child: Some(child), url, data: data.to_path_buf(), token: token.map(String::from) }
    }

    pub(crate) fn pid(&self) -> u32 {
        self.child.as_ref().unwrap().id()
    }

    /// `kill -9`: no chance to clean anything up.
    pub(crate) fn kill9(&mut self) {
        if let Some(mut c) = self.child.take() {
            c.kill().unwrap();
            c.wait().unwrap();
        }
    }

    /// SIGTERM, then waits (at most `timeout`) for the exit status.
    pub(crate) fn terminate(&mut self, timeout: Duration) -> std::process::ExitStatus {
        let mut c = self.child.take().unwrap();
        let ok = Command::new("kill").args(["-TERM", &c.id().to_string()]).status().unwrap();
        assert!(ok.success());
        let start = Instant::now();
        loop {
            if let Some(s) = c.try_wait().unwrap() {
                return s;
            }
            if start.elapsed() > timeout {
                c.kill().unwrap();
                panic!("kinetrace serve did not exit within {timeout:?} of SIGTERM");
            }
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    pub(crate) fn request(&self, method: &str, path: &str) -> ureq::Request {
        let r = ureq::request(method, &format!("{}{path}", self.url)).timeout(Duration::from_secs(60));
        match &self.token {
            Some(t) => r.set("Authorization", &format!("Bearer {t}")),
            None => r,
        }
    }

    /// Status and body of a request (4xx and 5xx are answers, not errors).
    pub(crate) fn send(&self, r: ureq::Request, body: Option<(&str, &[u8])>) -> (u16, Vec<u8>) {
        let resp = respond(r, body.map(|(ct, b)| (ct, b.to_vec())));
        let status = resp.status();
        let mut bytes = Vec::new();
        resp.into_reader().read_to_end(&mut bytes).unwrap();
        (status, bytes)
    }

    pub(crate) fn get(&self, path: &str) -> (u16, Vec<u8>) {
        self.send(self.request("GET", path), None)
    }

    pub(crate) fn get_json(&self, path: &str) -> Value {
        let (status, body) = self.get(path);
        assert_eq!(status, 200, "GET {path}: {}", String::from_utf8_lossy(&body));
        serde_json::from_slice(&body).unwrap()
    }

    pub(crate) fn post(&self, path: &str) -> (u16, Value) {
        let (s, b) = self.send(self.request("POST", path), Some(("application/json", b"{}")));
        (s, serde_json::from_slice(&b).unwrap_or(Value::Null))
    }

    /// Posts a multipart form of (part name, bytes).
    pub(crate) fn submit(&self, parts: &[(&str, Vec<u8>)], headers: &[(&str, &str)]) -> (u16, Value) {
        let (ct, body) = multipart(parts);
        let mut r = self.request("POST", "/v1/jobs");
        for (k, v) in headers {
            r = r.set(k, v);
        }
        let (s, b) = self.send(r, Some((&ct, &body)));
        (s, serde_json::from_slice(&b).unwrap_or_else(|_| Value::String(String::from_utf8_lossy(&b).into())))
    }

    /// Polls the job until `done(job)` holds; panics after `timeout`.
    pub(crate) fn wait_for(&self, id: &str, timeout: Duration, what: &str, done: impl Fn(&Value) -> bool) -> Value {
        let start = Instant::now();
        loop {
            let j = self.get_json(&format!("/v1/jobs/{id}"));
            if done(&j) {
                return j;
            }
            assert!(start.elapsed() < timeout, "job {id} not {what} after {timeout:?}: {j}");
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// Every frame of a job, read page by page from `/v1/jobs/{id}/frames` (pages of 3, so
    /// the tests cross page boundaries).
    pub(crate) fn frame_list(&self, id: &str) -> Vec<Value> {
        let mut frames: Vec<Value> = Vec::new();
        loop {
            let page = self.get_json(&format!("/v1/jobs/{id}/frames?limit=3&offset={}", frames.len()));
            let got = page["frames"].as_array().unwrap().clone();
            assert!(got.len() <= 3, "{page}");
            let total = page["total"].as_u64().unwrap() as usize;
            let empty = got.is_empty();
            frames.extend(got);
            if empty || frames.len() >= total {
                assert_eq!(frames.len(), total, "pages add up to the total");
                return frames;
            }
        }
    }

    pub(crate) fn wait_state(&self, id: &str, state: &str, timeout: Duration) -> Value {
        self.wait_for(id, timeout, state, |j| j["state"] == state)
    }

    /// Reads a job's SSE stream until the server ends it; returns (id, event, data) triples.
    pub(crate) fn events(&self, id: &str, last_event_id: Option<i64>) -> Vec<(i64, String, Value)> {
        let mut r = self.request("GET", &format!("/v1/jobs/{id}/events"));
        if let Some(l) = last_event_id {
            r = r.set("Last-Event-ID", &l.to_string());
        }
        let resp = r.call().unwrap();
        assert_eq!(resp.header("content-type"), Some("text/event-stream"));
        parse_sse(BufReader::new(resp.into_reader()))
    }
}

/// The server's answer to a request, with an optional (content type, body): 4xx and 5xx are
/// answers, not errors; anything else (no connection) fails the test.
pub(crate) fn respond(r: ureq::Request, body: Option<(&str, Vec<u8>)>) -> ureq::Response {
    let what = format!("{} {}", r.method(), r.url());
    let res = match body {
        Some((ct, b)) => r.set("Content-Type", ct).send_bytes(&b),
        None => r.call(),
    };
    match res {
        Ok(r) => r,
        Err(ureq::Error::Status(_, r)) => r,
        Err(e) => panic!("{what}: request failed: {e}"),
    }
}

pub(crate) fn parse_sse(reader: impl BufRead) -> Vec<(i64, String, Value)> {
    let mut out = Vec::new();
    let (mut id, mut kind, mut data) = (0, String::new(), String::new());
    for line in reader.lines() {
        let line = line.unwrap();
        if line.is_empty() {
            if !data.is_empty() {
                out.push((id, kind.clone(), serde_json::from_str(&data).unwrap()));
            }
            kind.clear();
            data.clear();
        } else if let Some(v) = line.strip_prefix("id:") {
            id = v.trim().parse().unwrap();
        } else if let Some(v) = line.strip_prefix("event:") {
            kind = v.trim().into();
        } else if let Some(v) = line.strip_prefix("data:") {
            data.push_str(v.trim_start());
        }
    }
    out
}

impl Drop for Server {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

pub(crate) fn multipart(parts: &[(&str, Vec<u8>)]) -> (String, Vec<u8>) {
    let boundary = "test-boundary-7d1c2f";
    let mut body = Vec::new();
    for (name, bytes) in parts {
        body.extend_from_slice(
            format!("--{boundary}\r\nContent-Disposition: form-data; name=\"{name}\"; filename=\"{name}\"\r\n\r\n")
                .as_bytes(),
        );
        body.extend_from_slice(bytes);
        body.extend_from_slice(b"\r\n");
    }
    body.extend_from_slice(format!("--{boundary}--\r\n").as_bytes());
    (format!("multipart/form-data; boundary={boundary}"), body)
}

/// The bundled leg-walk example, made small: a job folder with `leg.rig.json`,
/// `walk.clip.json` and `tiny.job.json` (`frames`, `width`x`height`, `spp` as given).
pub(crate) fn tiny_job(dir: &Path, frames: &str, width: u32, height: u32, spp: u32) -> PathBuf {
    let example = super::common::repo().join("examples/leg_walk");
    std::fs::create_dir_all(dir).unwrap();
    for f in ["leg.rig.json", "walk.clip.json"] {
        std::fs::copy(example.join(f), dir.join(f)).unwrap();
    }
    let mut job: Value = serde_json::from_slice(&std::fs::read(example.join("leg_walk.job.json")).unwrap()).unwrap();
    job["name"] = "tiny".into();
    job["frames"] = frames.into();
    job["render"]["width"] = width.into();
    job["render"]["height"] = height.into();
    job["render"]["spp"] = spp.into();
    job["output"]["dir"] = "out".into();
    let path = dir.join("tiny.job.json");
    std::fs::write(&path, serde_json::to_vec_pretty(&job).unwrap()).unwrap();
    path
}

/// The form parts of a job folder made by [`tiny_job`].
pub(crate) fn tiny_parts(job: &Path) -> Vec<(&'static str, Vec<u8>)> {
    let dir = job.parent().unwrap();
    vec![
        ("job", std::fs::read(job).unwrap()),
        ("leg.rig.json", std::fs::read(dir.join("leg.rig.json")).unwrap()),
        ("walk.clip.json", std::fs::read(dir.join("walk.clip.json")).unwrap()),
    ]
}

/// Renders `job` with `kinetrace render` into `out` (the reference the service must equal).
pub(crate) fn cli_render(job: &Path, out: &Path) {
    let o = super::common::run(&["render", job.to_str().unwrap(), "--out", out.to_str().unwrap(), "--threads", "2"]);
    assert!(o.status.success(), "render failed: {}", super::common::stderr(&o));
}
