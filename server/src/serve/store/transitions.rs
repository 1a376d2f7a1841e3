//! The changes: a job submitted, claimed by a worker, its frames running and done, the run
//! finished (or given back), canceled, retried, its priority changed, and the jobs a crash
//! left running put back in the queue at the next start. Each is one write transaction that
//! also adds the events saying what changed (so the job's version moves with it).

use rusqlite::{Connection, OptionalExtension, params};

use super::frame_list::FrameList;
use super::schema::{JOB_COLUMNS, job_of};
use super::{JobRow, NewJob, Result, Store, now};

/// What [`Store::insert_job`] did.
#[derive(Debug, PartialEq)]
pub(crate) enum Inserted {
    Queued,
    /// The queue limit was reached (this many jobs queued or running).
    QueueFull {
        active: i64,
    },
    /// The idempotency key belongs to job `id`, made by the same submission or not.
    KeyTaken {
        id: String,
        same_request: bool,
    },
}

impl Store {
    /// Sets a job's state and adds its `state` event, with `extra`'s fields beside `state`.
    fn set_state(tx: &Connection, job_id: &str, state: &str, extra: serde_json::Value) -> Result<()> {
        if tx.execute("UPDATE jobs SET state = ?2 WHERE id = ?1", params![job_id, state])? == 0 {
            // The job is gone (deleted while its worker stopped): nothing to record.
            return Ok(());
        }
        let mut data = serde_json::json!({ "state": state });
        if let (Some(d), serde_json::Value::Object(e)) = (data.as_object_mut(), extra) {
            d.extend(e);
        }
        Self::event(tx, job_id, "state", data)
    }

    /// Adds a job, unless `max_active` jobs are queued or running already or its
    /// idempotency key is taken: the count and the insert are one transaction, so concurrent
    /// submissions cannot pass the limit together. The frames are stored as runs, no row each.
    pub(crate) fn insert_job(&self, j: &NewJob, max_active: i64) -> Result<Inserted> {
        self.write(|tx| {
            if let Some(key) = j.idempotency_key {
                let existing: Option<(String, Option<String>)> = tx
                    .query_row("SELECT id, request_sha256 FROM jobs WHERE idempotency_key = ?1", [key], |r| {
                        Ok((r.get(0)?, r.get(1)?))
                    })
                    .optional()?;
                if let Some((id, sha)) = existing {
                    return Ok(Inserted::KeyTaken { id, same_request: sha.as_deref() == Some(j.request_sha256) });
                }
            }
            let active: i64 =
                tx.query_row("SELECT COUNT(*) FROM jobs WHERE state IN ('queued', 'running')", [], |r| r.get(0))?;
            if active >= max_active {
                return Ok(Inserted::QueueFull { active });
            }
            let frames = FrameList::new(j.frames);
            tx.execute(
                "INSERT INTO jobs (id, name, state, priority, created_at, spec, files, idempotency_key, frame_list,
                                   request_sha256, warnings)
                 VALUES (?1, ?2, 'queued', ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10)",
                params![
                    j.id,
                    j.name,
                    j.priority,
                    now(),
                    j.spec,
                    serde_json::to_string(j.files)?,
                    j.idempotency_key,
                    serde_json::to_string(&frames)?,
                    j.request_sha256,
                    serde_json::to_string(j.warnings)?
                ],
            )?;
            Self::event(tx, j.id, "state", serde_json::json!({ "state": "queued", "frames": j.frames.len() }))?;
            Ok(Inserted::Queued)
        })
    }

    /// Takes the next job to run: highest priority first, then submission order.
    pub(crate) fn claim_next(&self) -> Result<Option<JobRow>> {
        self.write(|tx| {
            let id: Option<String> = tx
                .query_row(
                    "SELECT id FROM jobs WHERE state = 'queued' ORDER BY priority DESC, seq ASC LIMIT 1",
                    [],
                    |r| r.get(0),
                )
                .optional()?;
            let Some(id) = id else { return Ok(None) };
            tx.execute(
                "UPDATE jobs SET started_at = COALESCE(started_at, ?2), attempts = attempts + 1, cancel_requested = 0,
                 progressed = 0 WHERE id = ?1",
                params![id, now()],
            )?;
            Self::set_state(tx, &id, "running", serde_json::json!({}))?;
            Ok(tx.query_row(&format!("SELECT {JOB_COLUMNS} FROM jobs WHERE id = ?1"), [&id], job_of).optional()?)
        })
    }

    /// Marks a frame running, with a `frame_started` event (so the job's version moves).
    pub(crate) fn frame_running(&self, job_id: &str, frame: i64) -> Result<()> {
        self.write(|tx| {
            let mut n = tx.execute(
                "UPDATE frames SET state = 'running' WHERE job_id = ?1 AND frame = ?2 AND state = 'queued'",
                params![job_id, frame],
            )?;
            if n == 0 && Self::has_rowless_frame(tx, job_id, frame, "queued")? {
                n = tx.execute(
                    "INSERT INTO frames (job_id, frame, state) VALUES (?1, ?2, 'running')",
                    params![job_id, frame],
                )?;
            }
            if n > 0 {
                Self::event(tx, job_id, "frame_started", serde_json::json!({ "frame": frame }))?;
            }
            Ok(())
        })
    }

    /// Records a finished frame (rendered now, or found finished on disk) and its events.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn frame_done(
        &self,
        job_id: &str,
        frame: i64,
        passed: bool,
        checks: &serde_json::Value,
        timings: &serde_json::Value,
        skipped: bool,
        exr_sha256: &str,
        png_sha256: Option<&str>,
        checks_png_sha256: Option<&str>,
        progress: (i64, i64),
    ) -> Result<()> {
        self.write(|tx| {
            if !skipped {
                tx.execute("UPDATE jobs SET progressed = 1 WHERE id = ?1", [job_id])?;
            }
            tx.execute(
                "INSERT INTO frames (job_id, frame, state, passed, checks, timings, skipped, exr_sha256, png_sha256,
                                     checks_png_sha256)
                 VALUES (?1, ?2, 'done', ?3, ?4, ?5, ?6, ?7, ?8, ?9)
                 ON CONFLICT (job_id, frame) DO UPDATE SET state = 'done', passed = ?3, checks = ?4, timings = ?5,
                 skipped = ?6, exr_sha256 = ?7, png_sha256 = ?8, checks_png_sha256 = ?9, error = NULL",
                params![
                    job_id,
                    frame,
                    passed as i64,
                    checks.to_string(),
                    timings.to_string(),
                    skipped as i64,
                    exr_sha256,
                    png_sha256,
                    checks_png_sha256
                ],
            )?;
            let kind = if skipped { "frame_skipped" } else { "frame_done" };
            Self::event(
                tx,
                job_id,
                kind,
                serde_json::json!({ "frame": frame, "passed": passed, "done": progress.0, "total": progress.1,
                                    "ms": timings.get("total") }),
            )?;
            if let Some(list) = checks.as_array() {
                for c in list.iter().filter(|c| c.get("passed") == Some(&serde_json::Value::Bool(false))) {
                    Self::event(
                        tx,
                        job_id,
                        "check_failed",
                        serde_json::json!({ "frame": frame, "check": c.get("check"), "message": c.get("message") }),
                    )?;
                }
            }
            Ok(())
        })
    }

    /// Ends a run. `state` is completed, failed or canceled, or queued when the run was
    /// given back (shutdown); running frames go back to queued, or become failed/canceled.
    pub(crate) fn finish_job(
        &self,
        job_id: &str,
        state: &str,
        exit_code: Option<i64>,
        error: Option<&str>,
        failed_frame: Option<i64>,
    ) -> Result<()> {
        self.write(|tx| {
            let frame_state = match state {
                "canceled" => "canceled",
                _ => "queued",
            };
            if let Some(f) = failed_frame {
                tx.execute(
                    "INSERT INTO frames (job_id, frame, state, error) VALUES (?1, ?2, 'failed', ?3)
                     ON CONFLICT (job_id, frame) DO UPDATE SET state = 'failed', error = ?3",
                    params![job_id, f, error],
                )?;
            }
            if state == "canceled" {
                tx.execute("UPDATE jobs SET rest_state = 'canceled' WHERE id = ?1", [job_id])?;
            }
            tx.execute(
                "UPDATE frames SET state = ?2 WHERE job_id = ?1 AND state IN ('running', 'queued')",
                params![job_id, frame_state],
            )?;
            let finished = (state != "queued").then(now);
            tx.execute(
                "UPDATE jobs SET exit_code = ?2, error = ?3, finished_at = ?4, cancel_requested = 0 WHERE id = ?1",
                params![job_id, exit_code, error, finished],
            )?;
            Self::set_state(tx, job_id, state, serde_json::json!({ "exit_code": exit_code, "error": error }))
        })
    }

    /// Cancels a queued job at once; marks a running one for its worker. Returns the state
    /// the job was in, or `None` when there is no such job.
    pub(crate) fn request_cancel(&self, job_id: &str) -> Result<Option<String>> {
        self.write(|tx| {
            let state: Option<String> =
                tx.query_row("SELECT state FROM jobs WHERE id = ?1", [job_id], |r| r.get(0)).optional()?;
            match state.as_deref() {
                Some("queued") => {
                    tx.execute(
                        "UPDATE frames SET state = 'canceled' WHERE job_id = ?1 AND state IN ('queued', 'running')",
                        [job_id],
                    )?;
                    tx.execute(
                        "UPDATE jobs SET finished_at = ?2, exit_code = 1, rest_state = 'canceled' WHERE id = ?1",
                        params![job_id, now()],
                    )?;
                    Self::set_state(tx, job_id, "canceled", serde_json::json!({ "reason": "canceled by request" }))?;
                }
                Some("running") => {
                    tx.execute("UPDATE jobs SET cancel_requested = 1 WHERE id = ?1", [job_id])?;
                    Self::event(tx, job_id, "cancel_requested", serde_json::json!({}))?;
                }
                _ => {}
            }
            Ok(state)
        })
    }

    /// Puts a failed or canceled job back in the queue: its failed and canceled frames run
    /// again, the finished ones stay. Returns the state it was in (`None`: no such job).
    pub(crate) fn retry(&self, job_id: &str) -> Result<Option<String>> {
        self.write(|tx| {
            let state: Option<String> =
                tx.query_row("SELECT state FROM jobs WHERE id = ?1", [job_id], |r| r.get(0)).optional()?;
            if matches!(state.as_deref(), Some("failed" | "canceled")) {
                let rows = tx.execute(
                    "UPDATE frames SET state = 'queued', error = NULL WHERE job_id = ?1 AND state IN ('failed', 'canceled')",
                    [job_id],
                )? as i64;
                let rowless = match Self::frame_list(tx, job_id)? {
                    Some((list, rest)) if rest == "canceled" => list.len() - Self::row_count(tx, job_id)?,
                    _ => 0,
                };
                let n = rows + rowless;
                tx.execute(
                    "UPDATE jobs SET exit_code = NULL, error = NULL, finished_at = NULL, rest_state = 'queued', crashes = 0
                     WHERE id = ?1",
                    [job_id],
                )?;
                Self::set_state(tx, job_id, "queued", serde_json::json!({ "retry": true, "frames": n }))?;
            }
            Ok(state)
        })
    }

    pub(crate) fn set_priority(&self, job_id: &str, priority: i64) -> Result<bool> {
        self.write(|tx| {
            let n = tx.execute("UPDATE jobs SET priority = ?2 WHERE id = ?1", params![job_id, priority])?;
            if n > 0 {
                Self::event(tx, job_id, "priority", serde_json::json!({ "priority": priority }))?;
            }
            Ok(n > 0)
        })
    }

    /// At start: the jobs a crash (or a stop) left running go back to the queue; their
    /// finished frames stay finished (the pipeline verifies and skips them). With
    /// `keep_farm_runs` (the Slurm executor), a running job handed to a farm stays running:
    /// the executor re-attaches to the farm job it recorded instead of submitting again.
    ///
    /// A job still `running` at a start ended the server abnormally (a stop gives its jobs
    /// back as `queued`). One that did so [`CRASH_LIMIT`] times in a row, without finishing a
    /// frame in between, is failed instead of being run again: a job that needs more memory
    /// than the machine has would otherwise take the server down at every start.
    pub(crate) fn recover(&self, keep_farm_runs: bool) -> Result<Recovered> {
        self.write(|tx| {
            if !keep_farm_runs {
                tx.execute("DELETE FROM farm_runs", [])?;
            }
            let jobs: Vec<(String, i64, bool)> = tx
                .prepare(
                    "SELECT id, crashes, progressed FROM jobs
                     WHERE state = 'running' AND id NOT IN (SELECT job_id FROM farm_runs)",
                )?
                .query_map([], |r| Ok((r.get(0)?, r.get(1)?, r.get::<_, i64>(2)? != 0)))?
                .collect::<rusqlite::Result<_>>()?;
            let mut out = Recovered::default();
            for (id, crashes, progressed) in jobs {
                let crashes = if progressed { 1 } else { crashes + 1 };
                tx.execute("UPDATE jobs SET crashes = ?2 WHERE id = ?1", params![id, crashes])?;
                if crashes >= CRASH_LIMIT {
                    let error = format!(
                        "the job crashed the server {crashes} times in a row without finishing a frame (out of memory?); \
                         it was not run again: lower its resolution, samples or mesh sizes, or retry it"
                    );
                    tx.execute(
                        "UPDATE frames SET state = 'failed', error = ?2 WHERE job_id = ?1 AND state = 'running'",
                        params![id, error],
                    )?;
                    tx.execute(
                        "UPDATE jobs SET exit_code = 1, error = ?2, finished_at = ?3 WHERE id = ?1",
                        params![id, error, now()],
                    )?;
                    Self::set_state(tx, &id, "failed", serde_json::json!({ "exit_code": 1, "error": error }))?;
                    out.failed.push(id);
                } else {
                    tx.execute("UPDATE frames SET state = 'queued' WHERE job_id = ?1 AND state = 'running'", [&id])?;
                    Self::set_state(tx, &id, "queued", serde_json::json!({ "reason": "requeued after a restart" }))?;
                    out.requeued.push(id);
                }
            }
            Ok(out)
        })
    }

    /// Removes a job: its row, frames, events and farm run, in one transaction. Returns the
    /// blobs it referenced (uploads and frame files), for the caller to sweep. The job's
    /// version is forgotten, so it reads as absent at once.
    pub(crate) fn delete_job(&self, job_id: &str) -> Result<Vec<String>> {
        let shas = self.write(|tx| {
            let files: Option<String> =
                tx.query_row("SELECT files FROM jobs WHERE id = ?1", [job_id], |r| r.get(0)).optional()?;
            let mut shas: Vec<String> = files
                .and_then(|f| serde_json::from_str::<std::collections::BTreeMap<String, String>>(&f).ok())
                .map(|m| m.into_values().collect())
                .unwrap_or_default();
            for column in frame_blob_columns(tx)? {
                let mut q =
                    tx.prepare(&format!("SELECT {column} FROM frames WHERE job_id = ?1 AND {column} IS NOT NULL"))?;
                shas.extend(q.query_map([job_id], |r| r.get::<_, String>(0))?.collect::<rusqlite::Result<Vec<_>>>()?);
            }
            tx.execute("DELETE FROM frames WHERE job_id = ?1", [job_id])?;
            tx.execute("DELETE FROM events WHERE job_id = ?1", [job_id])?;
            tx.execute("DELETE FROM farm_runs WHERE job_id = ?1", [job_id])?;
            tx.execute("DELETE FROM jobs WHERE id = ?1", [job_id])?;
            shas.sort();
            shas.dedup();
            Ok(shas)
        })?;
        self.forget_version(job_id);
        Ok(shas)
    }

    /// A job's frames as runs and its rest state; `None` for a job stored with a row per frame.
    pub(super) fn frame_list(c: &Connection, job_id: &str) -> Result<Option<(FrameList, String)>> {
        let row: Option<(Option<String>, String)> = c
            .query_row("SELECT frame_list, rest_state FROM jobs WHERE id = ?1", [job_id], |r| {
                Ok((r.get(0)?, r.get(1)?))
            })
            .optional()?;
        Ok(match row {
            Some((Some(list), rest)) => Some((serde_json::from_str(&list)?, rest)),
            _ => None,
        })
    }

    /// How many frames of the job have a row.
    pub(super) fn row_count(c: &Connection, job_id: &str) -> Result<i64> {
        Ok(c.query_row("SELECT COUNT(*) FROM frames WHERE job_id = ?1", [job_id], |r| r.get(0))?)
    }

    /// Whether `frame` is one of the job's frames, has no row, and the job's rest state is `state`.
    fn has_rowless_frame(c: &Connection, job_id: &str, frame: i64, state: &str) -> Result<bool> {
        let Some((list, rest)) = Self::frame_list(c, job_id)? else { return Ok(false) };
        if rest != state || !list.contains(frame) {
            return Ok(false);
        }
        let row: Option<i64> = c
            .query_row("SELECT 1 FROM frames WHERE job_id = ?1 AND frame = ?2", params![job_id, frame], |r| r.get(0))
            .optional()?;
        Ok(row.is_none())
    }
}

/// The columns of `frames` that name a blob (`exr_sha256`, `png_sha256`, ...): every column
/// whose name ends in `_sha256`, so a new kind of frame file is swept like the others.
pub(super) fn frame_blob_columns(c: &Connection) -> Result<Vec<String>> {
    let mut q = c.prepare("SELECT name FROM pragma_table_info('frames')")?;
    let names = q.query_map([], |r| r.get::<_, String>(0))?.collect::<rusqlite::Result<Vec<_>>>()?;
    Ok(names.into_iter().filter(|n| n.ends_with("_sha256")).collect())
}

/// Starts in a row that end with the server dying, with no frame finished between them,
/// after which a job is failed instead of run again.
pub(crate) const CRASH_LIMIT: i64 = 2;

/// What [`Store::recover`] did with the jobs a crash left running.
#[derive(Debug, Default, PartialEq)]
pub(crate) struct Recovered {
    /// Put back in the queue.
    pub(crate) requeued: Vec<String>,
    /// Failed: they ended the server [`CRASH_LIMIT`] times in a row.
    pub(crate) failed: Vec<String>,
}

#[cfg(test)]
mod tests {
    use super::super::tests::{add, store};
    use super::*;

    #[test]
    fn jobs_are_claimed_by_priority_then_submission_order() {
        let (_d, s) = store();
        add(&s, "a", 50);
        add(&s, "b", 80);
        add(&s, "c", 50);
        let order: Vec<String> = std::iter::from_fn(|| s.claim_next().unwrap().map(|j| j.id)).collect();
        assert_eq!(order, ["b", "a", "c"]);
    }

    #[test]
    fn a_restart_requeues_running_jobs_and_keeps_done_frames() {
        let dir = tempfile::tempdir().unwrap();
        {
            let s = Store::open(dir.path()).unwrap();
            add(&s, "a", 50);
            s.claim_next().unwrap().unwrap();
            let v = serde_json::json!([]);
            s.frame_done("a", 1, true, &v, &v, false, "00", None, None, (1, 2)).unwrap();
            s.frame_running("a", 2).unwrap();
        }
        let s = Store::open(dir.path()).unwrap();
        assert_eq!(s.recover(false).unwrap().requeued, ["a"]);
        let j = s.job("a").unwrap().unwrap();
        assert_eq!(j.state, "queued");
        let states: Vec<String> =
            s.frames_page("a", None, None, 10, 0).unwrap().0.into_iter().map(|f| f.state).collect();
        assert_eq!(states, ["done", "queued"]);
        let kinds: Vec<String> = s.events_after(Some("a"), 0, 100).unwrap().into_iter().map(|e| e.kind).collect();
        assert_eq!(kinds, ["state", "state", "frame_done", "frame_started", "state"]);
    }

    #[test]
    fn cancel_and_retry_follow_the_state_machine() {
        let (_d, s) = store();
        add(&s, "a", 50);
        assert_eq!(s.request_cancel("a").unwrap().as_deref(), Some("queued"));
        assert_eq!(s.job("a").unwrap().unwrap().state, "canceled");
        assert_eq!(s.frame_counts("a").unwrap().canceled, 2);
        assert_eq!(s.retry("a").unwrap().as_deref(), Some("canceled"));
        assert_eq!(s.job("a").unwrap().unwrap().state, "queued");
        assert_eq!(s.frame_counts("a").unwrap().queued, 2);
        assert_eq!(s.request_cancel("nope").unwrap(), None);
    }

    #[test]
    fn a_job_that_ends_the_server_twice_without_a_frame_is_failed_and_progress_resets_the_count() {
        let dir = tempfile::tempdir().unwrap();
        let crash = |expect_failed: bool, finish_a_frame: bool| {
            let s = Store::open(dir.path()).unwrap();
            let r = s.recover(false).unwrap();
            if expect_failed {
                assert_eq!(r.failed, ["a"]);
                return;
            }
            let j = s.claim_next().unwrap().unwrap();
            assert_eq!(j.id, "a");
            if finish_a_frame {
                let v = serde_json::json!([]);
                s.frame_done("a", 1, true, &v, &v, false, "00", None, None, (1, 2)).unwrap();
            }
            // The server dies here: the job stays running.
        };
        {
            let s = Store::open(dir.path()).unwrap();
            add(&s, "a", 50);
        }
        crash(false, true); // died after finishing a frame: progress, so the count is 1
        crash(false, false); // died again without a frame: 2 in a row
        crash(true, false);
        let s = Store::open(dir.path()).unwrap();
        let j = s.job("a").unwrap().unwrap();
        assert_eq!(j.state, "failed");
        assert!(j.error.unwrap().contains("crashed the server 2 times"));
        // A retry is the user's call, and starts the count again.
        assert_eq!(s.retry("a").unwrap().as_deref(), Some("failed"));
        s.claim_next().unwrap().unwrap();
        drop(s);
        let s = Store::open(dir.path()).unwrap();
        assert_eq!(s.recover(false).unwrap().requeued, ["a"]);
    }

    #[test]
    fn concurrent_submissions_cannot_pass_the_queue_limit_together() {
        let (_d, s) = store();
        let s = std::sync::Arc::new(s);
        let files = std::collections::BTreeMap::new();
        let handles: Vec<_> = (0..8)
            .map(|i| {
                let (s, files) = (s.clone(), files.clone());
                std::thread::spawn(move || {
                    let id = format!("j{i}");
                    let new = NewJob {
                        id: &id,
                        name: "j",
                        priority: 50,
                        spec: "{}",
                        files: &files,
                        idempotency_key: None,
                        request_sha256: "",
                        warnings: &[],
                        frames: &[1],
                    };
                    s.insert_job(&new, 3).unwrap()
                })
            })
            .collect();
        let results: Vec<Inserted> = handles.into_iter().map(|h| h.join().unwrap()).collect();
        assert_eq!(results.iter().filter(|r| **r == Inserted::Queued).count(), 3, "{results:?}");
        assert_eq!(s.active_jobs().unwrap(), 3);
    }

    #[test]
    fn frames_without_rows_follow_cancel_and_retry_and_a_deleted_job_leaves_nothing() {
        let (_d, s) = store();
        add(&s, "a", 50);
        s.claim_next().unwrap().unwrap();
        s.frame_running("a", 1).unwrap();
        assert_eq!(s.frame_counts("a").unwrap().running, 1);
        s.finish_job("a", "canceled", Some(1), Some("canceled by request"), None).unwrap();
        let c = s.frame_counts("a").unwrap();
        assert_eq!((c.total, c.canceled), (2, 2), "the rowless frame is canceled with the job");
        assert_eq!(s.frame("a", 2).unwrap().unwrap().state, "canceled");
        s.retry("a").unwrap();
        let c = s.frame_counts("a").unwrap();
        assert_eq!((c.total, c.queued), (2, 2));
        let events = s.events_after(Some("a"), 0, 100).unwrap();
        assert_eq!(events.last().unwrap().data["frames"], 2, "the retry counts both frames");
        let v = serde_json::json!([]);
        s.frame_done("a", 1, true, &v, &v, false, &"e".repeat(64), Some(&"p".repeat(64)), None, (1, 2)).unwrap();
        let shas = s.delete_job("a").unwrap();
        assert_eq!(shas, ["e".repeat(64), "p".repeat(64)]);
        assert!(s.job("a").unwrap().is_none());
        assert_eq!(s.job_version("a"), None);
        assert!(s.events_after(Some("a"), 0, 100).unwrap().is_empty());
        assert!(s.referenced_blobs().unwrap().is_empty());
    }
}
