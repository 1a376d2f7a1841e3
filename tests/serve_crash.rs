//! End to end: the service loses nothing. `kill -9` in the middle of a job, a restart on the
//! same data folder, and the job completes with every frame equal to an uninterrupted
//! render, the frames finished before the crash not rendered again. Also SIGTERM (work is
//! given back), cancel (within two seconds, finished frames stay downloadable) and retry
//! (only the frames that did not finish run again).

use crate::server_harness;

use std::time::{Duration, Instant};

use server_harness::*;

const WAIT: Duration = Duration::from_secs(300);

fn done_frames(j: &serde_json::Value) -> i64 {
    j["frames"]["done"].as_i64().unwrap()
}

fn assert_frames_equal(server: &Server, id: &str, reference: &std::path::Path, frames: std::ops::RangeInclusive<i64>) {
    for n in frames {
        let (s, exr) = server.get(&format!("/v1/jobs/{id}/frames/{n}"));
        assert_eq!(s, 200, "frame {n}");
        let cli = std::fs::read(reference.join(format!("tiny.{n:04}.exr"))).unwrap();
        assert!(exr == cli, "frame {n} differs from the uninterrupted CLI render");
    }
}

#[test]
fn a_job_survives_kill_9_and_finished_frames_are_not_rendered_again() {
    let tmp = tempfile::tempdir().unwrap();
    let job = tiny_job(&tmp.path().join("job"), "1-10", 96, 72, 8);
    let reference = tmp.path().join("cli");
    cli_render(&job, &reference);
    let data = tmp.path().join("data");

    let mut server = Server::start(&data, &[], None);
    let (s, v) = server.submit(&tiny_parts(&job), &[]);
    assert_eq!(s, 201, "{v}");
    let id = v["id"].as_str().unwrap().to_string();
    let before = server.wait_for(&id, WAIT, "2 frames in", |j| done_frames(j) >= 2);
    assert_eq!(before["state"], "running", "the job finished before the crash; make it longer: {before}");
    server.kill9();
    let done_before = done_frames(&before) as usize;

    let server = Server::start(&data, &[], None);
    let j = server.wait_state(&id, "completed", WAIT);
    assert_eq!(j["exit_code"], 0);
    assert_eq!(j["attempts"], 2, "{j}");
    assert_frames_equal(&server, &id, &reference, 1..=10);
    // The frames finished before the crash were verified and skipped, not rendered again.
    let skipped: Vec<i64> =
        server.frame_list(&id).iter().filter(|f| f["skipped"] == true).map(|f| f["frame"].as_i64().unwrap()).collect();
    assert!(skipped.len() >= done_before, "finished before the crash: {done_before}, skipped after it: {skipped:?}");
    let events = server.events(&id, None);
    let rendered: Vec<i64> =
        events.iter().filter(|(_, k, _)| k == "frame_done").map(|(_, _, d)| d["frame"].as_i64().unwrap()).collect();
    let mut all: Vec<i64> = rendered.iter().chain(&skipped).copied().collect();
    all.sort();
    all.dedup();
    assert_eq!(all, (1..=10).collect::<Vec<_>>(), "every frame rendered or skipped: {rendered:?} {skipped:?}");
    for f in &skipped {
        // Rendered before the crash (a kill between its record and the database leaves none).
        assert!(rendered.iter().filter(|r| *r == f).count() <= 1, "frame {f} was rendered again after the crash");
    }
    // Every EXR in the output is a whole frame of the job (no half-written one).
    for e in std::fs::read_dir(data.join("jobs").join(&id).join("out")).unwrap().flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if name.ends_with(".exr") {
            assert!((1..=10).any(|n| name == format!("tiny.{n:04}.exr")), "stray EXR {name}");
        }
    }
}

#[test]
fn sigterm_gives_the_running_job_back_and_it_finishes_after_a_restart() {
    let tmp = tempfile::tempdir().unwrap();
    let job = tiny_job(&tmp.path().join("job"), "1-8", 96, 72, 8);
    let reference = tmp.path().join("cli");
    cli_render(&job, &reference);
    let data = tmp.path().join("data");
    let mut server = Server::start(&data, &[], None);
    let (_, v) = server.submit(&tiny_parts(&job), &[]);
    let id = v["id"].as_str().unwrap().to_string();
    let before = server.wait_for(&id, WAIT, "1 frame in", |j| done_frames(j) >= 1);
    assert_eq!(before["state"], "running", "{before}");
    let t = Instant::now();
    let status = server.terminate(Duration::from_secs(30));
    assert!(status.success(), "kinetrace serve exited with {status} after SIGTERM");
    eprintln!("SIGTERM to exit: {:.2} s", t.elapsed().as_secs_f64());
    let server = Server::start(&data, &[], None);
    let j = server.wait_state(&id, "completed", WAIT);
    assert_frames_equal(&server, &id, &reference, 1..=8);
    let events = server.events(&id, None);
    let states: Vec<&str> =
        events.iter().filter(|(_, k, _)| k == "state").map(|(_, _, d)| d["state"].as_str().unwrap()).collect();
    assert_eq!(states, ["queued", "running", "queued", "running", "completed"], "{j}");
}

#[test]
fn cancel_stops_a_job_within_two_seconds_and_retry_runs_only_the_unfinished_frames() {
    let tmp = tempfile::tempdir().unwrap();
    let job = tiny_job(&tmp.path().join("job"), "1-60", 160, 120, 16);
    let server = Server::start(&tmp.path().join("data"), &[], None);
    let (_, v) = server.submit(&tiny_parts(&job), &[]);
    let id = v["id"].as_str().unwrap().to_string();
    server.wait_for(&id, WAIT, "1 frame in", |j| done_frames(j) >= 1);
    let t = Instant::now();
    let (s, _) = server.post(&format!("/v1/jobs/{id}/cancel"));
    assert_eq!(s, 202);
    let j = server.wait_state(&id, "canceled", Duration::from_secs(30));
    let latency = t.elapsed();
    eprintln!("cancel latency: {:.3} s", latency.as_secs_f64());
    assert!(latency < Duration::from_secs(2), "cancel took {latency:?}");
    let done = done_frames(&j);
    assert!((1..60).contains(&done), "{j}");
    assert_eq!(j["frames"]["canceled"].as_i64().unwrap(), 60 - done);
    // The exit code `render` gives when it is stopped by SIGTERM: one outcome model.
    assert_eq!(j["exit_code"], 143, "{j}");
    assert_eq!(j["error"], "canceled by request", "{j}");
    // What was finished stays downloadable; a second cancel is refused.
    let first_done = server.frame_list(&id).iter().find(|f| f["state"] == "done").unwrap()["frame"].as_i64().unwrap();
    assert_eq!(server.get(&format!("/v1/jobs/{id}/frames/{first_done}")).0, 200);
    assert_eq!(server.post(&format!("/v1/jobs/{id}/cancel")).0, 409);
    assert_eq!(server.post("/v1/jobs/nope/cancel").0, 404);

    // Retry: the canceled frames run, the finished ones are skipped.
    let (s, v) = server.post(&format!("/v1/jobs/{id}/retry"));
    assert_eq!(s, 202, "{v}");
    // Cancel again soon, to keep the test short, then check the retry skipped what was done.
    server.wait_for(&id, WAIT, "past its earlier frames", |j| done_frames(j) > done);
    server.post(&format!("/v1/jobs/{id}/cancel"));
    server.wait_state(&id, "canceled", Duration::from_secs(30));
    let skipped = server.frame_list(&id).iter().filter(|f| f["skipped"] == true).count() as i64;
    assert!(skipped >= done, "retry skipped {skipped} finished frames, {done} were finished");
    assert_eq!(server.post(&format!("/v1/jobs/{id}/retry")).0, 202);
    assert_eq!(server.post(&format!("/v1/jobs/{id}/priority")).0, 422); // no body
}

#[test]
fn a_failed_frame_fails_the_job_and_retry_renders_only_the_failed_frames() {
    let tmp = tempfile::tempdir().unwrap();
    let blocker = tiny_job(&tmp.path().join("blocker"), "1-200", 64, 48, 4);
    let job = tiny_job(&tmp.path().join("job"), "1-4", 40, 30, 2);
    let reference = tmp.path().join("cli");
    cli_render(&job, &reference);
    let server = Server::start(&tmp.path().join("data"), &["--workers", "1"], None);
    // The blocker keeps the only worker busy while the job waits in the queue.
    let (_, b) = server.submit(&tiny_parts(&blocker), &[]);
    let b = b["id"].as_str().unwrap().to_string();
    server.wait_state(&b, "running", WAIT);
    let (_, v) = server.submit(&tiny_parts(&job), &[]);
    let id = v["id"].as_str().unwrap().to_string();
    // Frame 3's EXR cannot be written: a folder is in its place.
    let out = server.data.join("jobs").join(&id).join("out");
    std::fs::create_dir_all(out.join("tiny.0003.exr/blocked")).unwrap();
    server.post(&format!("/v1/jobs/{b}/cancel"));
    let j = server.wait_state(&id, "failed", WAIT);
    assert_eq!(j["exit_code"], 1, "{j}");
    assert!(j["error"].as_str().unwrap().contains("tiny.0003.exr"), "{j}");
    let list = server.frame_list(&id);
    let states: Vec<&str> = list.iter().map(|f| f["state"].as_str().unwrap()).collect();
    assert_eq!(states, ["done", "done", "failed", "queued"], "{j}");
    assert_eq!(server.post(&format!("/v1/jobs/{id}/cancel")).0, 409);

    std::fs::remove_dir_all(out.join("tiny.0003.exr")).unwrap();
    assert_eq!(server.post(&format!("/v1/jobs/{id}/retry")).0, 202);
    let j = server.wait_state(&id, "completed", WAIT);
    let skipped: Vec<i64> =
        server.frame_list(&id).iter().filter(|f| f["skipped"] == true).map(|f| f["frame"].as_i64().unwrap()).collect();
    assert_eq!(skipped, [1, 2], "{j}");
    assert_frames_equal(&server, &id, &reference, 1..=4);
    assert_eq!(server.post(&format!("/v1/jobs/{id}/retry")).0, 409, "a completed job is not retried");
}
