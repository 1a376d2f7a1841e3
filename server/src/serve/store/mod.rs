//! The service's state: jobs, their frames and their events, in one SQLite database
//! (`DATA/kinetrace.sqlite`, WAL mode). Every change is one transaction, so a `kill -9` at
//! any moment leaves a consistent database; [`Store::recover`] puts the jobs that were running
//! back in the queue at the next start.
//!
//! States follow Flamenco's small job model (see `../shared/notes/farm.md` 1.1): a job is
//! `queued -> running -> completed | failed | canceled`, and `retry` puts a failed or
//! canceled job back to `queued`, where only its unfinished frames run again. A frame is
//! `queued`, `running`, `done`, `failed` or `canceled`.
//!
//! The store is a folder along its seams:
//! * `schema`: the tables, the rows read from them, and opening (creating) the database;
//! * `reads`: what the API and the views ask (jobs, pages of frames, counts, events), on
//!   the pool of readers;
//! * `transitions`: every change, each one write transaction with its events (submit,
//!   claim, frame running/done, finish, cancel, retry, priority, recover at start).
//!
//! This file holds the connections and the two ways in: [`Store::read`] and [`Store::write`].

mod reads;
mod schema;
mod transitions;

use std::collections::HashMap;
use std::sync::Mutex;
use std::time::{SystemTime, UNIX_EPOCH};

use rusqlite::{Connection, params};

mod frame_list;

pub(crate) use schema::{EventRow, FrameCounts, FrameRow, JOB_STATES, JobRow, NewJob};
pub(crate) use transitions::{CRASH_LIMIT, Inserted};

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

impl Store {
    /// The job's version (its newest event id), or `None` when there is no such job. Answered
    /// from memory: no database read.
    pub(crate) fn job_version(&self, id: &str) -> Option<i64> {
        self.versions.lock().unwrap_or_else(|e| e.into_inner()).get(id).copied()
    }

    /// Forgets a deleted job's version.
    pub(super) fn forget_version(&self, id: &str) {
        self.versions.lock().unwrap_or_else(|e| e.into_inner()).remove(id);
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
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;

    use super::schema::open_connection;
    use super::*;

    /// A new store in a temporary folder (kept alive by the returned guard).
    pub(super) fn store() -> (tempfile::TempDir, Store) {
        let dir = tempfile::tempdir().unwrap();
        let s = Store::open(dir.path()).unwrap();
        (dir, s)
    }

    /// Submits job `id` with frames 1 and 2.
    pub(super) fn add(s: &Store, id: &str, priority: i64) {
        let files = BTreeMap::new();
        s.insert_job(
            &NewJob {
                id,
                name: "j",
                priority,
                spec: "{}",
                files: &files,
                idempotency_key: None,
                request_sha256: "",
                warnings: &[],
                frames: &[1, 2],
            },
            100,
        )
        .unwrap();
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
}
