//! The farm jobs the service handed a job to (`--executor slurm`): one row per running job,
//! `farm_runs (job_id, engine, farm_id, chunks, submitted_at)`, written in the transaction
//! that records the submission (with a `farm_submitted` event), removed when the job ends.
//! A restarted server reads them back and re-attaches instead of submitting again.

use rusqlite::{OptionalExtension, params};

use super::store::{Result, Store, now};

/// A job handed to a farm.
#[derive(Debug, Clone, PartialEq, serde::Serialize, utoipa::ToSchema)]
pub(crate) struct FarmRun {
    #[serde(skip)]
    pub(crate) job_id: String,
    /// `slurm`.
    pub(crate) engine: String,
    /// The farm's id of the job (Slurm: the array's job id).
    pub(crate) farm_id: String,
    /// Tasks (chunks of frames) the job was split into.
    pub(crate) chunks: i64,
    /// Unix seconds.
    pub(crate) submitted_at: f64,
}

impl Store {
    /// Records that `job_id` was submitted to the farm as `farm_id`.
    pub(crate) fn set_farm_run(&self, job_id: &str, engine: &str, farm_id: &str, chunks: i64) -> Result<()> {
        self.write(|tx| {
            tx.execute(
                "INSERT OR REPLACE INTO farm_runs (job_id, engine, farm_id, chunks, submitted_at)
                 VALUES (?1, ?2, ?3, ?4, ?5)",
                params![job_id, engine, farm_id, chunks, now()],
            )?;
            Self::event(
                tx,
                job_id,
                "farm_submitted",
                serde_json::json!({ "engine": engine, "farm_id": farm_id, "chunks": chunks }),
            )
        })
    }

    pub(crate) fn farm_run(&self, job_id: &str) -> Result<Option<FarmRun>> {
        self.read(|c| {
            Ok(c.query_row(
                "SELECT job_id, engine, farm_id, chunks, submitted_at FROM farm_runs WHERE job_id = ?1",
                [job_id],
                farm_run_of,
            )
            .optional()?)
        })
    }

    /// The farm runs of jobs that are running (the ones to track).
    pub(crate) fn running_farm_runs(&self) -> Result<Vec<FarmRun>> {
        self.read(|c| {
            let mut q = c.prepare(
                "SELECT f.job_id, f.engine, f.farm_id, f.chunks, f.submitted_at FROM farm_runs f
                 JOIN jobs j ON j.id = f.job_id WHERE j.state = 'running' ORDER BY f.submitted_at",
            )?;
            Ok(q.query_map([], farm_run_of)?.collect::<rusqlite::Result<Vec<_>>>()?)
        })
    }

    /// The job's farm run has ended (the job is finished or goes back to the queue).
    pub(crate) fn drop_farm_run(&self, job_id: &str) -> Result<()> {
        self.write(|tx| {
            tx.execute("DELETE FROM farm_runs WHERE job_id = ?1", [job_id])?;
            Ok(())
        })
    }
}

fn farm_run_of(r: &rusqlite::Row) -> rusqlite::Result<FarmRun> {
    Ok(FarmRun { job_id: r.get(0)?, engine: r.get(1)?, farm_id: r.get(2)?, chunks: r.get(3)?, submitted_at: r.get(4)? })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::serve::store::NewJob;

    #[test]
    fn a_restart_keeps_jobs_on_the_farm_running_and_requeues_the_rest() {
        let dir = tempfile::tempdir().unwrap();
        {
            let s = Store::open(dir.path()).unwrap();
            let files = Default::default();
            for id in ["a", "b"] {
                let j = NewJob {
                    id,
                    name: "j",
                    priority: 50,
                    spec: "{}",
                    files: &files,
                    idempotency_key: None,
                    request_sha256: "",
                    warnings: &[],
                    frames: &[1],
                };
                s.insert_job(&j, 100).unwrap();
                s.claim_next().unwrap().unwrap();
            }
            let v = s.job_version("a").unwrap();
            s.set_farm_run("a", "slurm", "4242", 3).unwrap();
            assert!(s.job_version("a").unwrap() > v, "the submission is an event");
        }
        let s = Store::open(dir.path()).unwrap();
        assert_eq!(s.recover(true).unwrap().requeued, ["b"], "only b, which never reached the farm, is requeued");
        assert_eq!(s.job("a").unwrap().unwrap().state, "running");
        assert_eq!(s.job("b").unwrap().unwrap().state, "queued");
        let runs = s.running_farm_runs().unwrap();
        assert_eq!(runs.len(), 1);
        assert_eq!((runs[0].farm_id.as_str(), runs[0].chunks), ("4242", 3));
        s.drop_farm_run("a").unwrap();
        assert_eq!(s.farm_run("a").unwrap(), None);
        // The local executor takes everything back.
        s.set_farm_run("a", "slurm", "4243", 1).unwrap();
        assert_eq!(s.recover(false).unwrap().requeued, ["a"]);
        assert_eq!(s.farm_run("a").unwrap(), None);
    }
}
