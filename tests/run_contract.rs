//! End to end: the renderer contract farms and the service rely on. Chunks of a job give
//! the same bits as one run, finished frames are skipped unless `--force`, every chunk has
//! its own report and `merge` joins them, frames outside the job are refused, progress
//! lines are parseable, and SIGTERM stops a render keeping what was finished.

use crate::common;

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::{Duration, Instant};

use common::*;
use serde_json::Value;

/// A small copy of the bundled leg walk (frames 1-6, 48x36, 2 spp) in `dir`.
fn small_job(dir: &Path, edit: impl FnOnce(&mut Value)) -> PathBuf {
    let mut job: Value = serde_json::from_slice(&std::fs::read(example_job()).unwrap()).unwrap();
    let examples = repo().join("examples/leg_walk");
    job["name"] = "small".into();
    job["rig"]["path"] = examples.join("leg.rig.json").to_str().unwrap().into();
    job["clip"]["path"] = examples.join("walk.clip.json").to_str().unwrap().into();
    job["frames"] = "1-6".into();
    job["render"]["width"] = 48.into();
    job["render"]["height"] = 36.into();
    job["render"]["spp"] = 2.into();
    job["output"]["dir"] = "out".into();
    edit(&mut job);
    let path = dir.join("small.job.json");
    std::fs::write(&path, serde_json::to_vec_pretty(&job).unwrap()).unwrap();
    path
}

fn render(job: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec!["render", job.to_str().unwrap()];
    args.extend_from_slice(extra);
    run(&args)
}

fn report(path: &Path) -> Value {
    serde_json::from_slice(&std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))).unwrap()
}

fn frames_of(r: &Value, key: &str) -> Vec<i64> {
    r["summary"][key].as_array().map_or_else(Vec::new, |a| a.iter().map(|v| v.as_i64().unwrap()).collect())
}

#[test]
fn chunks_skip_finished_frames_and_merge_into_one_report() {
    let dir = tempfile::tempdir().unwrap();
    let job = small_job(dir.path(), |_| {});
    let out = dir.path().join("out");

    // Chunk 1-3, then the whole range: the second run renders only 4-6.
    let o = render(&job, &["--frames", "1-3"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let chunk = report(&out.join("small.report.1-3.json"));
    assert_eq!(chunk["format_version"], 2);
    assert_eq!(chunk["job_frames"], "1-6");
    assert_eq!(chunk["summary"]["interrupted"], Value::Null);
    assert_eq!(chunk["job_hash"].as_str().unwrap().len(), 64);
    let first_exr = std::fs::read(out.join("small.0002.exr")).unwrap();

    let o = render(&job, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let full = report(&out.join("small.report.json"));
    assert_eq!(frames_of(&full, "frames_skipped"), [1, 2, 3]);
    assert_eq!(full["frames"].as_array().unwrap().len(), 6);
    let lines = stdout(&o);
    assert!(lines.contains("kinetrace: frame 2 done (2/6) (finished earlier, skipped)"), "{lines}");
    assert!(lines.contains("kinetrace: frame 5 done (5/6) in "), "{lines}");
    assert!(lines.lines().any(|l| l == "openjd_progress: 50"), "{lines}");
    assert!(!lines.contains('\u{1b}') && !stderr(&o).contains('\u{1b}'), "no ANSI codes off a terminal");
    assert_eq!(std::fs::read(out.join("small.0002.exr")).unwrap(), first_exr, "a skipped frame is not rewritten");

    // The same job rendered in one go elsewhere: identical bits, frame by frame.
    let fresh = dir.path().join("fresh");
    let o = render(&job, &["--out", fresh.to_str().unwrap(), "--threads", "1"]);
    assert!(o.status.success(), "{}", stderr(&o));
    for f in 1..=6 {
        let name = format!("small.{f:04}.exr");
        assert!(std::fs::read(out.join(&name)).unwrap() == std::fs::read(fresh.join(&name)).unwrap(), "{name}");
    }

    // --force renders everything again; a damaged frame is rendered again without it.
    let o = render(&job, &["--force", "--frames", "1-2"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(frames_of(&report(&out.join("small.report.1-2.json")), "frames_skipped").is_empty());
    let exr4 = out.join("small.0004.exr");
    let bytes = std::fs::read(&exr4).unwrap();
    std::fs::write(&exr4, &bytes[..bytes.len() / 2]).unwrap();
    let o = render(&job, &["--frames", "3-4"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(frames_of(&report(&out.join("small.report.3-4.json")), "frames_skipped"), [3]);
    assert_eq!(std::fs::read(&exr4).unwrap(), bytes, "the truncated frame was rendered again, to the same bits");

    // merge: complete, then with a frame's record gone, missing named and exit 1.
    std::fs::remove_file(out.join("small.report.json")).unwrap();
    let o = run(&["merge", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let merged = report(&out.join("small.report.json"));
    assert_eq!(merged["frames"].as_array().unwrap().len(), 6);
    assert!(frames_of(&merged, "frames_missing").is_empty());
    std::fs::remove_file(out.join("small.0005.frame.json")).unwrap();
    let o = run(&["merge", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("missing: 5"), "{}", stderr(&o));
    assert_eq!(frames_of(&report(&out.join("small.report.json")), "frames_missing"), [5]);
}

#[test]
fn a_changed_job_renders_again_and_frames_outside_the_job_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let job = small_job(dir.path(), |_| {});
    let o = render(&job, &["--frames", "1"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let job = small_job(dir.path(), |j| j["render"]["seed"] = 8.into());
    let o = render(&job, &["--frames", "1"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let r = report(&dir.path().join("out/small.report.1-1.json"));
    assert!(frames_of(&r, "frames_skipped").is_empty(), "another version of the job does not reuse frames");

    let o = render(&job, &["--frames", "5-9"]);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(e.contains("--frames: 5-9") && e.contains("1-6") && e.contains("7, 8, 9"), "{e}");
}

#[test]
fn one_frame_chunks_reuse_the_job_plan() {
    let dir = tempfile::tempdir().unwrap();
    let job = small_job(dir.path(), |_| {});
    for (frame, source) in [("4", "Computed"), ("2", "Cached")] {
        let o = kinetrace()
            .env("KINETRACE_LOG", "kinetrace_jobs=debug")
            .args(["render", job.to_str().unwrap(), "--frames", frame])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", stderr(&o));
        assert!(stderr(&o).contains(&format!("source={source}")), "frame {frame}: {}", stderr(&o));
    }
    assert!(dir.path().join("out/small.plan.json").is_file());
}

#[test]
fn sigterm_stops_at_a_tile_and_keeps_the_finished_frames() {
    let dir = tempfile::tempdir().unwrap();
    // Slow enough frames (about a second each here) that the signal lands mid-frame.
    let job = small_job(dir.path(), |j| {
        j["frames"] = "1-40".into();
        j["render"]["width"] = 160.into();
        j["render"]["height"] = 120.into();
        j["render"]["spp"] = 64.into();
    });
    let mut child = kinetrace()
        .args(["render", job.to_str().unwrap(), "--threads", "2"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
    let first = lines.next().expect("a progress line").unwrap();
    assert!(first.starts_with("kinetrace: frame 1 done (1/40)"), "{first}");
    let sent = Instant::now();
    let kill = std::process::Command::new("kill").args(["-TERM", &child.id().to_string()]).status().unwrap();
    assert!(kill.success());
    let status = child.wait().unwrap();
    let took = sent.elapsed();
    let mut err = String::new();
    std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut err).unwrap();
    assert_eq!(status.code(), Some(143), "{err}");
    assert!(took < Duration::from_secs(5), "took {took:?} to stop");
    assert!(err.contains("stopped by SIGTERM"), "{err}");

    let out = dir.path().join("out");
    let r = report(&out.join("small.report.json"));
    assert!(r["summary"]["interrupted"].as_str().unwrap().contains("stopped on request"), "{r}");
    let done = r["frames"].as_array().unwrap().len();
    assert!((1..40).contains(&done), "{done} frames finished");
    let names: Vec<String> =
        std::fs::read_dir(&out).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    assert!(!names.iter().any(|n| n.ends_with(".tmp")), "a temporary file was left: {names:?}");
    let exrs = names.iter().filter(|n| n.ends_with(".exr")).count();
    let records = names.iter().filter(|n| n.ends_with(".frame.json")).count();
    assert_eq!((exrs, records), (done, done), "only finished frames are on disk: {names:?}");

    // Starting again picks up where it stopped.
    let o = render(&job, &["--frames", "1-3"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let skipped = frames_of(&report(&out.join("small.report.1-3.json")), "frames_skipped");
    assert_eq!(skipped, (1..=done.min(3) as i64).collect::<Vec<_>>());
}
