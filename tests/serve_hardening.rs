//! End to end: `kinetrace serve` is safe to expose and to leave running (issue 22). Each test
//! is one finding of the audit, against the real server on loopback: pages elsewhere and
//! rebound host names are refused; slow and many clients cannot exhaust it; jobs can be
//! deleted and are collected; a full disk pauses the service and loses nothing; a job that
//! takes the server down is failed instead of run a third time; the database never holds up
//! the async threads; a reused Idempotency-Key with another job is refused.

use crate::common;
use crate::server_harness;

use std::io::{Read, Write};
use std::net::TcpStream;
use std::path::Path;
use std::time::{Duration, Instant};

use server_harness::*;

const WAIT: Duration = Duration::from_secs(300);

/// `host:port` of a server's URL.
fn authority(server: &Server) -> String {
    server.url.trim_start_matches("http://").to_string()
}

/// Sends raw bytes on a new connection and reads the answer until the server closes it (or
/// `timeout`).
fn raw(server: &Server, request: &str, timeout: Duration) -> String {
    let mut s = TcpStream::connect(authority(server)).unwrap();
    s.set_read_timeout(Some(timeout)).unwrap();
    s.write_all(request.as_bytes()).unwrap();
    let mut out = Vec::new();
    let _ = s.read_to_end(&mut out);
    String::from_utf8_lossy(&out).into_owned()
}

fn status_of(response: &str) -> u16 {
    response.split_whitespace().nth(1).and_then(|c| c.parse().ok()).unwrap_or(0)
}

#[test]
fn a_web_page_elsewhere_cannot_submit_and_a_rebound_host_name_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let job = tiny_job(&tmp.path().join("job"), "1", 16, 12, 1);
    let server = Server::start(&tmp.path().join("data"), &["--allowed-host", "render.studio.lan"], None);

    // A cross-site form POST (a "simple request": no CORS preflight) from a page the user
    // visits: refused by its Origin, and by Sec-Fetch-Site where the browser sends only that.
    let (s, v) = server.submit(&tiny_parts(&job), &[("Origin", "http://evil.example")]);
    assert_eq!(s, 403, "{v}");
    assert!(v["error"].as_str().unwrap().contains("Origin 'http://evil.example'"), "{v}");
    let (s, v) = server.submit(&tiny_parts(&job), &[("Sec-Fetch-Site", "cross-site")]);
    assert_eq!(s, 403, "{v}");
    assert_eq!(server.get_json("/v1/jobs")["total"], 0, "nothing was queued");

    // DNS rebinding: evil.example resolved to 127.0.0.1 still says `Host: evil.example`.
    let r = raw(&server, "GET /v1/jobs HTTP/1.1\r\nHost: evil.example:8080\r\nConnection: close\r\n\r\n", WAIT);
    assert_eq!(status_of(&r), 403, "{r}");
    assert!(r.contains("--allowed-host evil.example"), "{r}");
    for ok in ["localhost", "127.0.0.1", "render.studio.lan:8080"] {
        let r = raw(&server, &format!("GET /healthz HTTP/1.1\r\nHost: {ok}\r\nConnection: close\r\n\r\n"), WAIT);
        assert_eq!(status_of(&r), 200, "Host {ok}: {r}");
    }

    // The server's own page may submit (same origin), and so may programs (no Origin).
    let own = format!("http://{}", authority(&server));
    let (s, v) = server.submit(&tiny_parts(&job), &[("Origin", &own), ("Sec-Fetch-Site", "same-origin")]);
    assert_eq!(s, 201, "{v}");
    let (s, v) = server.submit(&tiny_parts(&job), &[]);
    assert_eq!(s, 201, "{v}");
}

#[test]
fn slow_clients_are_cut_off_and_connections_beyond_the_cap_get_503() {
    let tmp = tempfile::tempdir().unwrap();
    let server = Server::start(&tmp.path().join("data"), &["--max-connections", "4", "--header-timeout", "1"], None);
    // Four clients that start a request and never finish its head.
    let mut slow: Vec<TcpStream> = (0..4)
        .map(|_| {
            let mut s = TcpStream::connect(authority(&server)).unwrap();
            s.write_all(b"GET /v1/jobs HTTP/1.1\r\nHost: localhost\r\n").unwrap();
            s
        })
        .collect();
    std::thread::sleep(Duration::from_millis(200));
    // The fifth is answered 503 at once, before anything of it is read.
    let r = raw(&server, "GET /healthz HTTP/1.1\r\nHost: localhost\r\n\r\n", Duration::from_secs(5));
    assert_eq!(status_of(&r), 503, "{r}");
    assert!(r.contains("Retry-After: 5") && r.contains("--max-connections"), "{r}");
    // The slow ones are closed once the header timeout has passed...
    for s in &mut slow {
        s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
        let mut buf = Vec::new();
        let started = Instant::now();
        let _ = s.read_to_end(&mut buf);
        assert!(started.elapsed() < Duration::from_secs(10), "a half-sent request was not cut off");
    }
    // ... and the server answers again.
    let r = raw(&server, "GET /healthz HTTP/1.1\r\nHost: localhost\r\nConnection: close\r\n\r\n", WAIT);
    assert_eq!(status_of(&r), 200, "{r}");
    // An idle keep-alive connection is closed as well (the timeout covers the next request's head).
    let mut idle = TcpStream::connect(authority(&server)).unwrap();
    idle.write_all(b"GET /healthz HTTP/1.1\r\nHost: localhost\r\n\r\n").unwrap();
    idle.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    let mut buf = Vec::new();
    let started = Instant::now();
    let _ = idle.read_to_end(&mut buf);
    assert!(started.elapsed() < Duration::from_secs(10), "an idle connection was kept");
    assert_eq!(status_of(&String::from_utf8_lossy(&buf)), 200);
}

#[test]
fn each_client_is_rate_limited_with_429_and_retry_after_but_health_checks_are_not() {
    let tmp = tempfile::tempdir().unwrap();
    let server = Server::start(&tmp.path().join("data"), &["--rate-limit", "5"], None);
    let mut limited = None;
    for _ in 0..60 {
        let r = server.request("GET", "/v1/jobs").call();
        if let Err(ureq::Error::Status(429, resp)) = r {
            limited = Some((resp.header("retry-after").map(String::from), resp.into_string().unwrap()));
            break;
        }
    }
    let (retry_after, body) = limited.expect("60 requests at once from one client were never limited");
    assert!(retry_after.as_ref().is_some_and(|s| s.parse::<u64>().unwrap() >= 1), "{retry_after:?}");
    let v: serde_json::Value = serde_json::from_str(&body).unwrap();
    assert!(v["error"].as_str().unwrap().contains("--rate-limit"), "{v}");
    for _ in 0..20 {
        assert_eq!(server.get("/healthz").0, 200, "health checks are not rate limited");
    }
}

/// Bytes of the blobs in a data folder.
fn blob_count(data: &Path) -> usize {
    std::fs::read_dir(data.join("blobs"))
        .unwrap()
        .flatten()
        .map(|d| std::fs::read_dir(d.path()).map_or(0, |f| f.count()))
        .sum()
}

#[test]
fn a_deleted_job_takes_its_files_along_and_a_running_one_is_canceled_first() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    let job = tiny_job(&tmp.path().join("job"), "1-2", 32, 24, 1);
    let server = Server::start(&data, &[], None);
    let (s, v) = server.submit(&tiny_parts(&job), &[]);
    assert_eq!(s, 201, "{v}");
    let id = v["id"].as_str().unwrap().to_string();
    server.wait_state(&id, "completed", WAIT);
    assert!(blob_count(&data) >= 4, "uploads and frames are blobs");
    let (s, body) = server.send(server.request("DELETE", &format!("/v1/jobs/{id}")), None);
    assert_eq!(s, 200, "{}", String::from_utf8_lossy(&body));
    let d: serde_json::Value = serde_json::from_slice(&body).unwrap();
    assert!(d["blobs_removed"].as_u64().unwrap() >= 4 && d["bytes_freed"].as_u64().unwrap() > 0, "{d}");
    assert_eq!(server.get(&format!("/v1/jobs/{id}")).0, 404);
    assert_eq!(server.get(&format!("/v1/jobs/{id}/frames/1")).0, 404);
    assert!(!data.join("jobs").join(&id).exists(), "the job's folder is gone");
    assert_eq!(blob_count(&data), 0, "no other job used its files");
    assert_eq!(server.send(server.request("DELETE", &format!("/v1/jobs/{id}")), None).0, 404);

    // A running job is canceled, then deleted.
    let long = tiny_job(&tmp.path().join("long"), "1-40", 64, 48, 8);
    let (s, v) = server.submit(&tiny_parts(&long), &[]);
    assert_eq!(s, 201, "{v}");
    let id = v["id"].as_str().unwrap().to_string();
    server.wait_for(&id, WAIT, "running a frame", |j| j["frames"]["done"].as_i64().unwrap() >= 1);
    let (s, body) = server.send(server.request("DELETE", &format!("/v1/jobs/{id}")), None);
    assert_eq!(s, 200, "{}", String::from_utf8_lossy(&body));
    assert_eq!(server.get(&format!("/v1/jobs/{id}")).0, 404);
    assert!(!data.join("jobs").join(&id).exists());
    // The worker is free for the next job.
    let (s, v) = server.submit(&tiny_parts(&job), &[]);
    assert_eq!(s, 201, "{v}");
    server.wait_state(v["id"].as_str().unwrap(), "completed", WAIT);
}

#[test]
fn finished_jobs_are_collected_by_retention_and_serve_gc_dry_run_only_lists_them() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    let job = tiny_job(&tmp.path().join("job"), "1", 16, 12, 1);
    let id = {
        let server = Server::start(&data, &[], None);
        let (s, v) = server.submit(&tiny_parts(&job), &[]);
        assert_eq!(s, 201, "{v}");
        let id = v["id"].as_str().unwrap().to_string();
        server.wait_state(&id, "completed", WAIT);
        id
    };
    let data_arg = data.to_str().unwrap();
    let o = common::run(&["serve", "gc", "--data", data_arg, "--retention", "0", "--dry-run"]);
    assert!(o.status.success(), "{}", common::stderr(&o));
    let out = common::stdout(&o);
    assert!(out.contains(&id) && out.contains("retention") && out.contains("nothing was"), "{out}");
    assert!(data.join("jobs").join(&id).exists(), "--dry-run deletes nothing");
    let o = common::run(&["serve", "gc", "--data", data_arg, "--retention", "30"]);
    assert!(o.status.success() && common::stdout(&o).contains("0 job(s) deleted"), "{}", common::stdout(&o));
    assert!(data.join("jobs").join(&id).exists(), "a job finished just now is within 30 days");
    let o = common::run(&["serve", "gc", "--data", tmp.path().join("nope").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", common::stderr(&o));

    // The running service collects on its own, and never a queued or running job.
    let server = Server::start(&data, &["--retention", "0", "--gc-interval", "0.2"], None);
    let start = Instant::now();
    // The job goes from the database first, then its files (in the same collection).
    while server.get(&format!("/v1/jobs/{id}")).0 != 404 || blob_count(&data) > 0 {
        assert!(start.elapsed() < Duration::from_secs(60), "the finished job was not collected");
        std::thread::sleep(Duration::from_millis(100));
    }
    assert!(!data.join("jobs").join(&id).exists());
    // A running job outlives many collections (one every 0.2 s) while its frames come in.
    let long = tiny_job(&tmp.path().join("long"), "1-400", 64, 48, 8);
    let (s, v) = server.submit(&tiny_parts(&long), &[]);
    assert_eq!(s, 201, "{v}");
    let id = v["id"].as_str().unwrap().to_string();
    let first = server.wait_for(&id, WAIT, "rendering", |j| j["frames"]["done"].as_i64().unwrap() >= 1);
    std::thread::sleep(Duration::from_secs(2));
    let later = server.get_json(&format!("/v1/jobs/{id}"));
    assert_eq!(later["state"], "running", "{later}");
    assert!(later["frames"]["done"].as_i64() > first["frames"]["done"].as_i64(), "{first} {later}");
    assert_eq!(server.send(server.request("DELETE", &format!("/v1/jobs/{id}")), None).0, 200);
}

#[test]
fn over_max_disk_the_oldest_finished_jobs_go_first() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    let server = Server::start(&data, &[], None);
    let mut ids = Vec::new();
    for n in 0..3 {
        // Each job its own content (another spp), so none shares frame files with another.
        let job = tiny_job(&tmp.path().join(format!("job{n}")), "1-2", 64, 48, 1 + n);
        let (s, v) = server.submit(&tiny_parts(&job), &[]);
        assert_eq!(s, 201, "{v}");
        let id = v["id"].as_str().unwrap().to_string();
        server.wait_state(&id, "completed", WAIT);
        ids.push(id);
    }
    drop(server);
    // A generous budget takes nothing; a budget of one kilobyte takes them all, oldest first.
    let o = common::run(&["serve", "gc", "--data", data.to_str().unwrap(), "--max-disk", "1000", "--dry-run"]);
    assert!(common::stdout(&o).contains("0 job(s) would be deleted"), "{}", common::stdout(&o));
    let o = common::run(&["serve", "gc", "--data", data.to_str().unwrap(), "--max-disk", "0.000001"]);
    assert!(o.status.success(), "{}", common::stderr(&o));
    let out = common::stdout(&o);
    let first = out.find(&ids[0]).expect("the oldest job was collected");
    let second = out.find(&ids[1]).expect("the next oldest too");
    assert!(first < second && out.contains("max_disk"), "oldest first: {out}");
}

#[test]
fn a_million_frame_job_costs_the_database_kilobytes_not_hundreds_of_megabytes() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    let job = tiny_job(&tmp.path().join("job"), "1-1000000", 1, 1, 1);
    let server = Server::start(&data, &[], None);
    // A slow job first keeps the one worker busy, so the big one stays queued.
    let blocker = tiny_job(&tmp.path().join("blocker"), "1-200", 320, 240, 64);
    let (s, v) = server.submit(&tiny_parts(&blocker), &[]);
    assert_eq!(s, 201, "{v}");
    let blocker_id = v["id"].as_str().unwrap().to_string();
    let db_size = || -> u64 {
        ["kinetrace.sqlite", "kinetrace.sqlite-wal"]
            .iter()
            .map(|f| std::fs::metadata(data.join(f)).map_or(0, |m| m.len()))
            .sum()
    };
    let before = db_size();
    let (s, v) = server.submit(&tiny_parts(&job), &[]);
    assert_eq!(s, 201, "{v}");
    let grown = db_size().saturating_sub(before);
    assert!(grown < 2 << 20, "the database grew by {grown} bytes for one million-frame job");
    let id = v["id"].as_str().unwrap().to_string();
    assert_eq!(v["frames"]["total"], 1_000_000, "{v}");
    let page = server.get_json(&format!("/v1/jobs/{id}/frames?state=queued&offset=999998&limit=5"));
    let frames: Vec<i64> = page["frames"].as_array().unwrap().iter().map(|f| f["frame"].as_i64().unwrap()).collect();
    assert!(frames.len() <= 2 && frames.iter().all(|f| *f >= 999_999), "{page}");
    assert_eq!(server.send(server.request("DELETE", &format!("/v1/jobs/{id}")), None).0, 200);
    assert_eq!(server.send(server.request("DELETE", &format!("/v1/jobs/{blocker_id}")), None).0, 200);
}

/// A small file system for the data folder (tmpfs, which needs root), or `None` (a failure
/// under CI, where the suite runs as root).
fn small_disk(dir: &Path, megabytes: u32) -> Option<SmallDisk> {
    std::fs::create_dir_all(dir).unwrap();
    let ok = std::process::Command::new("mount")
        .args(["-t", "tmpfs", "-o", &format!("size={megabytes}m"), "tmpfs", dir.to_str().unwrap()])
        .status()
        .is_ok_and(|s| s.success());
    if !ok {
        test_support::missing("cannot mount a tmpfs for the full-disk test (it needs root)");
        return None;
    }
    Some(SmallDisk(dir.to_path_buf()))
}

struct SmallDisk(std::path::PathBuf);

impl Drop for SmallDisk {
    fn drop(&mut self) {
        let _ = std::process::Command::new("umount").arg("-l").arg(&self.0).status();
    }
}

#[test]
fn a_full_disk_pauses_the_service_and_the_job_finishes_when_space_is_back() {
    let tmp = tempfile::tempdir().unwrap();
    let mount = tmp.path().join("disk");
    let Some(_disk) = small_disk(&mount, 32) else { return };
    let data = mount.join("data");
    // A filler taking most of the disk, removed later to "free space". A 640x480 frame is
    // about 2.2 MB (EXR and PNG), so the 12 MB left hold about five of the ten.
    let filler = mount.join("filler");
    std::fs::write(&filler, vec![7u8; 20 << 20]).unwrap();
    let job = tiny_job(&tmp.path().join("job"), "1-10", 640, 480, 1);
    let server = Server::start(&data, &["--min-free-mb", "1", "--gc-interval", "0.5"], None);
    let (s, v) = server.submit(&tiny_parts(&job), &[]);
    assert_eq!(s, 201, "{v}");
    let id = v["id"].as_str().unwrap().to_string();
    // The frames fill the disk: the job goes back to the queue, not stranded as running.
    let paused = server
        .wait_for(&id, WAIT, "given back", |j| j["state"] == "queued" && j["frames"]["done"].as_i64().unwrap() >= 1);
    assert!(paused["frames"]["done"].as_i64().unwrap() < 10, "{paused}");
    let health = server.get_json("/healthz");
    assert_eq!(health["status"], "degraded", "{health}");
    let (s, v) = server.submit(&tiny_parts(&job), &[]);
    assert_eq!(s, 507, "{v}");
    assert!(!v.to_string().contains(mount.to_str().unwrap()), "errors name no server path: {v}");
    // Space comes back: the job carries on where it stopped and completes.
    std::fs::remove_file(&filler).unwrap();
    let j = server.wait_state(&id, "completed", WAIT);
    assert_eq!(j["frames"]["done"], 10, "{j}");
    assert_eq!(server.get_json("/healthz")["status"], "ok");
}

#[test]
fn below_min_free_submissions_get_507_with_retry_after() {
    let tmp = tempfile::tempdir().unwrap();
    let job = tiny_job(&tmp.path().join("job"), "1", 16, 12, 1);
    // More free space than any disk has.
    let server = Server::start(&tmp.path().join("data"), &["--min-free-mb", "1000000000000"], None);
    let (ct, body) = multipart(&tiny_parts(&job));
    let r = server.request("POST", "/v1/jobs").set("Content-Type", &ct).send_bytes(&body);
    let Err(ureq::Error::Status(507, resp)) = r else { panic!("expected 507, got {r:?}") };
    assert!(resp.header("retry-after").is_some());
    let v: serde_json::Value = serde_json::from_str(&resp.into_string().unwrap()).unwrap();
    assert!(v["error"].as_str().unwrap().contains("--min-free-mb"), "{v}");
    let h = server.get_json("/healthz");
    assert_eq!(h["status"], "degraded", "{h}");
    assert!(h["problems"][0].as_str().unwrap().contains("nearly full"), "{h}");
}

#[test]
fn a_job_that_takes_the_server_down_twice_is_failed_instead_of_run_a_third_time() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    // One slow frame: the server dies before it finishes, twice (as an out-of-memory abort
    // would kill it).
    let job = tiny_job(&tmp.path().join("job"), "1", 320, 240, 512);
    let mut server = Server::start(&data, &[], None);
    let (s, v) = server.submit(&tiny_parts(&job), &[]);
    assert_eq!(s, 201, "{v}");
    let id = v["id"].as_str().unwrap().to_string();
    for _ in 0..2 {
        server.wait_state(&id, "running", WAIT);
        std::thread::sleep(Duration::from_millis(300));
        server.kill9();
        server = Server::start(&data, &[], None);
    }
    let j = server.wait_state(&id, "failed", Duration::from_secs(20));
    assert!(j["error"].as_str().unwrap().contains("crashed the server 2 times"), "{j}");
    assert_eq!(j["attempts"], 2, "it was not run a third time: {j}");
    // A retry is the user's call, and runs it again.
    assert_eq!(server.post(&format!("/v1/jobs/{id}/retry")).0, 202);
    server.wait_state(&id, "running", WAIT);
}

#[test]
fn a_locked_database_does_not_hold_up_the_async_threads() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    let job = tiny_job(&tmp.path().join("job"), "1", 16, 12, 1);
    let server = Server::start(&data, &["--http-threads", "1"], None);
    let (s, v) = server.submit(&tiny_parts(&job), &[]);
    assert_eq!(s, 201, "{v}");
    let id = v["id"].as_str().unwrap().to_string();
    server.wait_state(&id, "completed", WAIT);
    // Another process holds SQLite's write lock: a change must wait for it (busy timeout).
    let mut other = rusqlite::Connection::open(data.join("kinetrace.sqlite")).unwrap();
    let tx = other.transaction_with_behavior(rusqlite::TransactionBehavior::Immediate).unwrap();
    let url = server.url.clone();
    let id2 = id.clone();
    let waiting = std::thread::spawn(move || {
        ureq::post(&format!("{url}/v1/jobs/{id2}/priority"))
            .timeout(Duration::from_secs(60))
            .send_json(serde_json::json!({ "priority": 70 }))
            .map(|r| r.status())
            .unwrap_or_else(|e| match e {
                ureq::Error::Status(s, _) => s,
                e => panic!("{e}"),
            })
    });
    std::thread::sleep(Duration::from_millis(300));
    // With one async thread, a store call made on it would stall every request until the
    // lock went; off it, the server answers while the change waits.
    for _ in 0..5 {
        assert_eq!(server.get("/healthz").0, 200);
        assert_eq!(server.get(&format!("/v1/jobs/{id}")).0, 200);
    }
    assert!(!waiting.is_finished(), "the priority change should still be waiting for the lock");
    tx.rollback().unwrap();
    assert_eq!(waiting.join().unwrap(), 200);
    assert_eq!(server.get_json(&format!("/v1/jobs/{id}"))["priority"], 70);
}

#[test]
fn a_reused_idempotency_key_with_another_job_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let job = tiny_job(&tmp.path().join("job"), "1", 16, 12, 1);
    let server = Server::start(&tmp.path().join("data"), &[], None);
    let key = [("Idempotency-Key", "walk-take-3")];
    let (s, first) = server.submit(&tiny_parts(&job), &key);
    assert_eq!(s, 201, "{first}");
    let (s, again) = server.submit(&tiny_parts(&job), &key);
    assert_eq!((s, &again["id"]), (200, &first["id"]), "the same submission again gets its job back");
    let other = tiny_job(&tmp.path().join("other"), "1-2", 16, 12, 1);
    let (s, v) = server.submit(&tiny_parts(&other), &key);
    assert_eq!(s, 422, "{v}");
    assert_eq!(v["problems"][0]["field"], "Idempotency-Key", "{v}");
    assert!(v["error"].as_str().unwrap().contains("different job document"), "{v}");
    assert_eq!(server.get_json("/v1/jobs")["total"], 1);
}

#[test]
fn form_parts_the_job_does_not_use_are_refused_and_leave_nothing_behind() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    let job = tiny_job(&tmp.path().join("job"), "1", 16, 12, 1);
    let server = Server::start(&data, &[], None);
    let mut parts = tiny_parts(&job);
    parts.push(("junk.bin", vec![0u8; 4 << 20]));
    let (s, v) = server.submit(&parts, &[]);
    assert_eq!(s, 422, "{v}");
    assert!(v["error"].as_str().unwrap().contains("form part 'junk.bin' is not a file the job uses"), "{v}");
    assert_eq!(blob_count(&data), 0, "nothing of the refused upload is kept");
}

#[test]
fn the_job_view_carries_the_warnings_loading_the_job_gave() {
    let tmp = tempfile::tempdir().unwrap();
    let job = tiny_job(&tmp.path().join("job"), "1-60", 16, 12, 1);
    // The walk clip, not looping: frames past its one second at 24 fps hold its last pose.
    let clip = job.parent().unwrap().join("walk.clip.json");
    let text = std::fs::read_to_string(&clip).unwrap().replacen("\"loop\": true", "\"loop\": false", 1);
    std::fs::write(&clip, text).unwrap();
    let server = Server::start(&tmp.path().join("data"), &[], None);
    let (s, v) = server.submit(&tiny_parts(&job), &[]);
    assert_eq!(s, 201, "{v}");
    let warnings = v["warnings"].as_array().unwrap();
    assert!(warnings.iter().any(|w| w.as_str().unwrap().contains("past the clip's end")), "{v}");
    let id = v["id"].as_str().unwrap();
    assert_eq!(server.get_json(&format!("/v1/jobs/{id}"))["warnings"], v["warnings"]);
}

#[test]
fn submit_can_delete_the_job_once_it_has_downloaded_it() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    let job = tiny_job(&tmp.path().join("job"), "1-2", 16, 12, 1);
    let server = Server::start(&data, &[], None);
    let out = tmp.path().join("got");
    let o = common::run(&[
        "submit",
        job.to_str().unwrap(),
        "--server",
        &server.url,
        "--download",
        out.to_str().unwrap(),
        "--delete",
    ]);
    assert!(o.status.success(), "{}", common::stderr(&o));
    let id = common::stdout(&o).lines().next().unwrap().trim().to_string();
    assert!(out.join("tiny.0002.exr").is_file(), "the frames were downloaded first");
    assert_eq!(server.get(&format!("/v1/jobs/{id}")).0, 404, "then the job was deleted");
    assert_eq!(blob_count(&data), 0);
}
