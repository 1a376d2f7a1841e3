//! The changes: a job submitted, claimed by a worker, its frames running and done, the run
//! finished (or given back), canceled, retried, its priority changed, and the jobs a crash
//! left running put back in the queue at the next start. Each is one write transaction that
//! also adds the events saying what changed (so the job's version moves with it).

use rusqlite::{Connection, OptionalExtension, params};

use super::schema::{JOB_COLUMNS, job_of};
use super::{JobRow, NewJob, Result, Store, now};

impl Store {
    /// Sets a job's state and adds its `state` event, with `extra`'s fields beside `state`.
    fn set_state(tx: &Connection, job_id: &str, state: &str, extra: serde_json::Value) -> Result<()> {
        tx.execute("UPDATE jobs SET state = ?2 WHERE id = ?1", params![job_id, state])?;
        let mut data = serde_json::json!({ "state": state });
        if let (Some(d), serde_json::Value::Object(e)) = (data.as_object_mut(), extra) {
            d.extend(e);
        }
        Self::event(tx, job_id, "state", data)
    }

    pub(crate) fn insert_job(&self, j: &NewJob) -> Result<()> {
        self.write(|tx| {
            tx.execute(
                "INSERT INTO jobs (id, name, state, priority, created_at, spec, files, idempotency_key)
                 VALUES (?1, ?2, 'queued', ?3, ?4, ?5, ?6, ?7)",
                params![j.id, j.name, j.priority, now(), j.spec, serde_json::to_string(j.files)?, j.idempotency_key],
            )?;
            let mut ins = tx.prepare("INSERT INTO frames (job_id, frame, state) VALUES (?1, ?2, 'queued')")?;
            for f in j.frames {
                ins.execute(params![j.id, f])?;
            }
            Self::event(tx, j.id, "state", serde_json::json!({ "state": "queued", "frames": j.frames.len() }))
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
                "UPDATE jobs SET started_at = COALESCE(started_at, ?2), attempts = attempts + 1, cancel_requested = 0
                 WHERE id = ?1",
                params![id, now()],
            )?;
            Self::set_state(tx, &id, "running", serde_json::json!({}))?;
            Ok(tx.query_row(&format!("SELECT {JOB_COLUMNS} FROM jobs WHERE id = ?1"), [&id], job_of).optional()?)
        })
    }

    /// Marks a frame running, with a `frame_started` event (so the job's version moves).
    pub(crate) fn frame_running(&self, job_id: &str, frame: i64) -> Result<()> {
        self.write(|tx| {
            let n = tx.execute(
                "UPDATE frames SET state = 'running' WHERE job_id = ?1 AND frame = ?2 AND state = 'queued'",
                params![job_id, frame],
            )?;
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
            tx.execute(
                "UPDATE frames SET state = 'done', passed = ?3, checks = ?4, timings = ?5, skipped = ?6,
                 exr_sha256 = ?7, png_sha256 = ?8, checks_png_sha256 = ?9, error = NULL
                 WHERE job_id = ?1 AND frame = ?2",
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
                    "UPDATE frames SET state = 'failed', error = ?3 WHERE job_id = ?1 AND frame = ?2",
                    params![job_id, f, error],
                )?;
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
                        "UPDATE jobs SET finished_at = ?2, exit_code = 1 WHERE id = ?1",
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
                let n = tx.execute(
                    "UPDATE frames SET state = 'queued', error = NULL WHERE job_id = ?1 AND state IN ('failed', 'canceled')",
                    [job_id],
                )?;
                tx.execute(
                    "UPDATE jobs SET exit_code = NULL, error = NULL, finished_at = NULL WHERE id = ?1",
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
    pub(crate) fn recover(&self, keep_farm_runs: bool) -> Result<usize> {
        self.write(|tx| {
            if !keep_farm_runs {
                tx.execute("DELETE FROM farm_runs", [])?;
            }
            let ids: Vec<String> = tx
                .prepare("SELECT id FROM jobs WHERE state = 'running' AND id NOT IN (SELECT job_id FROM farm_runs)")?
                .query_map([], |r| r.get(0))?
                .collect::<rusqlite::Result<_>>()?;
            for id in &ids {
                tx.execute("UPDATE frames SET state = 'queued' WHERE job_id = ?1 AND state = 'running'", [id])?;
                Self::set_state(tx, id, "queued", serde_json::json!({ "reason": "requeued after a restart" }))?;
            }
            Ok(ids.len())
        })
    }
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
        assert_eq!(s.recover(false).unwrap(), 1);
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
}
