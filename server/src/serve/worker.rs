//! The worker pool: dedicated OS threads (not the async runtime's) that take jobs from the
//! store by priority and submission order and run them through `jobs::run_job`, the very
//! function `kinetrace render` calls, so a served frame is the CLI's frame bit for bit.
//!
//! Render threads run at `--render-nice` (default 0, the HTTP side's priority): the HTTP side
//! is bounded instead by its thread count (`--http-threads`) and the per-client rate limit.
//! Measured on the 2-core box with 200 closed-loop pollers and 20 followers on the same machine:
//! at nice 10 the renderer kept 15 % of its unloaded frame rate (the pollers' own process
//! outranked it), at nice 0 52 % (`tests/load/serve_load.py`). A job can be canceled (its token is checked
//! between tiles) and given back at shutdown; the frames it finished stay finished, and the
//! next run skips them (the pipeline verifies their records).

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicI64, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::Duration;

use jobs::FrameReport;
use jobs::Outcome;
use jobs::{CancelToken, Progress, RunOptions};

use super::blobs::Blobs;
use super::job_end::JobEnd;
use super::job_files::{job_dir, materialize, strip_dir};
use super::metrics::Metrics;
use super::store::{JobRow, Store};

pub(crate) struct Shared {
    pub(crate) store: Arc<Store>,
    pub(crate) blobs: Arc<Blobs>,
    pub(crate) metrics: Arc<Metrics>,
    disk: Arc<super::lifecycle::DiskGuard>,
    pub(crate) data: PathBuf,
    pub(crate) threads_per_job: usize,
    pub(crate) render_nice: i32,
    /// Set at shutdown: take no new job, give running ones back.
    stopping: AtomicBool,
    wake: (Mutex<u64>, Condvar),
    running: Mutex<HashMap<String, CancelToken>>,
}

pub(crate) struct Pool {
    shared: Arc<Shared>,
    threads: Mutex<Vec<std::thread::JoinHandle<()>>>,
}

impl Pool {
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn start(
        store: Arc<Store>,
        blobs: Arc<Blobs>,
        metrics: Arc<Metrics>,
        disk: Arc<super::lifecycle::DiskGuard>,
        data: PathBuf,
        workers: usize,
        threads_per_job: usize,
        render_nice: i32,
    ) -> Pool {
        let shared = Arc::new(Shared {
            store,
            blobs,
            metrics,
            disk,
            data,
            threads_per_job,
            render_nice,
            stopping: AtomicBool::new(false),
            wake: (Mutex::new(0), Condvar::new()),
            running: Mutex::new(HashMap::new()),
        });
        let threads = (0..workers)
            .map(|i| {
                let s = shared.clone();
                std::thread::Builder::new()
                    .name(format!("kinetrace-worker-{i}"))
                    .spawn(move || worker_loop(&s))
                    .expect("the OS starts a worker thread")
            })
            .collect();
        Pool { shared, threads: Mutex::new(threads) }
    }

    /// A job was queued: wake an idle worker.
    pub(crate) fn notify(&self) {
        let (m, cv) = &self.shared.wake;
        *m.lock().unwrap_or_else(|e| e.into_inner()) += 1;
        cv.notify_all();
    }

    /// Fires the cancel token of a running job (its worker records the cancellation).
    pub(crate) fn cancel(&self, job_id: &str) -> bool {
        let running = self.shared.running.lock().unwrap_or_else(|e| e.into_inner());
        running.get(job_id).map(CancelToken::cancel).is_some()
    }

    /// Stops taking jobs, gives the running ones back (they stop at a tile boundary) and
    /// waits for the workers to end. Blocking: call from a blocking context.
    pub(crate) fn shutdown(&self) {
        self.shared.stopping.store(true, Ordering::SeqCst);
        for t in self.shared.running.lock().unwrap_or_else(|e| e.into_inner()).values() {
            t.cancel();
        }
        self.notify();
        let threads = std::mem::take(&mut *self.threads.lock().unwrap_or_else(|e| e.into_inner()));
        for t in threads {
            let _ = t.join();
        }
    }
}

/// Lowers this thread's priority; threads it starts (the render pool) inherit it (Linux
/// keeps a nice value per thread, and `setpriority(PRIO_PROCESS, 0, ..)` sets the caller's).
#[allow(unsafe_code)] // The workspace denies unsafe code; this libc call is the exception.
fn lower_priority(nice: i32) {
    if nice > 0 {
        // SAFETY: setpriority only reads its integer arguments.
        let rc = unsafe { libc::setpriority(libc::PRIO_PROCESS, 0, nice) };
        if rc != 0 {
            tracing::debug!("could not lower the render threads' priority: {}", std::io::Error::last_os_error());
        }
    }
}

fn worker_loop(s: &Arc<Shared>) {
    lower_priority(s.render_nice);
    // One render pool per worker for the service's life (its threads inherit the priority
    // just set), not one per job.
    let pool = match jobs::worker_pool(s.threads_per_job) {
        Ok(p) => Arc::new(p),
        Err(e) => {
            tracing::error!("a render worker cannot start its thread pool: {e}");
            return;
        }
    };
    loop {
        if s.stopping.load(Ordering::SeqCst) {
            return;
        }
        let seen = *s.wake.0.lock().unwrap_or_else(|e| e.into_inner());
        // A nearly full disk: take no job (the queue waits) until space comes back.
        if s.disk.check() {
            let (m, cv) = &s.wake;
            let guard = m.lock().unwrap_or_else(|e| e.into_inner());
            let _ = cv.wait_timeout(guard, Duration::from_secs(2));
            continue;
        }
        match s.store.claim_next() {
            Ok(Some(job)) => run_one(s, &pool, job),
            Ok(None) => {
                let (m, cv) = &s.wake;
                let guard = m.lock().unwrap_or_else(|e| e.into_inner());
                if *guard == seen && !s.stopping.load(Ordering::SeqCst) {
                    let _ = cv.wait_timeout(guard, Duration::from_secs(2));
                }
            }
            Err(e) => {
                tracing::error!("cannot take a job from the queue: {e}");
                std::thread::sleep(Duration::from_secs(1));
            }
        }
    }
}

/// Records each frame in the store as the pipeline starts and finishes it.
struct StoreProgress<'a> {
    s: &'a Shared,
    job_id: &'a str,
    out_dir: PathBuf,
    done: AtomicI64,
    total: AtomicI64,
    /// The frame being rendered (for a render failure's frame).
    current: AtomicI64,
}

/// Records one finished frame: its files go into the blob store (linked, so the output
/// folder keeps them), its row and events into the database, its timings into the metrics.
/// `progress` is (frames done, frames in the run) for the event. Shared by the local
/// workers and the Slurm executor.
#[allow(clippy::too_many_arguments)]
pub(crate) fn record_frame(
    store: &Store,
    blobs: &Blobs,
    metrics: &Metrics,
    job_id: &str,
    out_dir: &Path,
    f: &FrameReport,
    skipped: bool,
    progress: (i64, i64),
) {
    let adopt = |name: &str| match blobs.adopt(&out_dir.join(name)) {
        Ok(sha) => Some(sha),
        Err(e) => {
            tracing::error!("job {job_id}: cannot store {name}: {e}");
            None
        }
    };
    let exr = adopt(&f.exr).unwrap_or_default();
    let png = f.png.as_deref().and_then(adopt);
    let checks_png = f.checks_png.as_deref().and_then(adopt);
    let checks = serde_json::to_value(&f.checks).unwrap_or_default();
    let timings = serde_json::to_value(f.timings_ms).unwrap_or_default();
    let recorded = retry_store(&format!("job {job_id}: recording frame {}", f.frame), RECORD_TRIES, || {
        let pngs = (png.as_deref(), checks_png.as_deref());
        store.frame_done(job_id, f.frame, f.passed, &checks, &timings, skipped, &exr, pngs.0, pngs.1, progress)
    });
    if let Err(e) = recorded {
        // The frame's record is on disk: the job's next run skips it and records it then.
        tracing::error!("job {job_id}: cannot record frame {}: {e}", f.frame);
    }
    if skipped {
        metrics.frames_skipped.inc();
    } else {
        metrics.frame_rendered(f);
    }
}

impl StoreProgress<'_> {
    fn record(&self, f: &FrameReport, skipped: bool) {
        let done = self.done.fetch_add(1, Ordering::SeqCst) + 1;
        let total = self.total.load(Ordering::SeqCst);
        let s = self.s;
        record_frame(&s.store, &s.blobs, &s.metrics, self.job_id, &self.out_dir, f, skipped, (done, total));
    }
}

impl Progress for StoreProgress<'_> {
    fn start(&self, total_frames: usize) {
        self.total.store(total_frames as i64, Ordering::SeqCst);
    }

    /// The frame the pipeline starts is the one `running` (and the one a failure names).
    fn frame_started(&self, frame: i64) {
        self.current.store(frame, Ordering::SeqCst);
        let _ = self.s.store.frame_running(self.job_id, frame);
    }

    fn frame_done(&self, f: &FrameReport) {
        self.record(f, false);
    }

    fn frame_skipped(&self, f: &FrameReport) {
        self.record(f, true);
    }
}

fn run_one(s: &Arc<Shared>, pool: &Arc<jobs::ThreadPool>, job: JobRow) {
    let token = CancelToken::new();
    s.running.lock().unwrap_or_else(|e| e.into_inner()).insert(job.id.clone(), token.clone());
    // A cancel that arrived between the claim and now.
    if s.stopping.load(Ordering::SeqCst) || s.store.cancel_requested(&job.id).unwrap_or(false) {
        token.cancel();
    }
    tracing::info!("job {} ({}): running", job.id, job.name);
    let end = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| run_job(s, pool, &job, &token)))
        .unwrap_or_else(|_| JobEnd::failed("internal error: the render panicked", None));
    s.running.lock().unwrap_or_else(|e| e.into_inner()).remove(&job.id);
    tracing::info!(
        "job {} ({}): {}{}",
        job.id,
        job.name,
        end.state(),
        end.error().map_or(String::new(), |e| format!(": {e}"))
    );
    // A job whose end is not recorded would stay `running` with no worker on it: keep trying
    // (a full disk refuses SQLite's writes until space is freed) until it is recorded or the
    // server stops, in which case the next start requeues it.
    let what = format!("job {}: recording its end", job.id);
    let recorded = retry_store(&what, u32::MAX, || {
        if s.stopping.load(Ordering::SeqCst) {
            // Stopping: give it back instead; `recover` at the next start requeues it anyway.
            return JobEnd::Requeued.record(&s.store, &job.id);
        }
        end.record(&s.store, &job.id)
    });
    if let Err(e) = recorded {
        tracing::error!("job {}: cannot record its end: {e}", job.id);
    }
}

/// Tries of a frame's record before it is left to the next run.
const RECORD_TRIES: u32 = 5;

/// Runs a store change until it succeeds, up to `tries` times, waiting 0.5 s, 1 s, 2 s, ...
/// (at most 30 s) between tries.
fn retry_store<T>(what: &str, tries: u32, mut f: impl FnMut() -> super::store::Result<T>) -> super::store::Result<T> {
    let mut wait = Duration::from_millis(500);
    let mut attempt = 1;
    loop {
        match f() {
            Ok(v) => return Ok(v),
            Err(e) if attempt >= tries => return Err(e),
            Err(e) => {
                if attempt == 1 {
                    tracing::warn!("{what}: {e}; trying again");
                }
                std::thread::sleep(wait);
                wait = (wait * 2).min(Duration::from_secs(30));
                attempt += 1;
            }
        }
    }
}

/// Whether `e` comes from a full disk (ENOSPC, or SQLite's "database or disk is full").
fn is_disk_full(e: &(dyn std::error::Error + 'static)) -> bool {
    let mut cur = Some(e);
    while let Some(err) = cur {
        if let Some(io) = err.downcast_ref::<std::io::Error>()
            && io.kind() == std::io::ErrorKind::StorageFull
        {
            return true;
        }
        let text = err.to_string();
        if text.contains("No space left on device") || text.contains("disk is full") {
            return true;
        }
        cur = err.source();
    }
    false
}

fn run_job(s: &Arc<Shared>, pool: &Arc<jobs::ThreadPool>, job: &JobRow, token: &CancelToken) -> JobEnd {
    let spec_path = match materialize(&s.blobs, &s.data, job) {
        Ok(p) => p,
        Err(e) if is_disk_full(&e) => {
            s.disk.full_hit();
            return JobEnd::Requeued;
        }
        Err(e) => return JobEnd::failed(format!("cannot lay out the job's files: {e}"), None),
    };
    let loaded = match super::input_policy::load_checked(&spec_path) {
        Ok(l) => l,
        Err(e) => return JobEnd::bad_input(strip_dir(&e.to_string(), &spec_path)),
    };
    let out_dir = job_dir(&s.data, &job.id).join("out");
    let progress = StoreProgress {
        s,
        job_id: &job.id,
        out_dir: out_dir.clone(),
        done: AtomicI64::new(0),
        total: AtomicI64::new(0),
        current: AtomicI64::new(i64::MIN),
    };
    let opts = RunOptions {
        out_dir: Some(out_dir),
        pool: Some(Arc::clone(pool)),
        cancel: Some(token.clone()),
        ..Default::default()
    };
    let error = match jobs::run_job(&loaded, &opts, &progress) {
        Ok(report) => return JobEnd::rendered(&report.summary.frames_failed),
        Err(e) => e,
    };
    match Outcome::of_error(&error) {
        // Stopped by the server's own shutdown: back to the queue, not the client's cancel.
        Outcome::Stopped { .. } if s.stopping.load(Ordering::SeqCst) => JobEnd::Requeued,
        Outcome::Stopped { .. } => JobEnd::canceled(),
        // A full disk is a state of the server, not the job's fault: the job goes back to the
        // queue (its finished frames stay), and workers wait for space before taking work.
        _ if is_disk_full(&error) => {
            tracing::warn!("job {}: the disk is full; the job goes back to the queue", job.id);
            s.disk.full_hit();
            JobEnd::Requeued
        }
        Outcome::BadInput => JobEnd::bad_input(strip_dir(&error.to_string(), &spec_path)),
        _ => {
            let frame = progress.current.load(Ordering::SeqCst);
            JobEnd::failed(strip_dir(&error.to_string(), &spec_path), (frame != i64::MIN).then_some(frame))
        }
    }
}
