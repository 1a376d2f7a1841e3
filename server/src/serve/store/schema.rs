//! The tables (jobs, frames, events, farm runs), the rows read from them, and opening the
//! database: WAL mode, a busy timeout, foreign keys on; the schema is created when missing
//! (`CREATE ... IF NOT EXISTS`), so opening an existing database keeps its contents.

use std::collections::{BTreeMap, HashMap};
use std::path::Path;
use std::sync::Mutex;

use rusqlite::Connection;
use serde::Serialize;

use super::{Result, Store};

/// The states of a job, in the order of its life.
pub(crate) const JOB_STATES: [&str; 5] = ["queued", "running", "completed", "failed", "canceled"];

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
    /// sha256 over the submission that made the job (see [`NewJob::request_sha256`]).
    pub(crate) request_sha256: Option<String>,
    /// What loading the job warned of.
    pub(crate) warnings: Vec<String>,
}

/// One frame of a job.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub(crate) struct FrameRow {
    pub(crate) frame: i64,
    /// queued, running, done, failed or canceled.
    #[schema(value_type = crate::serve::api::FrameStateName)]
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
    /// The check overlay (`?format=checks`, the CLI's `<stem>.checks.png`), when one was written.
    pub(crate) checks_png_sha256: Option<String>,
    /// The validation masks the frame's EXR carries as channels (`check.intersection`,
    /// `check.volume`: per pixel, the check's value on the face it shows).
    pub(crate) masks: Vec<&'static str>,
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
    /// sha256 over the submission (document and files), to tell a retried submission from a
    /// different one reusing its key.
    pub(crate) request_sha256: &'a str,
    pub(crate) frames: &'a [i64],
    /// What loading the job warned of (`JobView::warnings`).
    pub(crate) warnings: &'a [String],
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
    checks_png_sha256 TEXT,
    PRIMARY KEY (job_id, frame)
) WITHOUT ROWID;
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

/// Columns added to `jobs` after its first version, each with its definition: added to an
/// older database when it is opened (SQLite's `ALTER TABLE ADD COLUMN` keeps every row).
const ADDED_JOB_COLUMNS: [(&str, &str); 6] = [
    // What loading the job warned of, a JSON list of sentences.
    ("warnings", "TEXT"),
    // The frames as runs (frame_list.rs); NULL for jobs stored with a row per frame.
    ("frame_list", "TEXT"),
    ("rest_state", "TEXT NOT NULL DEFAULT 'queued'"),
    ("request_sha256", "TEXT"),
    // Starts in a row that ended with the server dying, no frame finished in between.
    ("crashes", "INTEGER NOT NULL DEFAULT 0"),
    // Whether a frame finished since the job was last claimed.
    ("progressed", "INTEGER NOT NULL DEFAULT 0"),
];

/// The columns [`job_of`] reads, in its order.
pub(super) const JOB_COLUMNS: &str = "id, name, state, priority, created_at, started_at, finished_at, exit_code, \
     error, spec, files, attempts, request_sha256, warnings";

/// A [`JobRow`] from a row of [`JOB_COLUMNS`].
pub(super) fn job_of(r: &rusqlite::Row) -> rusqlite::Result<JobRow> {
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
        request_sha256: r.get(12)?,
        warnings: r.get::<_, Option<String>>(13)?.and_then(|w| serde_json::from_str(&w).ok()).unwrap_or_default(),
    })
}

/// The columns [`frame_of`] reads, in its order.
pub(super) const FRAME_COLUMNS: &str =
    "frame, state, passed, checks, timings, skipped, exr_sha256, png_sha256, error, checks_png_sha256";

impl FrameRow {
    /// A frame that has no row yet: in the job's rest state, with nothing recorded.
    pub(super) fn rowless(frame: i64, state: &str) -> FrameRow {
        FrameRow {
            frame,
            state: state.to_string(),
            passed: None,
            checks: serde_json::Value::Null,
            timings_ms: serde_json::Value::Null,
            skipped: false,
            exr_sha256: None,
            png_sha256: None,
            checks_png_sha256: None,
            masks: Vec::new(),
            error: None,
        }
    }
}

/// A [`FrameRow`] from [`FRAME_COLUMNS`].
pub(super) fn frame_of(r: &rusqlite::Row) -> rusqlite::Result<FrameRow> {
    let json = |i: usize| -> rusqlite::Result<serde_json::Value> {
        let s: Option<String> = r.get(i)?;
        Ok(s.and_then(|s| serde_json::from_str(&s).ok()).unwrap_or(serde_json::Value::Null))
    };
    let checks = json(3)?;
    Ok(FrameRow {
        frame: r.get(0)?,
        state: r.get(1)?,
        passed: r.get::<_, Option<i64>>(2)?.map(|p| p != 0),
        masks: crate::serve::outputs::mask_channels(&checks),
        checks,
        timings_ms: json(4)?,
        skipped: r.get::<_, i64>(5)? != 0,
        exr_sha256: r.get(6)?,
        png_sha256: r.get(7)?,
        error: r.get(8)?,
        checks_png_sha256: r.get(9)?,
    })
}

/// One connection to the database at `path`, set up as every connection of the store is.
pub(super) fn open_connection(path: &Path) -> Result<Connection> {
    let c = Connection::open(path)?;
    c.busy_timeout(std::time::Duration::from_secs(10))?;
    c.pragma_update(None, "journal_mode", "WAL")?;
    // With WAL, NORMAL is durable against process crashes (kill -9); FULL adds power loss.
    c.pragma_update(None, "synchronous", "FULL")?;
    c.pragma_update(None, "foreign_keys", "ON")?;
    Ok(c)
}

/// Brings an older database's `jobs` table up to [`ADDED_JOB_COLUMNS`].
fn add_missing_columns(c: &Connection) -> Result<()> {
    let have: Vec<String> = c
        .prepare("SELECT name FROM pragma_table_info('jobs')")?
        .query_map([], |r| r.get(0))?
        .collect::<rusqlite::Result<_>>()?;
    for (name, definition) in ADDED_JOB_COLUMNS {
        if !have.iter().any(|h| h == name) {
            c.execute_batch(&format!("ALTER TABLE jobs ADD COLUMN {name} {definition}"))?;
        }
    }
    Ok(())
}

impl Store {
    /// Opens (or creates) `DATA/kinetrace.sqlite`: one writer, four readers, and the event
    /// counters (the newest event, each job's version) read back from the events.
    pub(crate) fn open(data: &Path) -> Result<Store> {
        let path = data.join("kinetrace.sqlite");
        let writer = open_connection(&path)?;
        writer.execute_batch(SCHEMA)?;
        add_missing_columns(&writer)?;
        // Databases made before the overlay was stored lack its column.
        if writer.prepare("SELECT checks_png_sha256 FROM frames LIMIT 0").is_err() {
            writer.execute_batch("ALTER TABLE frames ADD COLUMN checks_png_sha256 TEXT")?;
        }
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
}
