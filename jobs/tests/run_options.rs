//! The facade's promises about running: a job runs on the pool it is given (a service keeps
//! one for all its jobs), and a spec made in memory is validated when it is loaded, so
//! nothing reaches the pipeline that `parse_spec` would refuse.

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use kinetrace_jobs::{FrameReport, JobSpec, Progress, RunOptions, load_spec, parse_spec, run_job};

fn example() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/leg_walk")
}

/// The example job, two tiny frames into `out`.
fn small_spec(out: &Path) -> JobSpec {
    let mut job: serde_json::Value =
        serde_json::from_slice(&std::fs::read(example().join("leg_walk.job.json")).unwrap()).unwrap();
    job["frames"] = "1-2".into();
    job["render"]["width"] = 16.into();
    job["render"]["height"] = 12.into();
    job["render"]["spp"] = 1.into();
    job["output"] = serde_json::json!({"dir": out.to_string_lossy(), "png": false});
    parse_spec(&job.to_string(), "job").unwrap().0
}

/// The names of the threads the frames were reported from.
#[derive(Default)]
struct Threads(Mutex<Vec<String>>);

impl Progress for Threads {
    fn frame_done(&self, _: &FrameReport) {
        let name = std::thread::current().name().unwrap_or("unnamed").to_string();
        self.0.lock().unwrap().push(name);
    }
}

#[test]
fn a_job_runs_on_the_pool_it_is_given() {
    let dir = tempfile::tempdir().unwrap();
    let job = load_spec(small_spec(dir.path()), None, example()).unwrap();
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).thread_name(|i| format!("given-{i}")).build().unwrap();
    let opts = RunOptions { pool: Some(Arc::new(pool)), ..Default::default() };
    let threads = Threads::default();
    let report = run_job(&job, &opts, &threads).unwrap();
    assert_eq!(report.summary.frames_rendered, 2);
    assert_eq!(threads.0.into_inner().unwrap(), ["given-0", "given-0"]);

    // Without a pool the run makes its own (whose threads are not ours).
    let opts = RunOptions { threads: Some(1), force: true, ..Default::default() };
    let threads = Threads::default();
    run_job(&job, &opts, &threads).unwrap();
    assert!(threads.0.into_inner().unwrap().iter().all(|n| !n.starts_with("given")));
}

#[test]
fn a_thread_count_that_contradicts_the_pool_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let job = load_spec(small_spec(dir.path()), None, example()).unwrap();
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let opts = RunOptions { pool: Some(Arc::new(pool)), threads: Some(4), ..Default::default() };
    let e = run_job(&job, &opts, &kinetrace_jobs::NoProgress).unwrap_err().to_string();
    assert!(e.contains("threads") && e.contains("1 threads"), "{e}");
}

#[test]
fn a_spec_made_in_memory_is_validated_when_loaded() {
    let dir = tempfile::tempdir().unwrap();
    let mut spec = small_spec(dir.path());
    spec.render.spp = 0;
    let e = load_spec(spec, None, example()).unwrap_err().to_string();
    assert!(e.contains("render.spp"), "{e}");
    let mut spec = small_spec(dir.path());
    spec.name = "../escape".into();
    let e = load_spec(spec, Some("made.json".into()), example()).unwrap_err().to_string();
    assert!(e.contains("made.json") && e.contains("name"), "{e}");
}
