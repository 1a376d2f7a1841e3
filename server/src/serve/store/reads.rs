//! The reads: jobs (one, by idempotency key, a page of them), pages of a job's frames and
//! their counts, the queue's size, and events. Each runs on one of the store's readers, so
//! it sees the last committed state and never waits for a write in progress.

use std::collections::{BTreeMap, HashSet};

use rusqlite::{OptionalExtension, params};

use super::schema::{FRAME_COLUMNS, JOB_COLUMNS, frame_of, job_of};
use super::{EventRow, FrameCounts, FrameRow, JobRow, Result, Store};

/// The state of every frame of the job that has a row, by frame.
fn row_states(c: &rusqlite::Connection, job_id: &str) -> Result<BTreeMap<i64, String>> {
    let mut q = c.prepare("SELECT frame, state FROM frames WHERE job_id = ?1")?;
    Ok(q.query_map([job_id], |r| Ok((r.get(0)?, r.get(1)?)))?.collect::<rusqlite::Result<_>>()?)
}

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
    /// whose checks `passed` (or not); and how many match in all. Frames without a row (see
    /// `frame_list`) are listed in the job's rest state.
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
            let passed_i = passed.map(i64::from);
            let rowless = match Store::frame_list(c, job_id)? {
                // Rowless frames have no check results, so a `passed` filter never matches them.
                Some((list, rest)) if passed.is_none() && state.is_none_or(|s| s == rest) => Some((list, rest)),
                _ => None,
            };
            let Some((list, rest)) = rowless else {
                let mut q = c.prepare(&format!(
                    "SELECT {FRAME_COLUMNS} FROM frames WHERE {filter} ORDER BY frame LIMIT ?4 OFFSET ?5"
                ))?;
                let rows = q
                    .query_map(params![job_id, state, passed_i, limit, offset], frame_of)?
                    .collect::<rusqlite::Result<Vec<_>>>()?;
                let total = c.query_row(
                    &format!("SELECT COUNT(*) FROM frames WHERE {filter}"),
                    params![job_id, state, passed_i],
                    |r| r.get(0),
                )?;
                return Ok((rows, total));
            };
            // Merge the job's frame list with its rows' states: a frame matches when its row's
            // state (or, rowless, the rest state) is the filter's.
            let states = row_states(c, job_id)?;
            let matches = |f: i64| match states.get(&f) {
                Some(s) => state.is_none_or(|want| want == s),
                None => true,
            };
            let mut total = 0i64;
            let mut page = Vec::new();
            for f in list.iter().filter(|&f| matches(f)) {
                if total >= offset && (page.len() as i64) < limit {
                    page.push(f);
                }
                total += 1;
            }
            let mut q = c.prepare(&format!("SELECT {FRAME_COLUMNS} FROM frames WHERE job_id = ?1 AND frame = ?2"))?;
            let mut rows = Vec::with_capacity(page.len());
            for f in page {
                match q.query_row(params![job_id, f], frame_of).optional()? {
                    Some(r) => rows.push(r),
                    None => rows.push(FrameRow::rowless(f, &rest)),
                }
            }
            Ok((rows, total))
        })
    }

    /// When event `id` happened (Unix seconds).
    pub(crate) fn event_time(&self, id: i64) -> Result<Option<f64>> {
        self.read(|c| Ok(c.query_row("SELECT at FROM events WHERE id = ?1", [id], |r| r.get(0)).optional()?))
    }

    /// The job's frames as runs of consecutive frames in one state, in frame order (for the
    /// job view's summary): `(first, last, count, state)`. Walks the frame list once and
    /// allocates per run, not per frame.
    pub(crate) fn frame_state_runs(&self, job_id: &str) -> Result<Vec<(i64, i64, i64, String)>> {
        self.read(|c| {
            let states = row_states(c, job_id)?;
            let mut out: Vec<(i64, i64, i64, String)> = Vec::new();
            let mut push = |frame: i64, state: &str| match out.last_mut() {
                Some(r) if r.3 == state => {
                    r.1 = frame;
                    r.2 += 1;
                }
                _ => out.push((frame, frame, 1, state.to_string())),
            };
            match Store::frame_list(c, job_id)? {
                Some((list, rest)) => {
                    for f in list.iter() {
                        push(f, states.get(&f).map_or(rest.as_str(), String::as_str));
                    }
                }
                None => states.iter().for_each(|(f, s)| push(*f, s)),
            }
            Ok(out)
        })
    }

    /// The job's done frames, in order.
    pub(crate) fn done_frames(&self, job_id: &str) -> Result<Vec<i64>> {
        self.read(|c| {
            let mut q = c.prepare("SELECT frame FROM frames WHERE job_id = ?1 AND state = 'done' ORDER BY frame")?;
            Ok(q.query_map([job_id], |r| r.get(0))?.collect::<rusqlite::Result<_>>()?)
        })
    }

    pub(crate) fn frame(&self, job_id: &str, frame: i64) -> Result<Option<FrameRow>> {
        self.read(|c| {
            let row = c
                .query_row(
                    &format!("SELECT {FRAME_COLUMNS} FROM frames WHERE job_id = ?1 AND frame = ?2"),
                    params![job_id, frame],
                    frame_of,
                )
                .optional()?;
            Ok(match row {
                Some(r) => Some(r),
                None => match Store::frame_list(c, job_id)? {
                    Some((list, rest)) if list.contains(frame) => Some(FrameRow::rowless(frame, &rest)),
                    _ => None,
                },
            })
        })
    }

    pub(crate) fn frame_counts(&self, job_id: &str) -> Result<FrameCounts> {
        self.read(|c| {
            let mut q =
                c.prepare("SELECT state, COUNT(*), SUM(passed = 0) FROM frames WHERE job_id = ?1 GROUP BY state")?;
            let mut counts = FrameCounts::default();
            let add = |counts: &mut FrameCounts, state: &str, n: i64| {
                counts.total += n;
                match state {
                    "queued" => counts.queued += n,
                    "running" => counts.running += n,
                    "done" => counts.done += n,
                    "failed" => counts.failed += n,
                    _ => counts.canceled += n,
                }
            };
            let mut rows = 0;
            for row in q.query_map([job_id], |r| {
                Ok((r.get::<_, String>(0)?, r.get::<_, i64>(1)?, r.get::<_, Option<i64>>(2)?))
            })? {
                let (state, n, failed_checks) = row?;
                rows += n;
                add(&mut counts, &state, n);
                if state == "done" {
                    counts.checks_failed = failed_checks.unwrap_or(0);
                }
            }
            if let Some((list, rest)) = Store::frame_list(c, job_id)? {
                add(&mut counts, &rest, (list.len() - rows).max(0));
            }
            Ok(counts)
        })
    }

    /// Finished jobs (completed, failed, canceled), oldest finish first:
    /// (id, name, state, finished_at).
    pub(crate) fn finished_jobs(&self) -> Result<Vec<(String, String, String, f64)>> {
        self.read(|c| {
            let mut q = c.prepare(
                "SELECT id, name, state, COALESCE(finished_at, created_at) AS t FROM jobs
                 WHERE state IN ('completed', 'failed', 'canceled') ORDER BY t, seq",
            )?;
            Ok(q.query_map([], |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?, r.get(3)?)))?
                .collect::<rusqlite::Result<_>>()?)
        })
    }

    /// Every blob some job references: its uploads and its frames' files.
    pub(crate) fn referenced_blobs(&self) -> Result<HashSet<String>> {
        self.read(|c| {
            let mut out = HashSet::new();
            let mut q = c.prepare("SELECT files FROM jobs")?;
            for files in q.query_map([], |r| r.get::<_, String>(0))? {
                if let Ok(m) = serde_json::from_str::<BTreeMap<String, String>>(&files?) {
                    out.extend(m.into_values());
                }
            }
            for column in super::transitions::frame_blob_columns(c)? {
                let mut q = c.prepare(&format!("SELECT {column} FROM frames WHERE {column} IS NOT NULL"))?;
                for sha in q.query_map([], |r| r.get::<_, String>(0))? {
                    out.insert(sha?);
                }
            }
            Ok(out)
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
        s.insert_job(
            &NewJob {
                id: "a",
                name: "j",
                priority: 50,
                spec: "{}",
                files: &files,
                idempotency_key: None,
                request_sha256: "",
                warnings: &[],
                frames: &frames,
            },
            100,
        )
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
        assert_eq!(nums(s.frames_page("a", Some("queued"), None, 3, 1).unwrap()), (vec![3, 4, 6], 7));
        let runs = s.frame_state_runs("a").unwrap();
        let done = |a, b, n| (a, b, n, "done".to_string());
        let queued = |a, b, n| (a, b, n, "queued".to_string());
        assert_eq!(runs, [queued(1, 1, 1), done(2, 2, 1), queued(3, 4, 2), done(5, 5, 1), queued(6, 9, 4)]);
        assert_eq!(s.frame("a", 3).unwrap().unwrap().state, "queued");
        assert!(s.frame("a", 10).unwrap().is_none());
        let c = s.frame_counts("a").unwrap();
        assert_eq!((c.total, c.done, c.queued, c.checks_failed), (9, 2, 7, 1));
    }
}
