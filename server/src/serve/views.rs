//! The job view (`GET /v1/jobs/{id}`) and its cache.
//!
//! A job view is small whatever the job's length: counts of frames by state, the states as
//! runs of consecutive frames, progress, timings and the exit code. The frames themselves,
//! with their check results, are paged (`GET /v1/jobs/{id}/frames`).
//!
//! Views are cached in memory, keyed by the job's version (its newest event id, which the
//! store keeps in memory and moves in the transaction that changes the job). A poll of an
//! unchanged job costs a hash-map lookup and no database read; a view is rebuilt once per
//! change however many clients ask (one rebuild at a time, the others wait for it and take
//! its result). Each view carries a strong ETag, the start of the sha256 of its JSON, so a
//! client sending `If-None-Match` gets `304 Not Modified` with no body.

use std::collections::HashMap;
use std::sync::{Arc, Mutex};

use axum::body::Bytes;
use serde::Serialize;
use sha2::{Digest, Sha256};
use utoipa::ToSchema;

use super::store::{FrameCounts, JobRow, Store, StoreError};

/// A job as the API shows it.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub(crate) struct JobView {
    pub(crate) id: String,
    pub(crate) name: String,
    /// queued, running, completed, failed or canceled.
    #[schema(value_type = super::api_error::JobStateName)]
    pub(crate) state: String,
    /// 0 to 100; higher runs first, then submission order.
    pub(crate) priority: i64,
    /// Finished frames over all frames, 0 to 1.
    pub(crate) progress: f64,
    pub(crate) frames: FrameCounts,
    /// The frames' states as runs of consecutive frames of the job, in frame order
    /// (`[{"first": 1, "last": 40, "count": 40, "state": "done"}, ...]`). The frames with
    /// their check results: `GET /v1/jobs/{id}/frames`.
    pub(crate) frame_states: Vec<FrameSpan>,
    /// The exit code `kinetrace render` would give (`jobs::outcome`): 0 ok, 2 bad input, 3 a
    /// check failed, 1 other, 143 canceled (as `render` stopped by SIGTERM).
    pub(crate) exit_code: Option<i64>,
    pub(crate) error: Option<String>,
    /// Unix times in seconds.
    pub(crate) created_at: f64,
    pub(crate) started_at: Option<f64>,
    pub(crate) finished_at: Option<f64>,
    /// When the job last changed (its newest event), Unix seconds.
    pub(crate) updated_at: f64,
    /// Seconds from start to finish; while the job runs, from start to its last change
    /// (`updated_at`), so the view stays the same until the job changes.
    pub(crate) elapsed_seconds: Option<f64>,
    /// How many times a worker took the job (restarts and retries count).
    pub(crate) attempts: i64,
    /// Uploaded files: relative path -> sha256.
    pub(crate) files: std::collections::BTreeMap<String, String>,
    /// The farm job rendering it, while it runs on one (`--executor slurm`).
    pub(crate) farm: Option<super::farm_runs::FarmRun>,
    /// The job's version: the id of its newest event (it moves with every change).
    pub(crate) version: i64,
    /// What loading the job warned of: retargeting (joints the clip leaves undriven,
    /// proportions), frames past the clip's end, a rig without a skin (the deformation checks
    /// then have nothing to judge). The run's report adds its own (camera, rest pose).
    pub(crate) warnings: Vec<String>,
    /// The motion checks' plots (`GET /v1/jobs/{id}/motion.html`), once the job has started.
    pub(crate) motion_report: Option<String>,
}

/// A run of consecutive frames of a job in one state.
#[derive(Debug, Clone, PartialEq, Serialize, ToSchema)]
pub(crate) struct FrameSpan {
    pub(crate) first: i64,
    pub(crate) last: i64,
    /// Frames in the run (a job with a frame step has fewer than `last - first + 1`).
    pub(crate) count: i64,
    /// queued, running, done, failed or canceled.
    #[schema(value_type = super::api_error::FrameStateName)]
    pub(crate) state: String,
}

/// Builds a job's view from the database.
pub(crate) fn build(store: &Store, j: JobRow, version: i64) -> Result<JobView, StoreError> {
    let frames = store.frame_counts(&j.id)?;
    let spans = store
        .frame_state_runs(&j.id)?
        .into_iter()
        .map(|(first, last, count, state)| FrameSpan { first, last, count, state })
        .collect();
    let updated_at = store.event_time(version)?.unwrap_or(j.created_at);
    let farm = store.farm_run(&j.id)?;
    let progress = if frames.total > 0 { frames.done as f64 / frames.total as f64 } else { 0.0 };
    let elapsed = j.started_at.map(|s| (j.finished_at.unwrap_or(updated_at) - s).max(0.0));
    let motion_report = j.started_at.is_some().then(|| format!("/v1/jobs/{}/motion.html", j.id));
    Ok(JobView {
        motion_report,
        id: j.id,
        name: j.name,
        state: j.state,
        priority: j.priority,
        progress,
        frames,
        frame_states: spans,
        exit_code: j.exit_code,
        error: j.error,
        created_at: j.created_at,
        started_at: j.started_at,
        finished_at: j.finished_at,
        updated_at,
        elapsed_seconds: elapsed,
        attempts: j.attempts,
        files: j.files,
        farm,
        version,
        warnings: j.warnings,
    })
}

/// A built view: the view, its JSON and the JSON's ETag.
#[derive(Debug)]
pub(crate) struct CachedView {
    pub(crate) version: i64,
    pub(crate) view: JobView,
    pub(crate) body: Bytes,
    /// Quoted, as the header carries it: `"3f2a..."`.
    pub(crate) etag: String,
}

impl CachedView {
    fn new(view: JobView) -> CachedView {
        let body = serde_json::to_vec(&view).expect("a job view serialises");
        let digest = Sha256::digest(&body);
        let etag = format!("\"{}\"", digest[..12].iter().map(|b| format!("{b:02x}")).collect::<String>());
        CachedView { version: view.version, view, body: Bytes::from(body), etag }
    }

    /// Whether an `If-None-Match` header value names this view (a list, or `*`; weak
    /// validators compare by their opaque part, as RFC 9110 13.1.2 says for GET).
    pub(crate) fn matches(&self, if_none_match: &str) -> bool {
        if_none_match.split(',').map(str::trim).any(|t| t == "*" || t.trim_start_matches("W/") == self.etag)
    }
}

/// Views kept at most (a few KiB each).
const MAX_CACHED_VIEWS: usize = 4096;

#[derive(Default)]
pub(crate) struct ViewCache {
    views: Mutex<HashMap<String, Arc<CachedView>>>,
    /// Held while a view is rebuilt, so that 200 clients asking at once after a change cause
    /// one rebuild, not 200.
    rebuilding: tokio::sync::Mutex<()>,
}

impl ViewCache {
    fn current(&self, id: &str, version: i64) -> Option<Arc<CachedView>> {
        self.views.lock().unwrap_or_else(|e| e.into_inner()).get(id).filter(|v| v.version == version).cloned()
    }

    /// The job's current view, from the cache or rebuilt; `None` when there is no such job.
    pub(crate) async fn get(&self, store: &Arc<Store>, id: &str) -> Result<Option<Arc<CachedView>>, StoreError> {
        let Some(version) = store.job_version(id) else { return Ok(None) };
        if let Some(v) = self.current(id, version) {
            return Ok(Some(v));
        }
        let _one_at_a_time = self.rebuilding.lock().await;
        // The version may have moved while we waited; another request may have built it.
        let Some(version) = store.job_version(id) else { return Ok(None) };
        if let Some(v) = self.current(id, version) {
            return Ok(Some(v));
        }
        let (s, key) = (store.clone(), id.to_string());
        let built = tokio::task::spawn_blocking(move || -> Result<Option<CachedView>, StoreError> {
            let Some(job) = s.job(&key)? else { return Ok(None) };
            Ok(Some(CachedView::new(build(&s, job, version)?)))
        })
        .await
        .unwrap_or_else(|e| Err(StoreError::Task(e.to_string())))?;
        let Some(built) = built.map(Arc::new) else { return Ok(None) };
        let mut views = self.views.lock().unwrap_or_else(|e| e.into_inner());
        // Bounded: past the limit the cache starts over (views rebuild on their next request).
        if views.len() >= MAX_CACHED_VIEWS && !views.contains_key(id) {
            views.clear();
        }
        views.insert(id.to_string(), built.clone());
        Ok(Some(built))
    }

    /// Drops a deleted job's view.
    pub(crate) fn forget(&self, id: &str) {
        self.views.lock().unwrap_or_else(|e| e.into_inner()).remove(id);
    }

    /// Views of a page of jobs (the list endpoint), each from the cache when current.
    pub(crate) async fn get_many(
        &self,
        store: &Arc<Store>,
        ids: &[String],
    ) -> Result<Vec<Arc<CachedView>>, StoreError> {
        let mut out = Vec::with_capacity(ids.len());
        for id in ids {
            if let Some(v) = self.get(store, id).await? {
                out.push(v);
            }
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::serve::store::NewJob;

    #[tokio::test]
    async fn the_cached_view_is_rebuilt_when_the_job_changes_and_only_then() {
        let dir = tempfile::tempdir().unwrap();
        let store = Arc::new(Store::open(dir.path()).unwrap());
        let files = Default::default();
        let new = NewJob {
            id: "a",
            name: "j",
            priority: 50,
            spec: "{}",
            files: &files,
            idempotency_key: None,
            request_sha256: "",
            warnings: &[],
            frames: &[1, 2, 3],
        };
        store.insert_job(&new, 100).unwrap();
        let cache = ViewCache::default();
        let v1 = cache.get(&store, "a").await.unwrap().unwrap();
        assert_eq!(v1.view.state, "queued");
        assert_eq!(v1.view.frame_states.len(), 1);
        let again = cache.get(&store, "a").await.unwrap().unwrap();
        assert!(Arc::ptr_eq(&v1, &again), "an unchanged job is served from the cache");
        assert!(v1.matches(&v1.etag) && v1.matches(&format!("W/{}, \"x\"", v1.etag)) && v1.matches("*"));

        store.claim_next().unwrap().unwrap();
        store.frame_running("a", 1).unwrap();
        let v2 = cache.get(&store, "a").await.unwrap().unwrap();
        assert!(v2.version > v1.version);
        assert_ne!(v2.etag, v1.etag);
        assert!(!v2.matches(&v1.etag));
        assert_eq!(v2.view.state, "running");
        assert_eq!(v2.view.frames.running, 1);
        let v = serde_json::json!([]);
        store.frame_done("a", 1, true, &v, &v, false, "00", None, None, (1, 3)).unwrap();
        let v3 = cache.get(&store, "a").await.unwrap().unwrap();
        assert_eq!(v3.view.frames.done, 1);
        let states: Vec<(i64, &str)> = v3.view.frame_states.iter().map(|s| (s.first, s.state.as_str())).collect();
        assert_eq!(states, [(1, "done"), (2, "queued")]);
        assert!((v3.view.progress - 1.0 / 3.0).abs() < 1e-12);
        assert!(cache.get(&store, "nope").await.unwrap().is_none());
    }
}
