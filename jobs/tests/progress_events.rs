//! What a run tells its `Progress`: `start`, then for each frame in order either
//! `frame_skipped` (finished by an earlier run) or `frame_started` followed by `frame_done`,
//! so a channel knows which frame is rendering without guessing.

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use kinetrace_jobs::{FrameReport, Progress, RunOptions, load_spec, parse_spec, run_job};

fn example() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/leg_walk")
}

/// Every call, in order, written as `start 4`, `started 3`, `done 3`, `skipped 1`.
#[derive(Default)]
struct Recorder(Mutex<Vec<String>>);

impl Recorder {
    fn push(&self, s: String) {
        self.0.lock().unwrap().push(s);
    }
}

impl Progress for Recorder {
    fn start(&self, total: usize) {
        self.push(format!("start {total}"));
    }
    fn frame_started(&self, frame: i64) {
        self.push(format!("started {frame}"));
    }
    fn frame_done(&self, f: &FrameReport) {
        self.push(format!("done {}", f.frame));
    }
    fn frame_skipped(&self, f: &FrameReport) {
        self.push(format!("skipped {}", f.frame));
    }
}

fn run(out: &Path, frames: Option<&str>) -> Vec<String> {
    let mut job: serde_json::Value =
        serde_json::from_slice(&std::fs::read(example().join("leg_walk.job.json")).unwrap()).unwrap();
    job["frames"] = "1-4".into();
    job["render"]["width"] = 24.into();
    job["render"]["height"] = 16.into();
    job["render"]["spp"] = 1.into();
    job["output"] = serde_json::json!({"dir": out.to_string_lossy(), "png": false});
    let (spec, _) = parse_spec(&job.to_string(), "job").unwrap();
    let job = load_spec(spec, None, example()).unwrap();
    let frames = frames.map(|f| kinetrace_jobs::FrameSet::parse(f).unwrap());
    let progress = Recorder::default();
    run_job(&job, &RunOptions { frames, threads: Some(1), ..Default::default() }, &progress).unwrap();
    progress.0.into_inner().unwrap()
}

#[test]
fn each_rendered_frame_is_announced_before_it_is_done_and_skipped_ones_never() {
    let dir = tempfile::tempdir().unwrap();
    // Frames 2-3 first; then the whole job, which skips them.
    assert_eq!(run(dir.path(), Some("2-3")), ["start 2", "started 2", "done 2", "started 3", "done 3"]);
    assert_eq!(
        run(dir.path(), None),
        ["start 4", "started 1", "done 1", "skipped 2", "skipped 3", "started 4", "done 4"]
    );
}
