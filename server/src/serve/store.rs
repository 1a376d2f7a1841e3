//! The service's state: jobs, their frames and their events, in one SQLite database
//! (`DATA/kinetrace.sqlite`, WAL mode). Every change is one transaction, so a `kill -9` at
//! any moment leaves a consistent database; [`Store::recover`] puts the jobs that were running
//! back in the queue at the next start.
//!
//! States follow Flamenco's small job model (see `../shared/notes/farm.md` 1.1): a job is
//! `queued -> running -> completed | failed | canceled`, and `retry` puts a failed or
//! canceled job back to `queued`, where only its unfinished frames run again. A frame is
//! `queued`, `running`, `done`, `failed` or `canceled`.

use std::collections::{BTreeMap, HashMap};
use std::path::Path;
use std::sync::Mutex;
use std::time::{SystemTime, UNIX_EPOCH};

use rusqlite::{Connection, OptionalExtension, params};
use serde::Serialize;

pub(crate) const JOB_STATES: [&str; 5] = ["queued", "running", "completed", "failed", "canceled"];

/// Seconds since the Unix epoch, with milliseconds.
pub(crate) fn now() -> f64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map_or(0.0, |d| d.as_secs_f64())
}

#[derive(Debug, thiserror::Error)]
pub(crate) enum StoreError {
    #[error("database: {0}")]
    Sql(#[from] rusqlite::Error),
    #[error("database: {0}")]
    Json(#[from] serde_json::Error),
    #[error("database task: {0}")]
    Task(String),
}

pub(crate) type Result<T> = std::result::Result<T, StoreError>;

/// One job as stored.
#[derive(Debug, Clone)]
pub(crate) struct JobRow {
    pub(crate) id: String,
    pub(crate) name: String,
    pub(crate) state: String,
    pub(crate) priority: i64,
    pub(crate) created_at: f64,
    pub(crate) started_at: Option<f64>,
    pub(crate) finished_at: Option<f64>,
    /// The exit code `kinetrace render` would have given (0, 2, 3 or 1), once finished.
    pub(crate) exit_code: Option<i64>,
    pub(crate) error: Option<String>,
    /// The job document, byte for byte as submitted.
    pub(crate) spec: String,
    /// Uploaded files: the relative path the job uses -> blob sha256.
    pub(crate) files: BTreeMap<String, String>,
    pub(crate) attempts: i64,
}

/// One frame of a job.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub(crate) struct FrameRow {
    pub(crate) frame: i64,
    /// queued, running, done, failed or canceled.
    pub(crate) state: String,
    /// Whether every check passed (once done).
    pub(crate) passed: Option<bool>,
    /// The frame's check results (`check`, `passed`, `message`, ...), once done.
    #[schema(value_type = Object)]
    pub(crate) checks: serde_json::Value,
    /// Milliseconds per stage (sample, fk, skin, bvh, render, checks, write, total), once done.
    #[schema(value_type = Object)]
    pub(crate) timings_ms: serde_json::Value,
    /// Whether this frame was found finished on disk instead of rendered by this run.
    pub(crate) skipped: bool,
    pub(crate) exr_sha256: Option<String>,
    pub(crate) png_sha256: Option<String>,
    pub(crate) error: Option<String>,
}

/// One event of a job's history.
#[derive(Debug, Clone, Serialize)]
pub(crate) struct EventRow {
    pub(crate) id: i64,
    pub(crate) job_id: String,
    pub(crate) kind: String,
    pub(crate) at: f64,
    pub(crate) data: serde_json::Value,
}

/// Counts of a job's frames by state.
#[derive(Debug, Clone, Default, Serialize, utoipa::ToSchema)]
pub(crate) struct FrameCounts {
    pub(crate) total: i64,
    pub(crate) queued: i64,
    pub(crate) running: i64,
    pub(crate) done: i64,
    pub(crate) failed: i64,
    pub(crate) canceled: i64,
    /// Done frames one of whose checks failed.
    pub(crate) checks_failed: i64,
}

pub(crate) struct NewJob<'a> {
    pub(crate) id: &'a str,
    pub(crate) name: &'a str,
    pub(crate) priority: i64,
    pub(crate) spec: &'a str,
    pub(crate) files: &'a BTreeMap<String, String>,
    pub(crate) idempotency_key: Option<&'a str>,
    pub(crate) frames: &'a [i64],
}

const SCHEMA: &str = r#"
CREATE TABLE IF NOT EXISTS jobs (
    seq INTEGER PRIMARY KEY AUTOINCREMENT,
    id TEXT NOT NULL UNIQUE,
    name TEXT NOT NULL,
    state TEXT NOT NULL,
    priority INTEGER NOT NULL,
    created_at REAL NOT NULL,
    started_at REAL,
    finished_at REAL,
    exit_code INTEGER,
    error TEXT,
    spec TEXT NOT NULL,
    files TEXT NOT NULL,
    idempotency_key TEXT UNIQUE,
    cancel_requested INTEGER NOT NULL DEFAULT 0,
    attempts INTEGER NOT NULL DEFAULT 0
);
CREATE INDEX IF NOT EXISTS jobs_by_state ON jobs (state, priority DESC, seq);
CREATE TABLE IF NOT EXISTS frames (
    job_id TEXT NOT NULL REFERENCES jobs (id),
    frame INTEGER NOT NULL,
    state TEXT NOT NULL,
    passed INTEGER,
    checks TEXT,
    timings TEXT,
    skipped INTEGER NOT NULL DEFAULT 0,
    exr_sha256 TEXT,
    png_sha256 TEXT,
    error TEXT,
    PRIMARY KEY (job_id, frame)
);
CREATE TABLE IF NOT EXISTS events (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    job_id TEXT NOT NULL,
    kind TEXT NOT NULL,
    at REAL NOT NULL,
    data TEXT NOT NULL
);
CREATE INDEX IF NOT EXISTS events_by_job ON events (job_id, id);
CREATE TABLE IF NOT EXISTS farm_runs (
    job_id TEXT PRIMARY KEY REFERENCES jobs (id),
    engine TEXT NOT NULL,
    farm_id TEXT NOT NULL,
    chunks INTEGER NOT NULL,
    submitted_at REAL NOT NULL
);
"#;

const JOB_COLUMNS: &str =
    "id, name, state, priority, created_at, started_at, finished_at, exit_code, error, spec, files, attempts";

fn job_of(r: &rusqlite::Row) -> rusqlite::Result<JobRow> {
    let files: String = r.get(10)?;
    Ok(JobRow {
        id: r.get(0)?,
        name: r.get(1)?,
        state: r.get(2)?,
        priority: r.get(3)?,
        created_at: r.get(4)?,
        started_at: r.get(5)?,
        finished_at: r.get(6)?,
        exit_code: r.get(7)?,
        error: r.get(8)?,
        spec: r.get(9)?,
        files: serde_json::from_str(&files).unwrap_or_default(),
        attempts: r.get(11)?,
    })
}

fn frame_of(r: &rusqlite::Row) -> rusqlite::Result<FrameRow> {
    let json = |i: usize| -> rusqlite::Result<serde_json::Value> {
        let s: Option<String> = r.get(i)?;
        Ok(s.and_then(|s| serde_json::from_str(&s).ok()).unwrap_or(serde_json::Value::Null))
    };
    Ok(FrameRow {
        frame: r.get(0)?,
        state: r.get(1)?,
        passed: r.get::<_, Option<i64>>(2)?.map(|p| p != 0),
        checks: json(3)?,
        timings_ms: json(4)?,
        skipped: r.get::<_, i64>(5)? != 0,
        exr_sha256: r.get(6)?,
        png_sha256: r.get(7)?,
        error: r.get(8)?,
    })
}

/// The database. Writes go through one connection (SQLite has one writer anyway); reads
/// use a few more, which WAL lets run beside the writer: a reader sees the last committed
/// state and never waits for a write transaction in progress.
pub(crate) struct Store {
    writer: Mutex<Connection>,
    readers: Vec<Mutex<Connection>>,
    /// The next reader to wait on when all are busy (round robin).
    next_reader: std::sync::atomic::AtomicUsize,
    /// The id of the newest event; SSE streams wait on its changes.
    pub(crate) last_event: tokio::sync::watch::Sender<i64>,
    /// Each job's newest event id: its version. Every change to a job or its frames adds an
    /// event in the same transaction, so a job view built at version v is current until the
    /// job's version moves (the API caches views on this, see `views`).
    versions: Mutex<HashMap<String, i64>>,
}

fn open_connection(path: &Path) -> Result<Connection> {
    let c = Connection::open(path)?;
    c.busy_timeout(std::time::Duration::from_secs(10))?;
    c.pragma_update(None, "journal_mode", "WAL")?;
    // With WAL, NORMAL is durable against process crashes (kill -9); FULL adds power loss.
    c.pragma_update(None, "synchronous", "FULL")?;
    c.pragma_update(None, "foreign_keys", "ON")?;
    Ok(c)
}

impl Store {
    pub(crate) fn open(data: &Path) -> Result<Store> {
        let path = data.join("kinetrace.sqlite");
        let writer = open_connection(&path)?;
        writer.execute_batch(SCHEMA)?;
        let readers = (0..4).map(|_| open_connection(&path).map(Mutex::new)).collect::<Result<Vec<_>>>()?;
        let last: i64 = writer.query_row("SELECT COALESCE(MAX(id), 0) FROM events", [], |r| r.get(0))?;
        let versions = writer
            .prepare("SELECT job_id, MAX(id) FROM events GROUP BY job_id")?
            .query_map([], |r| Ok((r.get(0)?, r.get(1)?)))?
            .collect::<rusqlite::Result<HashMap<String, i64>>>()?;
        Ok(Store {
            writer: Mutex::new(writer),
            readers,
            next_reader: std::sync::atomic::AtomicUsize::new(0),
            last_event: tokio::sync::watch::channel(last).0,
            versions: Mutex::new(versions),
        })
    }

    /// The job's version (its newest event id), or `None` when there is no such job. Answered
    /// from memory: no database read.
    pub(crate) fn job_version(&self, id: &str) -> Option<i64> {
        self.versions.lock().unwrap_or_else(|e| e.into_inner()).get(id).copied()
    }

    pub(super) fn read<T>(&self, f: impl FnOnce(&Connection) -> Result<T>) -> Result<T> {
        // Any free reader; when all are busy, wait on the next in turn (queries take
        // microseconds to a millisecond).
        for r in &self.readers {
            if let Ok(c) = r.try_lock() {
                return f(&c);
            }
        }
        let i = self.next_reader.fetch_add(1, std::sync::atomic::Ordering::Relaxed) % self.readers.len();
        let c = self.readers[i].lock().unwrap_or_else(|e| e.into_inner());
        f(&c)
    }

    /// Runs `f` in one write transaction, then moves the versions of the jobs whose events it
    /// added and announces the events.
    pub(super) fn write<T>(&self, f: impl FnOnce(&rusqlite::Transaction) -> Result<T>) -> Result<T> {
        let mut c = self.writer.lock().unwrap_or_else(|e| e.into_inner());
        let tx = c.transaction_with_behavior(rusqlite::TransactionBehavior::Immediate)?;
        let before: i64 = tx.query_row("SELECT COALESCE(MAX(id), 0) FROM events", [], |r| r.get(0))?;
        let out = f(&tx)?;
        let touched = tx
            .prepare("SELECT job_id, MAX(id) FROM events WHERE id > ?1 GROUP BY job_id")?
            .query_map([before], |r| Ok((r.get::<_, String>(0)?, r.get::<_, i64>(1)?)))?
            .collect::<rusqlite::Result<Vec<_>>>()?;
        tx.commit()?;
        let last = touched.iter().map(|t| t.1).max().unwrap_or(before);
        {
            let mut versions = self.versions.lock().unwrap_or_else(|e| e.into_inner());
            for (job, v) in touched {
                versions.insert(job, v);
            }
        }
        self.last_event.send_if_modified(|v| {
            let changed = *v != last;
            *v = last;
            changed
        });
        Ok(out)
    }

    pub(super) fn event(tx: &Connection, job_id: &str, kind: &str, data: serde_json::Value) -> Result<()> {
        tx.execute(
            "INSERT INTO events (job_id, kind, at, data) VALUES (?1, ?2, ?3, ?4)",
            params![job_id, kind, now(), data.to_string()],
        )?;
        Ok(())
    }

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
                "SELECT frame, state, passed, checks, timings, skipped, exr_sha256, png_sha256, error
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
                "SELECT frame, state, passed, checks, timings, skipped, exr_sha256, png_sha256, error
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
        progress: (i64, i64),
    ) -> Result<()> {
        self.write(|tx| {
            tx.execute(
                "UPDATE frames SET state = 'done', passed = ?3, checks = ?4, timings = ?5, skipped = ?6,
                 exr_sha256 = ?7, png_sha256 = ?8, error = NULL WHERE job_id = ?1 AND frame = ?2",
                params![
                    job_id,
                    frame,
                    passed as i64,
                    checks.to_string(),
                    timings.to_string(),
                    skipped as i64,
                    exr_sha256,
                    png_sha256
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

    pub(crate) fn cancel_requested(&self, job_id: &str) -> Result<bool> {
        self.read(|c| {
            Ok(c.query_row("SELECT cancel_requested FROM jobs WHERE id = ?1", [job_id], |r| r.get::<_, i64>(0))? != 0)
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
    use super::*;

    fn store() -> (tempfile::TempDir, Store) {
        let dir = tempfile::tempdir().unwrap();
        let s = Store::open(dir.path()).unwrap();
        (dir, s)
    }

    fn add(s: &Store, id: &str, priority: i64) {
        let files = BTreeMap::new();
        s.insert_job(&NewJob {
            id,
            name: "j",
            priority,
            spec: "{}",
            files: &files,
            idempotency_key: None,
            frames: &[1, 2],
        })
        .unwrap();
    }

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
            s.frame_done("a", 1, true, &v, &v, false, "00", None, (1, 2)).unwrap();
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

    #[test]
    fn reads_do_not_wait_for_a_write_transaction_in_progress() {
        let (dir, s) = store();
        add(&s, "a", 50);
        // Another connection holds the write lock, with an uncommitted change.
        let mut other = open_connection(&dir.path().join("kinetrace.sqlite")).unwrap();
        let tx = other.transaction_with_behavior(rusqlite::TransactionBehavior::Immediate).unwrap();
        tx.execute("UPDATE jobs SET priority = 99 WHERE id = 'a'", []).unwrap();
        let t = std::time::Instant::now();
        let j = s.job("a").unwrap().unwrap();
        assert_eq!(j.priority, 50, "readers see the last committed state");
        assert_eq!(s.frame_counts("a").unwrap().queued, 2);
        // The busy timeout is 10 s; a reader that waited for the writer would take that long.
        assert!(t.elapsed() < std::time::Duration::from_secs(2), "{:?}", t.elapsed());
        tx.commit().unwrap();
        assert_eq!(s.job("a").unwrap().unwrap().priority, 99);
    }

    #[test]
    fn a_job_version_moves_with_each_change_and_survives_a_reopen() {
        let dir = tempfile::tempdir().unwrap();
        let v0 = {
            let s = Store::open(dir.path()).unwrap();
            add(&s, "a", 50);
            add(&s, "b", 50);
            let v0 = s.job_version("a").unwrap();
            s.set_priority("a", 60).unwrap();
            let v1 = s.job_version("a").unwrap();
            assert!(v1 > v0);
            assert_eq!(s.job_version("b"), Some(v0 + 1), "another job's change leaves b alone");
            s.claim_next().unwrap();
            s.frame_running("a", 1).unwrap();
            let v2 = s.job_version("a").unwrap();
            assert!(v2 > v1, "a frame starting moves the version");
            assert_eq!(s.job_version("nope"), None);
            v2
        };
        let s = Store::open(dir.path()).unwrap();
        assert_eq!(s.job_version("a"), Some(v0));
    }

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
        s.frame_done("a", 2, true, &v, &v, false, "00", None, (1, 9)).unwrap();
        s.frame_done("a", 5, false, &v, &v, false, "00", None, (2, 9)).unwrap();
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
