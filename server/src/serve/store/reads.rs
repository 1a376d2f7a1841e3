//! The reads: jobs (one, by idempotency key, a page of them), pages of a job's frames and
//! their counts, the queue's size, and events. Each runs on one of the store's readers, so
//! it sees the last committed state and never waits for a write in progress.

use std::collections::BTreeMap;

use rusqlite::{OptionalExtension, params};

use super::schema::{JOB_COLUMNS, frame_of, job_of};
use super::{EventRow, FrameCounts, FrameRow, JobRow, Result, Store};

impl Store {
    pub(crate) fn job(&self, id: &str) -> Result<Option<JobRow>> {
        self.read(|c| {
            Ok(c.query_row(&format!("SELECT {JOB_COLUMNS} FROM jobs WHERE id = ?1"), [id], job_of).optional()?)
        })
    }

    pub(crate) fn job_by_idempotency_key(&self, key: &str) -> Result<Option<JobRow>> {
        self.read(|c| {
            Ok(c.query_row(&format!("SELECT {JOB_COLUMNS} FROM jobs WHERE idempotency_key = ?1"), [key], job_of)
                .optional()?)
        })
    }

    /// Jobs, newest first, optionally in one state; and how many match in all.
    pub(crate) fn jobs(&self, state: Option<&str>, limit: i64, offset: i64) -> Result<(Vec<JobRow>, i64)> {
        self.read(|c| {
            let mut q = c.prepare(&format!(
                "SELECT {JOB_COLUMNS} FROM jobs WHERE (?1 IS NULL OR state = ?1) ORDER BY seq DESC LIMIT ?2 OFFSET ?3"
            ))?;
            let rows = q.query_map(params![state, limit, offset], job_of)?.collect::<rusqlite::Result<Vec<_>>>()?;
            let total =
                c.query_row("SELECT COUNT(*) FROM jobs WHERE (?1 IS NULL OR state = ?1)", [state], |r| r.get(0))?;
            Ok((rows, total))
        })
    }

    /// One page of a job's frames in frame order, optionally only those in `state` and/or
    /// whose checks `passed` (or not); and how many match in all.
    pub(crate) fn frames_page(
        &self,
        job_id: &str,
        state: Option<&str>,
        passed: Option<bool>,
        limit: i64,
        offset: i64,
    ) -> Result<(Vec<FrameRow>, i64)> {
        self.read(|c| {
            let filter = "job_id = ?1 AND (?2 IS NULL OR state = ?2) AND (?3 IS NULL OR passed = ?3)";
            let mut q = c.prepare(&format!(
                "SELECT frame, state, passed, checks, timings, skipped, exr_sha256, png_sha256, error, checks_png_sha256
                 FROM frames WHERE {filter} ORDER BY frame LIMIT ?4 OFFSET ?5"
            ))?;
            let passed = passed.map(i64::from);
            let rows = q
                .query_map(params![job_id, state, passed, limit, offset], frame_of)?
                .collect::<rusqlite::Result<Vec<_>>>()?;
            let total = c.query_row(
                &format!("SELECT COUNT(*) FROM frames WHERE {filter}"),
                params![job_id, state, passed],
                |r| r.get(0),
            )?;
            Ok((rows, total))
        })
    }

    /// When event `id` happened (Unix seconds).
    pub(crate) fn event_time(&self, id: i64) -> Result<Option<f64>> {
        self.read(|c| Ok(c.query_row("SELECT at FROM events WHERE id = ?1", [id], |r| r.get(0)).optional()?))
    }

    /// Every frame's number and state, in frame order (for the job view's summary).
    pub(crate) fn frame_states(&self, job_id: &str) -> Result<Vec<(i64, String)>> {
        self.read(|c| {
            let mut q = c.prepare("SELECT frame, state FROM frames WHERE job_id = ?1 ORDER BY frame")?;
            Ok(q.query_map([job_id], |r| Ok((r.get(0)?, r.get(1)?)))?.collect::<rusqlite::Result<Vec<_>>>()?)
        })
    }

    pub(crate) fn frame(&self, job_id: &str, frame: i64) -> Result<Option<FrameRow>> {
        self.read(|c| {
            Ok(c.query_row(
                "SELECT frame, state, passed, checks, timings, skipped, exr_sha256, png_sha256, error, checks_png_sha256
                 FROM frames WHERE job_id = ?1 AND frame = ?2",
                params![job_id, frame],
                frame_of,
            )
            .optional()?)
        })
    }

    pub(crate) fn frame_counts(&self, job_id: &str) -> Result<FrameCounts> {
        self.read(|c| {
            let mut q =
                c.prepare("SELECT state, COUNT(*), SUM(passed = 0) FROM frames WHERE job_id = ?1 GROUP BY state")?;
            let mut counts = FrameCounts::default();
            for row in q.query_map([job_id], |r| {
                Ok((r.get::<_, String>(0)?, r.get::<_, i64>(1)?, r.get::<_, Option<i64>>(2)?))
            })? {
                let (state, n, failed_checks) = row?;
                counts.total += n;
                match state.as_str() {
                    "queued" => counts.queued = n,
                    "running" => counts.running = n,
                    "done" => {
                        counts.done = n;
                        counts.checks_failed = failed_checks.unwrap_or(0);
                    }
                    "failed" => counts.failed = n,
                    _ => counts.canceled += n,
                }
            }
            Ok(counts)
        })
    }

    /// Jobs waiting or running (the queue limit counts these).
    pub(crate) fn active_jobs(&self) -> Result<i64> {
        self.read(|c| {
            Ok(c.query_row("SELECT COUNT(*) FROM jobs WHERE state IN ('queued', 'running')", [], |r| r.get(0))?)
        })
    }

    pub(crate) fn count_by_state(&self) -> Result<BTreeMap<String, i64>> {
        self.read(|c| {
            let mut q = c.prepare("SELECT state, COUNT(*) FROM jobs GROUP BY state")?;
            let rows = q.query_map([], |r| Ok((r.get(0)?, r.get(1)?)))?;
            Ok(rows.collect::<rusqlite::Result<_>>()?)
        })
    }

    /// Events of one job (or of all jobs) after `after`, oldest first.
    pub(crate) fn events_after(&self, job_id: Option<&str>, after: i64, limit: i64) -> Result<Vec<EventRow>> {
        self.read(|c| {
            let mut q = c.prepare(
                "SELECT id, job_id, kind, at, data FROM events WHERE id > ?1 AND (?2 IS NULL OR job_id = ?2)
                 ORDER BY id LIMIT ?3",
            )?;
            let rows = q.query_map(params![after, job_id, limit], |r| {
                let data: String = r.get(4)?;
                Ok(EventRow {
                    id: r.get(0)?,
                    job_id: r.get(1)?,
                    kind: r.get(2)?,
                    at: r.get(3)?,
                    data: serde_json::from_str(&data).unwrap_or(serde_json::Value::Null),
                })
            })?;
            Ok(rows.collect::<rusqlite::Result<Vec<_>>>()?)
        })
    }

    pub(crate) fn cancel_requested(&self, job_id: &str) -> Result<bool> {
        self.read(|c| {
            Ok(c.query_row("SELECT cancel_requested FROM jobs WHERE id = ?1", [job_id], |r| r.get::<_, i64>(0))? != 0)
        })
    }
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;

    use super::super::tests::store;
    use super::*;
    use crate::serve::store::NewJob;

    #[test]
    fn frames_are_paged_in_frame_order_with_filters() {
        let (_d, s) = store();
        let files = BTreeMap::new();
        let frames: Vec<i64> = (1..=9).collect();
        s.insert_job(&NewJob {
            id: "a",
            name: "j",
            priority: 50,
            spec: "{}",
            files: &files,
            idempotency_key: None,
            frames: &frames,
        })
        .unwrap();
        let v = serde_json::json!([]);
        s.frame_done("a", 2, true, &v, &v, false, "00", None, None, (1, 9)).unwrap();
        s.frame_done("a", 5, false, &v, &v, false, "00", None, None, (2, 9)).unwrap();
        let nums = |p: (Vec<FrameRow>, i64)| (p.0.iter().map(|f| f.frame).collect::<Vec<_>>(), p.1);
        assert_eq!(nums(s.frames_page("a", None, None, 4, 0).unwrap()), (vec![1, 2, 3, 4], 9));
        assert_eq!(nums(s.frames_page("a", None, None, 4, 8).unwrap()), (vec![9], 9));
        assert_eq!(nums(s.frames_page("a", Some("done"), None, 10, 0).unwrap()), (vec![2, 5], 2));
        assert_eq!(nums(s.frames_page("a", Some("done"), Some(false), 10, 0).unwrap()), (vec![5], 1));
        assert_eq!(nums(s.frames_page("a", None, Some(true), 10, 0).unwrap()), (vec![2], 1));
        let states = s.frame_states("a").unwrap();
        assert_eq!(states.len(), 9);
        assert_eq!(states[1], (2, "done".to_string()));
    }
}
