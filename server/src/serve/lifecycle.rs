//! A job's life after it is done, and the disk the service lives on.
//!
//! * `DELETE /v1/jobs/{id}` removes a job: a running one is canceled first; its rows, events,
//!   output folder and the blobs no other job references go.
//! * The collector ([`collect_periodically`], and `kinetrace serve gc` by hand) deletes
//!   finished jobs past `--retention`, then, while the data folder is over `--max-disk`, the
//!   oldest finished ones; queued and running jobs are never collected. It also removes blobs
//!   nothing references (a refused or broken-off upload's), once they are older than a grace
//!   period, so an upload in progress is never swept.
//! * [`DiskGuard`]: below `--min-free-mb` free on the data folder's file system, submissions
//!   get `507`, workers take no job (the queue waits) and `/healthz` says `degraded`; the
//!   service carries on when space comes back.

use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, SystemTime};

use axum::Json;
use axum::extract::{Path as UrlPath, State};
use axum::http::StatusCode;
use serde::Serialize;
use utoipa::ToSchema;

use super::App;
use super::api_error::{ApiError, ApiResult};
use super::blobs::Blobs;
use super::job_end::JobEnd;
use super::job_files::job_dir;
use super::store::Store;

/// Blobs younger than this are never swept: they may belong to a submission being stored.
const SWEEP_GRACE: Duration = Duration::from_secs(15 * 60);

/// How long `DELETE` waits for a running job to stop after canceling it.
const STOP_WAIT: Duration = Duration::from_secs(30);

/// The rate limiters' "forget idle clients" calls, run by the collector (tower_governor keeps
/// a state per client address until told to drop the idle ones).
pub(crate) static RATE_LIMITERS: Mutex<Vec<Box<dyn Fn() + Send>>> = Mutex::new(Vec::new());

/// Free space on the data folder's file system, against the configured minimum.
pub(crate) struct DiskGuard {
    path: PathBuf,
    min_free: u64,
    low: AtomicBool,
    free: AtomicU64,
    /// Until when to report low whatever `statvfs` says: a write failed for want of space
    /// (the free space can be above the minimum and still too little for a frame).
    paused_until: Mutex<Option<std::time::Instant>>,
}

/// How long a write that hit a full disk pauses the workers.
const FULL_DISK_PAUSE: Duration = Duration::from_secs(30);

impl DiskGuard {
    pub(crate) fn new(path: &Path, min_free: u64) -> DiskGuard {
        let g = DiskGuard {
            path: path.to_path_buf(),
            min_free,
            low: AtomicBool::new(false),
            free: AtomicU64::new(0),
            paused_until: Mutex::new(None),
        };
        g.check();
        g
    }

    /// Asks the file system (one `statvfs`) and says whether space is below the minimum.
    pub(crate) fn check(&self) -> bool {
        let free = fs4::available_space(&self.path).unwrap_or(u64::MAX);
        self.free.store(free, Ordering::Relaxed);
        let paused =
            self.paused_until.lock().unwrap_or_else(|e| e.into_inner()).is_some_and(|t| std::time::Instant::now() < t);
        let low = free < self.min_free || paused;
        let was = self.low.swap(low, Ordering::Relaxed);
        if low && !was {
            tracing::warn!(
                "disk: {} MB free, below --min-free-mb {}: submissions are refused and no new job starts",
                free >> 20,
                self.min_free >> 20
            );
        } else if was && !low {
            tracing::info!("disk: {} MB free again: the service carries on", free >> 20);
        }
        low
    }

    /// A write failed with ENOSPC: report low for a while, so workers do not take the job
    /// straight back.
    pub(crate) fn full_hit(&self) {
        *self.paused_until.lock().unwrap_or_else(|e| e.into_inner()) =
            Some(std::time::Instant::now() + FULL_DISK_PAUSE);
        self.check();
    }

    /// Why the service cannot take work now, or `None`.
    pub(crate) fn problem(&self) -> Option<String> {
        self.check().then(|| {
            format!(
                "the server's disk is nearly full ({} MB free, below --min-free-mb {})",
                self.free.load(Ordering::Relaxed) >> 20,
                self.min_free >> 20
            )
        })
    }
}

/// What `DELETE /v1/jobs/{id}` did.
#[derive(Debug, Serialize, ToSchema)]
pub(crate) struct Deleted {
    pub(crate) id: String,
    /// Blobs (uploads, frames) that no other job used, removed with the job.
    pub(crate) blobs_removed: usize,
    /// Bytes those blobs and the job's folder held.
    pub(crate) bytes_freed: u64,
}

/// Delete a job: its frames, report, events and the files no other job uses. A queued or
/// running job is canceled first.
#[utoipa::path(delete, path = "/v1/jobs/{id}", tag = "jobs", params(("id" = String, Path)),
    responses((status = 200, body = Deleted), (status = 404, body = ApiError),
        (status = 409, description = "the job did not stop in time after its cancel", body = ApiError)),
    security(("bearer" = [])))]
pub(crate) async fn delete(State(app): State<Arc<App>>, UrlPath(id): UrlPath<String>) -> ApiResult<Json<Deleted>> {
    let Some(job) = app.db(move |s| s.job(&id)).await? else {
        return Err(ApiError::not_found_job());
    };
    if matches!(job.state.as_str(), "queued" | "running") {
        let id = job.id.clone();
        let state = app.db(move |s| s.request_cancel(&id)).await?;
        if state.as_deref() == Some("running") && !app.pool.cancel(&job.id) {
            // Running in the database, but no worker has it (its end could not be recorded):
            // nothing will stop it, so record the cancel here.
            let id = job.id.clone();
            app.db(move |s| JobEnd::canceled().record(s, &id)).await?;
        }
        let deadline = tokio::time::Instant::now() + STOP_WAIT;
        loop {
            let id = job.id.clone();
            let state = app.db(move |s| s.job(&id)).await?.map(|j| j.state);
            if state.as_deref() != Some("running") {
                break;
            }
            if tokio::time::Instant::now() > deadline {
                return Err(ApiError::new(
                    StatusCode::CONFLICT,
                    "the job was canceled but has not stopped yet; delete it again in a moment",
                ));
            }
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
    }
    let a = app.clone();
    let id = job.id.clone();
    let deleted = tokio::task::spawn_blocking(move || delete_job(&a.store, &a.blobs, &a.config.data, &id))
        .await
        .map_err(ApiError::internal)?
        .map_err(ApiError::internal)?;
    app.views.forget(&job.id);
    tracing::info!("job {} ({}): deleted, {} bytes freed", job.id, job.name, deleted.bytes_freed);
    Ok(Json(deleted))
}

/// Removes a finished job from the store and the disk. Blocking.
fn delete_job(store: &Store, blobs: &Blobs, data: &Path, id: &str) -> Result<Deleted, GcError> {
    let dir = job_dir(data, id);
    let candidates = store.delete_job(id)?;
    let mut bytes_freed = remove_tree(&dir).map_err(|e| GcError::Io(dir.clone(), e))?;
    let referenced = store.referenced_blobs()?;
    let mut blobs_removed = 0;
    for sha in candidates.iter().filter(|s| !referenced.contains(*s)) {
        if let Some(n) = blobs.remove(sha) {
            blobs_removed += 1;
            bytes_freed += n;
        }
    }
    Ok(Deleted { id: id.to_string(), blobs_removed, bytes_freed })
}

#[derive(Debug, thiserror::Error)]
pub(crate) enum GcError {
    #[error(transparent)]
    Store(#[from] super::store::StoreError),
    #[error("{0}: {1}")]
    Io(PathBuf, #[source] std::io::Error),
}

/// Removes `dir` and everything under it; returns the bytes that freed: files whose last link
/// went (an output that is also a blob is freed when the blob goes).
fn remove_tree(dir: &Path) -> std::io::Result<u64> {
    use std::os::unix::fs::MetadataExt;
    let mut freed = 0;
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let entries = match std::fs::read_dir(&d) {
            Ok(e) => e,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => continue,
            Err(e) => return Err(e),
        };
        for e in entries.flatten() {
            let m = e.path().symlink_metadata()?;
            if m.is_dir() {
                stack.push(e.path());
            } else {
                if m.nlink() <= 1 {
                    freed += m.blocks() * 512;
                }
                std::fs::remove_file(e.path())?;
            }
        }
    }
    match std::fs::remove_dir_all(dir) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(e),
        _ => Ok(freed),
    }
}

/// Bytes of the files under `dir`, each inode once (outputs are hard links of blobs).
fn folder_usage(dir: &Path, seen: &mut HashSet<(u64, u64)>) -> u64 {
    use std::os::unix::fs::MetadataExt;
    let mut total = 0;
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&d) else { continue };
        for e in entries.flatten() {
            let Ok(m) = e.metadata() else { continue };
            if m.is_dir() {
                stack.push(e.path());
            } else if seen.insert((m.dev(), m.ino())) {
                total += m.blocks() * 512;
            }
        }
    }
    total
}

/// What the collector deletes, and why.
#[derive(Debug, Default, Serialize)]
pub(crate) struct GcPlan {
    /// The data folder's size before (each file once), bytes.
    pub(crate) usage_bytes: u64,
    pub(crate) jobs: Vec<GcJob>,
}

/// One finished job the collector deletes.
#[derive(Debug, Serialize)]
pub(crate) struct GcJob {
    pub(crate) id: String,
    pub(crate) name: String,
    pub(crate) state: String,
    pub(crate) finished_at: f64,
    /// Bytes under its folder (its outputs and uploads).
    pub(crate) bytes: u64,
    /// `retention` or `max_disk`.
    pub(crate) reason: &'static str,
}

/// The collector's plan: finished jobs past the retention, then oldest finished jobs while
/// the folder is over the disk budget. Blocking.
pub(crate) fn plan(store: &Store, data: &Path, lifecycle: &super::Lifecycle) -> Result<GcPlan, GcError> {
    let usage = folder_usage(data, &mut HashSet::new());
    let finished = store.finished_jobs()?;
    let now = super::store::now();
    let mut out = GcPlan { usage_bytes: usage, jobs: Vec::new() };
    let mut projected = usage;
    for (id, name, state, finished_at) in finished {
        let expired = lifecycle.retention.is_some_and(|r| finished_at < now - r.as_secs_f64());
        let over = lifecycle.max_disk_bytes.is_some_and(|m| projected > m);
        if !(expired || over) {
            continue;
        }
        let bytes = folder_usage(&job_dir(data, &id), &mut HashSet::new());
        projected = projected.saturating_sub(bytes);
        out.jobs.push(GcJob {
            id,
            name,
            state,
            finished_at,
            bytes,
            reason: if expired { "retention" } else { "max_disk" },
        });
    }
    Ok(out)
}

/// Carries out a plan, then sweeps the blobs nothing references. Returns the bytes freed.
/// Blocking.
pub(crate) fn collect(store: &Store, blobs: &Blobs, data: &Path, plan: &GcPlan) -> Result<u64, GcError> {
    let mut freed = 0;
    for j in &plan.jobs {
        freed += delete_job(store, blobs, data, &j.id)?.bytes_freed;
        tracing::info!("collected job {} ({}, {}): {}", j.id, j.name, j.state, j.reason);
    }
    let referenced = store.referenced_blobs()?;
    let cutoff = SystemTime::now() - SWEEP_GRACE;
    for (sha, modified) in blobs.list() {
        if modified < cutoff && !referenced.contains(&sha) {
            freed += blobs.remove(&sha).unwrap_or(0);
        }
    }
    Ok(freed)
}

/// The service's collector: every `--gc-interval`, the plan and its collection (off the async
/// threads), a look at the free space, and the rate limiter's idle clients dropped.
pub(crate) async fn collect_periodically(app: Arc<App>) {
    let mut tick = tokio::time::interval(app.config.lifecycle.gc_interval);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let mut stop = app.stop_rx.clone();
    loop {
        tokio::select! {
            _ = tick.tick() => {}
            _ = stop.changed() => return,
        }
        let a = app.clone();
        let r = tokio::task::spawn_blocking(move || -> Result<u64, GcError> {
            let p = plan(&a.store, &a.config.data, &a.config.lifecycle)?;
            let freed = collect(&a.store, &a.blobs, &a.config.data, &p)?;
            for j in &p.jobs {
                a.views.forget(&j.id);
            }
            a.disk.check();
            for f in RATE_LIMITERS.lock().unwrap_or_else(|e| e.into_inner()).iter() {
                f();
            }
            Ok(freed)
        })
        .await;
        match r {
            Ok(Ok(0)) => {}
            Ok(Ok(freed)) => {
                tracing::info!("collector: {freed} bytes freed");
                app.pool.notify();
            }
            Ok(Err(e)) => tracing::error!("collector: {e}"),
            Err(e) => tracing::error!("collector: {e}"),
        }
    }
}
