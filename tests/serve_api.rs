//! End to end: the real `kinetrace serve` on a loopback port with a temporary data folder,
//! driven over HTTP and by `kinetrace submit`. Frames served must equal, byte for byte, a
//! `kinetrace render` of the same job.

use crate::common;
use crate::server_harness;

use std::time::Duration;

use common::*;
use server_harness::*;

fn exr_files(dir: &std::path::Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".exr"))
        .collect();
    v.sort();
    v
}

#[test]
fn a_multipart_job_runs_its_events_resume_and_its_frames_equal_the_cli_render() {
    let tmp = tempfile::tempdir().unwrap();
    let job = tiny_job(&tmp.path().join("job"), "1-4", 48, 36, 2);
    let reference = tmp.path().join("cli");
    cli_render(&job, &reference);

    let server = Server::start(&tmp.path().join("data"), &[], None);
    let (status, created) = server.submit(&tiny_parts(&job), &[]);
    assert_eq!(status, 201, "{created}");
    let id = created["id"].as_str().unwrap().to_string();
    assert_eq!(created["name"], "tiny");
    assert_eq!(created["frames"]["total"], 4);

    // The stream ends once the job has finished; every state change and frame is in it.
    let events = server.events(&id, None);
    let kinds: Vec<&str> = events.iter().map(|(_, k, _)| k.as_str()).collect();
    let states: Vec<&str> =
        events.iter().filter(|(_, k, _)| k == "state").map(|(_, _, d)| d["state"].as_str().unwrap()).collect();
    assert_eq!(states, ["queued", "running", "completed"], "{kinds:?}");
    let frames: Vec<i64> =
        events.iter().filter(|(_, k, _)| k == "frame_done").map(|(_, _, d)| d["frame"].as_i64().unwrap()).collect();
    assert_eq!(frames, [1, 2, 3, 4]);
    assert!(events.windows(2).all(|w| w[0].0 < w[1].0), "event ids increase");
    assert!(events.iter().all(|(_, _, d)| d["job_id"] == id.as_str()));
    // Resuming after the third event gives exactly the rest.
    let resumed = server.events(&id, Some(events[2].0));
    assert_eq!(resumed.iter().map(|e| e.0).collect::<Vec<_>>(), events[3..].iter().map(|e| e.0).collect::<Vec<_>>());

    let j = server.get_json(&format!("/v1/jobs/{id}"));
    assert_eq!(j["state"], "completed");
    assert_eq!(j["exit_code"], 0);
    assert_eq!(j["progress"], 1.0);
    assert_eq!(j["frames"]["done"], 4);
    assert!(j.get("frame_list").is_none(), "the job view does not list frames: {j}");
    assert_eq!(j["frame_states"], serde_json::json!([{ "first": 1, "last": 4, "count": 4, "state": "done" }]));
    let list = server.frame_list(&id);
    assert_eq!(list.len(), 4);
    assert_eq!(list.iter().map(|f| f["frame"].as_i64().unwrap()).collect::<Vec<_>>(), [1, 2, 3, 4]);
    for f in &list {
        assert_eq!(f["state"], "done");
        assert_eq!(f["passed"], true);
        let checks: Vec<&str> = f["checks"].as_array().unwrap().iter().map(|c| c["check"].as_str().unwrap()).collect();
        assert!(checks.contains(&"joint_limits"), "{checks:?}");
        assert!(f["timings_ms"]["render"].as_f64().unwrap() >= 0.0);
    }

    for n in 1..=4 {
        let (s, exr) = server.get(&format!("/v1/jobs/{id}/frames/{n}"));
        assert_eq!(s, 200);
        let cli = std::fs::read(reference.join(format!("tiny.{n:04}.exr"))).unwrap();
        assert!(exr == cli, "frame {n}: the served EXR differs from the CLI's ({} vs {} bytes)", exr.len(), cli.len());
        let (s, png) = server.get(&format!("/v1/jobs/{id}/frames/{n}?format=png"));
        assert_eq!(s, 200);
        assert_eq!(png, std::fs::read(reference.join(format!("tiny.{n:04}.png"))).unwrap(), "frame {n} PNG");
    }
    let (s, report) = server.get(&format!("/v1/jobs/{id}/report"));
    assert_eq!(s, 200);
    let report: serde_json::Value = serde_json::from_slice(&report).unwrap();
    assert_eq!(report["summary"]["frames_rendered"], 4);
    // The motion checks' plots: the page the run wrote into the job's output folder.
    let (s, page) = server.get(&format!("/v1/jobs/{id}/motion.html"));
    assert_eq!(s, 200);
    let page = String::from_utf8(page).unwrap();
    assert!(page.contains("<h1>Motion checks: tiny</h1>") && page.contains("<svg") && !page.contains("<script"));
    assert_eq!(server.get("/v1/jobs/no-such-job/motion.html").0, 404);
    assert_eq!(server.get(&format!("/v1/jobs/{id}/frames/9")).0, 404);
    assert_eq!(server.get("/v1/jobs/no-such-job").0, 404);

    // Listing, filtering and paging.
    let all = server.get_json("/v1/jobs?state=completed&limit=1");
    assert_eq!(all["total"], 1);
    assert_eq!(all["jobs"][0]["id"], id.as_str());
    assert_eq!(server.get_json("/v1/jobs?state=queued")["total"], 0);
    assert_eq!(server.get("/v1/jobs?state=bogus").0, 400);

    // The service's own documents.
    let doc = server.get_json("/openapi.json");
    assert!(doc["openapi"].as_str().unwrap().starts_with("3.1"));
    assert!(doc["paths"]["/v1/jobs/{id}/events"].is_object());
    let (s, metrics) = server.get("/metrics");
    assert_eq!(s, 200);
    let metrics = String::from_utf8(metrics).unwrap();
    for m in [
        "kinetrace_queue_depth",
        "kinetrace_frames_rendered_total 4",
        "kinetrace_frame_seconds_bucket",
        "kinetrace_stage_seconds_bucket{",
    ] {
        assert!(metrics.contains(m), "{m} missing from /metrics:\n{metrics}");
    }
    assert_eq!(server.get_json("/healthz")["status"], "ok");
}

#[test]
fn kinetrace_submit_waits_downloads_and_an_idempotent_resubmission_returns_the_same_job() {
    let tmp = tempfile::tempdir().unwrap();
    let job = tiny_job(&tmp.path().join("job"), "2-3", 40, 30, 2);
    let reference = tmp.path().join("cli");
    cli_render(&job, &reference);
    let server = Server::start(&tmp.path().join("data"), &[], Some(TOKEN));
    let token_file = tmp.path().join("token");
    std::fs::write(&token_file, format!("{TOKEN}\n")).unwrap();
    let download = tmp.path().join("download");
    let submit = |extra: &[&str]| {
        let mut args = vec![
            "submit",
            job.to_str().unwrap(),
            "--server",
            &server.url,
            "--token-file",
            token_file.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        run(&args)
    };
    let o = submit(&["--wait", "--download", download.to_str().unwrap(), "--idempotency-key", "k-1"]);
    assert!(o.status.success(), "submit failed: {}", stderr(&o));
    let id = stdout(&o).trim().to_string();
    assert_eq!(id.len(), 36, "{id}");
    let err = stderr(&o);
    assert!(err.contains("kinetrace: frame 3 done (2/2)") && err.contains("openjd_progress: 100"), "{err}");
    assert_eq!(exr_files(&download), ["tiny.0002.exr", "tiny.0003.exr"]);
    for n in [2, 3] {
        for ext in ["exr", "png"] {
            let name = format!("tiny.{n:04}.{ext}");
            assert!(
                std::fs::read(download.join(&name)).unwrap() == std::fs::read(reference.join(&name)).unwrap(),
                "{name} differs"
            );
        }
    }
    assert!(download.join("tiny.report.json").is_file());

    // The same key: the same job, nothing new stored.
    let blobs_before = count_files(&server.data.join("blobs"));
    let o = submit(&["--idempotency-key", "k-1"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(stdout(&o).trim(), id);
    assert_eq!(server.get_json("/v1/jobs")["total"], 1);
    // Without a key a new job, but identical uploads are stored once.
    let o = submit(&[]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_ne!(stdout(&o).trim(), id);
    assert_eq!(server.get_json("/v1/jobs")["total"], 2);
    assert_eq!(count_files(&server.data.join("blobs")), blobs_before, "identical uploads are stored once");

    // A bad job: `submit` says why (the CLI's words) and exits 2, like `render`.
    let bad = tiny_job(&tmp.path().join("bad"), "1", 40, 30, 0);
    let o =
        run(&["submit", bad.to_str().unwrap(), "--server", &server.url, "--token-file", token_file.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("render.spp: must be between 1 and 65536, got 0"), "{}", stderr(&o));
}

fn count_files(dir: &std::path::Path) -> usize {
    walk(dir).len()
}

fn walk(dir: &std::path::Path) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        let p = e.path();
        if p.is_dir() { out.extend(walk(&p)) } else { out.push(p) }
    }
    out
}

#[test]
fn without_the_token_everything_but_healthz_is_refused_and_a_public_address_needs_a_token() {
    let tmp = tempfile::tempdir().unwrap();
    let mut server = Server::start(&tmp.path().join("data"), &[], Some(TOKEN));
    let anonymous = |path: &str| {
        let r = ureq::get(&format!("{}{path}", server.url));
        match r.call() {
            Ok(r) => r.status(),
            Err(ureq::Error::Status(s, _)) => s,
            Err(e) => panic!("{e}"),
        }
    };
    for path in ["/v1/jobs", "/metrics", "/openapi.json", "/v1/events"] {
        assert_eq!(anonymous(path), 401, "{path}");
    }
    // The page holds no data: it loads, then asks for the token (tests/serve_session.rs).
    assert_eq!(anonymous("/healthz"), 200);
    assert_eq!(anonymous("/"), 200);
    let wrong = ureq::get(&format!("{}/v1/jobs", server.url)).set("Authorization", "Bearer wrong-token-wrong-token");
    assert!(matches!(wrong.call(), Err(ureq::Error::Status(401, _))));
    assert_eq!(server.get("/v1/jobs").0, 200);
    assert_eq!(anonymous(&format!("/v1/jobs?access_token={TOKEN}")), 401, "no token in URLs");
    server.terminate(Duration::from_secs(20));

    // No token, not loopback: refused with one line naming the fix.
    let o = kinetrace()
        .args(["serve", "--addr", "0.0.0.0:0", "--data", tmp.path().join("d2").to_str().unwrap()])
        .env_remove("KINETRACE_TOKEN")
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "a usage error, not worth retrying");
    let err = stderr(&o);
    assert!(err.contains("refusing to listen on 0.0.0.0") && err.contains("KINETRACE_TOKEN"), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
}

#[test]
fn a_bad_thread_count_is_refused_before_the_service_starts() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    let o = kinetrace()
        .args(["serve", "--addr", "127.0.0.1:0", "--data", data.to_str().unwrap(), "--threads", "0"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "a bad option is bad input");
    let err = stderr(&o);
    assert!(err.contains("--threads: must be between 1 and 1024, got 0"), "{err}");
    assert!(!data.exists(), "nothing is created before the settings are checked");
}

#[test]
fn malformed_oversized_invalid_and_path_escaping_submissions_are_refused_with_every_reason() {
    let tmp = tempfile::tempdir().unwrap();
    let job = tiny_job(&tmp.path().join("job"), "1-2", 40, 30, 2);
    let server = Server::start(
        &tmp.path().join("data"),
        &["--max-upload-mb", "1", "--max-job-samples", "100000", "--max-queued", "1"],
        None,
    );
    let parts = tiny_parts(&job);
    let with = |replace: &str, bytes: Vec<u8>| -> Vec<(&'static str, Vec<u8>)> {
        parts.iter().map(|(n, b)| (*n, if *n == replace { bytes.clone() } else { b.clone() })).collect()
    };
    let errors = |v: &serde_json::Value| -> Vec<String> {
        v["errors"].as_array().unwrap().iter().map(|e| e.as_str().unwrap().to_string()).collect()
    };

    // Not multipart at all / a broken body.
    let (s, _) = server.send(server.request("POST", "/v1/jobs"), Some(("multipart/form-data; boundary=x", b"garbage")));
    assert_eq!(s, 400);
    let (s, _) = server.send(server.request("POST", "/v1/jobs"), Some(("application/json", b"{}")));
    assert_eq!(s, 400);
    // No job part.
    let (s, v) = server.submit(&parts[1..], &[]);
    assert_eq!(s, 422, "{v}");
    assert!(v["error"].as_str().unwrap().contains("no part named 'job'"), "{v}");

    // Every wrong value is listed, worded as `kinetrace render` words it.
    let mut bad: serde_json::Value = serde_json::from_slice(&parts[0].1).unwrap();
    bad["render"]["spp"] = 0.into();
    bad["render"]["width"] = 0.into();
    bad["fps"] = (-1).into();
    let bad_path = tmp.path().join("job/bad.job.json");
    std::fs::write(&bad_path, serde_json::to_vec(&bad).unwrap()).unwrap();
    let (s, v) = server.submit(&with("job", serde_json::to_vec(&bad).unwrap()), &[]);
    assert_eq!(s, 422, "{v}");
    let e = errors(&v);
    assert_eq!(e.len(), 3, "{e:?}");
    assert_eq!(e[0], "job: fps: must be > 0 and at most 10000, got -1");
    assert!(e[1].starts_with("job: render.width: ") && e[2].starts_with("job: render.spp: "), "{e:?}");
    let cli = run(&["render", bad_path.to_str().unwrap(), "--out", tmp.path().join("o").to_str().unwrap()]);
    assert_eq!(cli.status.code(), Some(2));
    let cli_msg = stderr(&cli);
    for (i, service) in e.iter().enumerate() {
        let line = cli_msg.lines().nth(i).unwrap_or_default();
        let said = service.strip_prefix("job: ").unwrap();
        assert!(line.ends_with(said), "the CLI's line {i} is {line:?}, the service says {said:?}");
    }
    // Each problem also comes with its parts, in the same order.
    let problems = v["problems"].as_array().unwrap();
    assert_eq!(problems.len(), 3, "{v}");
    assert_eq!(
        problems[0],
        serde_json::json!({"kind": "invalid_value", "file": "job", "line": null, "field": "fps", "path": ["fps"],
                           "message": "must be > 0 and at most 10000, got -1"})
    );
    assert_eq!(problems[1]["field"], "render.width");
    assert_eq!(problems[1]["path"], serde_json::json!(["render", "width"]));
    assert_eq!(problems[2]["message"], "must be between 1 and 65536, got 0");
    // A wrong shape: its kind, and an index in the path.
    let mut shape: serde_json::Value = serde_json::from_slice(&parts[0].1).unwrap();
    shape["clip"] = serde_json::json!({"kind": "keyframes", "channels": [{"joint": "knee", "keys": [{"time": "zero", "value": 1}]}]});
    let (s, v) = server.submit(&with("job", serde_json::to_vec(&shape).unwrap()), &[]);
    assert_eq!(s, 422, "{v}");
    let p = &v["problems"][0];
    assert_eq!(
        (p["kind"].as_str(), p["field"].as_str()),
        (Some("shape"), Some("clip.channels[0].keys[0].time")),
        "{v}"
    );
    assert_eq!(p["path"], serde_json::json!(["clip", "channels", 0, "keys", 0, "time"]));
    // Bad JSON: the line.
    let (s, v) = server.submit(&with("job", b"{\n  \"version\": 1,\n  oops\n}".to_vec()), &[]);
    assert_eq!(s, 422, "{v}");
    assert_eq!(
        (v["problems"][0]["kind"].as_str(), v["problems"][0]["line"].as_u64()),
        (Some("syntax"), Some(3)),
        "{v}"
    );

    // A file the job names that was not sent is named.
    let (s, v) = server.submit(&parts[..2], &[]);
    assert_eq!(s, 422, "{v}");
    assert_eq!(
        errors(&v),
        ["job: clip.path: 'walk.clip.json' was not uploaded (add a form part named 'walk.clip.json')"]
    );
    assert_eq!(
        (v["problems"][0]["kind"].as_str(), v["problems"][0]["field"].as_str()),
        (Some("not_found"), Some("clip.path"))
    );

    // Paths that leave the upload: in the job, as a part name, and inside a .gltf.
    let mut escaping: serde_json::Value = serde_json::from_slice(&parts[0].1).unwrap();
    escaping["rig"]["path"] = "../../etc/passwd".into();
    escaping["clip"]["path"] = "/etc/shadow".into();
    let (s, v) = server.submit(&with("job", serde_json::to_vec(&escaping).unwrap()), &[]);
    assert_eq!(s, 422, "{v}");
    let e = errors(&v);
    assert!(e.iter().any(|m| m.starts_with("job: rig.path: '../../etc/passwd' leaves its folder")), "{e:?}");
    assert!(e.iter().any(|m| m.starts_with("job: clip.path: '/etc/shadow' is an absolute path")), "{e:?}");
    let mut evil = parts.clone();
    evil.push(("../evil.txt", b"x".to_vec()));
    let (s, v) = server.submit(&evil, &[]);
    assert_eq!(s, 422, "{v}");
    assert!(errors(&v)[0].contains("form part '../evil.txt'"), "{v}");
    let mut gltf_job: serde_json::Value = serde_json::from_slice(&parts[0].1).unwrap();
    gltf_job["rig"]["path"] = "hero.gltf".into();
    gltf_job["clip"] = serde_json::json!({ "kind": "rest" });
    let gltf = br#"{"asset": {"version": "2.0"}, "buffers": [{"uri": "../../etc/passwd", "byteLength": 4}],
                   "images": [{"uri": "file:///etc/shadow"}]}"#;
    let (s, v) = server.submit(&[("job", serde_json::to_vec(&gltf_job).unwrap()), ("hero.gltf", gltf.to_vec())], &[]);
    assert_eq!(s, 422, "{v}");
    let e = errors(&v);
    assert!(
        e.iter().any(|m| m.starts_with("hero.gltf: buffers[0].uri: '../../etc/passwd' leaves its folder")),
        "{e:?}"
    );
    assert!(e.iter().any(|m| m.starts_with("hero.gltf: images[0].uri: 'file:///etc/shadow' is a URL")), "{e:?}");

    // A rig that parses as JSON but not as a rig: the load error, without server paths.
    let (s, v) = server.submit(&with("leg.rig.json", b"{\"version\": 1}".to_vec()), &[]);
    assert_eq!(s, 422, "{v}");
    let msg = v["errors"][0].as_str().unwrap();
    assert!(msg.contains("leg.rig.json") && !msg.contains(server.data.to_str().unwrap()), "{msg}");

    // Over the limits: the body, the work of one job, the queue.
    let (s, v) = server.submit(&with("walk.clip.json", vec![b' '; 2 << 20]), &[]);
    assert_eq!(s, 413, "{v}");
    let mut big: serde_json::Value = serde_json::from_slice(&parts[0].1).unwrap();
    big["render"]["spp"] = 64.into();
    let (s, v) = server.submit(&with("job", serde_json::to_vec(&big).unwrap()), &[]);
    assert_eq!(s, 422, "{v}");
    assert!(errors(&v)[0].contains("--max-job-samples"), "{v}");
    // Nothing refused was kept.
    assert_eq!(std::fs::read_dir(server.data.join("tmp")).unwrap().count(), 0);
    assert_eq!(server.get_json("/v1/jobs")["total"], 0);
    // One long job fills the queue (--max-queued 1): the next submission waits its turn.
    let long = tiny_job(&tmp.path().join("long"), "1-24", 40, 30, 2);
    let (s, v) = server.submit(&tiny_parts(&long), &[]);
    assert_eq!(s, 201, "{v}");
    let (s, busy) = server.submit(&parts, &[]);
    assert_eq!(s, 429, "{busy}");
    assert!(busy["error"].as_str().unwrap().contains("--max-queued"), "{busy}");
    let (s, _) = server.post(&format!("/v1/jobs/{}/cancel", v["id"].as_str().unwrap()));
    assert_eq!(s, 202);
}

/// GET of a job view with an optional `If-None-Match`: (status, ETag, body).
fn conditional_get(server: &Server, id: &str, etag: Option<&str>) -> (u16, String, Vec<u8>) {
    let mut r = server.request("GET", &format!("/v1/jobs/{id}"));
    if let Some(e) = etag {
        r = r.set("If-None-Match", e);
    }
    let resp = r.call().unwrap();
    let status = resp.status();
    let tag = resp.header("etag").expect("every job view has an ETag").to_string();
    let mut body = Vec::new();
    std::io::Read::read_to_end(&mut resp.into_reader(), &mut body).unwrap();
    (status, tag, body)
}

#[test]
fn the_job_view_is_paged_cached_until_the_job_changes_and_answers_304_while_unchanged() {
    let tmp = tempfile::tempdir().unwrap();
    let job = tiny_job(&tmp.path().join("job"), "1-7", 32, 24, 1);
    let server = Server::start(&tmp.path().join("data"), &[], None);
    let (status, created) = server.submit(&tiny_parts(&job), &[]);
    assert_eq!(status, 201, "{created}");
    let id = created["id"].as_str().unwrap().to_string();

    // While it runs: every 200 carries a new ETag and a newer version; an unchanged view is
    // a 304 with no body.
    let (mut etag, mut version) = (None::<String>, -1);
    let mut statuses = Vec::new();
    loop {
        let (s, tag, body) = conditional_get(&server, &id, etag.as_deref());
        statuses.push(s);
        if s == 304 {
            assert!(body.is_empty());
            assert_eq!(Some(&tag), etag.as_ref());
        } else {
            assert_eq!(s, 200);
            assert_ne!(Some(&tag), etag.as_ref(), "a changed view has a new ETag");
            let v: serde_json::Value = serde_json::from_slice(&body).unwrap();
            assert!(v["version"].as_i64().unwrap() > version, "versions only grow: {v}");
            version = v["version"].as_i64().unwrap();
            etag = Some(tag);
            if v["state"] == "completed" {
                break;
            }
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    eprintln!("statuses while the job ran: {statuses:?}");
    let done_tag = etag.unwrap();
    let (s, tag, body) = conditional_get(&server, &id, Some(&done_tag));
    assert_eq!((s, tag.as_str(), body.len()), (304, done_tag.as_str(), 0));
    assert_eq!(conditional_get(&server, &id, Some("\"something-else\"")).0, 200);
    assert_eq!(conditional_get(&server, &id, Some("*")).0, 304);

    // An event (a priority change) changes the cached view.
    let (s, b) = server.send(
        server.request("POST", &format!("/v1/jobs/{id}/priority")),
        Some(("application/json", br#"{"priority": 70}"#)),
    );
    assert_eq!(s, 200, "{}", String::from_utf8_lossy(&b));
    let (s, tag, body) = conditional_get(&server, &id, Some(&done_tag));
    assert_eq!(s, 200, "the view changed with the event");
    assert_ne!(tag, done_tag);
    let v: serde_json::Value = serde_json::from_slice(&body).unwrap();
    assert_eq!(v["priority"], 70);
    assert!(v["version"].as_i64().unwrap() > version);
    assert_eq!(v["frame_states"], serde_json::json!([{ "first": 1, "last": 7, "count": 7, "state": "done" }]));

    // Paging and filters of the frames.
    let page = server.get_json(&format!("/v1/jobs/{id}/frames?limit=2&offset=2"));
    let frames: Vec<i64> = page["frames"].as_array().unwrap().iter().map(|f| f["frame"].as_i64().unwrap()).collect();
    assert_eq!(frames, [3, 4]);
    assert_eq!((page["total"].as_i64(), page["limit"].as_i64(), page["offset"].as_i64()), (Some(7), Some(2), Some(2)));
    let last = server.get_json(&format!("/v1/jobs/{id}/frames?limit=5&offset=5"));
    assert_eq!(last["frames"].as_array().unwrap().len(), 2);
    assert_eq!(server.get_json(&format!("/v1/jobs/{id}/frames?offset=99"))["frames"], serde_json::json!([]));
    assert_eq!(server.get_json(&format!("/v1/jobs/{id}/frames?state=done"))["total"], 7);
    assert_eq!(server.get_json(&format!("/v1/jobs/{id}/frames?state=queued"))["total"], 0);
    assert_eq!(server.get_json(&format!("/v1/jobs/{id}/frames?passed=true"))["total"], 7);
    assert_eq!(server.get_json(&format!("/v1/jobs/{id}/frames?passed=false"))["total"], 0);
    assert_eq!(server.get(&format!("/v1/jobs/{id}/frames?state=bogus")).0, 400);
    assert_eq!(server.get("/v1/jobs/no-such-job/frames").0, 404);
    let doc = server.get_json("/openapi.json");
    assert!(doc["paths"]["/v1/jobs/{id}/frames"]["get"].is_object(), "the frames page is documented");
}
