//! How a job's run ended, as the store records it: the one outcome model of
//! [`jobs::outcome`] (the CLI's exit codes) with what the service adds, a message and the
//! frame that failed, or the job given back to the queue. The local worker, the Slurm
//! executor and the cancel routes all end jobs through it, so a job that exits 3 on the command
//! line is `completed` with exit code 3 here, and a canceled one exits 143 as `render` does on
//! SIGTERM.

use jobs::{ChecksExit, Outcome};

use super::store::{Result, Store};

/// How a job's run ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) enum JobEnd {
    /// The run ended with `outcome`.
    Ran {
        /// The outcome, which gives the state and the exit code.
        outcome: Outcome,
        /// What the job view says about it (none when every check passed).
        error: Option<String>,
        /// The frame to mark failed, when one frame's failure ended the run.
        frame: Option<i64>,
    },
    /// Not ended: given back to the queue (the server is stopping, the disk is full), keeping
    /// its finished frames.
    Requeued,
}

impl JobEnd {
    /// Every frame rendered; `frames_failed` failed a check.
    pub(crate) fn rendered(frames_failed: &[i64]) -> JobEnd {
        let outcome = Outcome::of_checks(frames_failed);
        let error =
            (!frames_failed.is_empty()).then(|| format!("{} frame(s) failed their checks", frames_failed.len()));
        JobEnd::Ran { outcome, error, frame: None }
    }

    /// The job's input is wrong: `message` says how (retrying will not help).
    pub(crate) fn bad_input(message: impl Into<String>) -> JobEnd {
        JobEnd::Ran { outcome: Outcome::BadInput, error: Some(message.into()), frame: None }
    }

    /// The run failed for a reason worth retrying, at `frame` when one is known.
    pub(crate) fn failed(message: impl Into<String>, frame: Option<i64>) -> JobEnd {
        JobEnd::Ran { outcome: Outcome::Failed, error: Some(message.into()), frame }
    }

    /// Canceled by a client's request.
    pub(crate) fn canceled() -> JobEnd {
        JobEnd::Ran {
            outcome: Outcome::Stopped { terminated: true },
            error: Some("canceled by request".into()),
            frame: None,
        }
    }

    /// The job state the store records.
    pub(crate) fn state(&self) -> &'static str {
        match self {
            JobEnd::Ran { outcome: Outcome::Passed | Outcome::ChecksFailed { .. }, .. } => "completed",
            JobEnd::Ran { outcome: Outcome::BadInput | Outcome::Failed, .. } => "failed",
            JobEnd::Ran { outcome: Outcome::Stopped { .. }, .. } => "canceled",
            JobEnd::Requeued => "queued",
        }
    }

    /// The exit code the job view shows: `render`'s for the same outcome (failed checks exit
    /// 3; the service always reports the verdict).
    pub(crate) fn exit_code(&self) -> Option<i64> {
        match self {
            JobEnd::Ran { outcome, .. } => Some(i64::from(outcome.exit_code(ChecksExit::Fail))),
            JobEnd::Requeued => None,
        }
    }

    /// The message, if any.
    pub(crate) fn error(&self) -> Option<&str> {
        match self {
            JobEnd::Ran { error, .. } => error.as_deref(),
            JobEnd::Requeued => None,
        }
    }

    /// Records the end of `job_id`'s run.
    pub(crate) fn record(&self, store: &Store, job_id: &str) -> Result<()> {
        let frame = match self {
            JobEnd::Ran { frame, .. } => *frame,
            JobEnd::Requeued => None,
        };
        store.finish_job(job_id, self.state(), self.exit_code(), self.error(), frame)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_end_has_the_state_and_exit_code_of_the_cli() {
        assert_eq!((JobEnd::rendered(&[]).state(), JobEnd::rendered(&[]).exit_code()), ("completed", Some(0)));
        let checks = JobEnd::rendered(&[4, 5]);
        assert_eq!((checks.state(), checks.exit_code()), ("completed", Some(3)));
        assert_eq!(checks.error(), Some("2 frame(s) failed their checks"));
        let bad = JobEnd::bad_input("job: rig.path: no such file");
        assert_eq!((bad.state(), bad.exit_code()), ("failed", Some(2)));
        let failed = JobEnd::failed("disk", Some(3));
        assert_eq!((failed.state(), failed.exit_code()), ("failed", Some(1)));
        assert_eq!((JobEnd::canceled().state(), JobEnd::canceled().exit_code()), ("canceled", Some(143)));
        assert_eq!((JobEnd::Requeued.state(), JobEnd::Requeued.exit_code()), ("queued", None));
    }
}
