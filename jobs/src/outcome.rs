//! How a run ended, and the exit code that says so: one model for every channel (the CLI's
//! `render` and `merge`, the service's local worker and its Slurm executor), so a job that
//! exits 3 on the command line is "checks failed" in the service and on the farm.
//!
//! | outcome | exit code | retry? |
//! |---|---|---|
//! | every frame rendered, every check passed | 0 | - |
//! | bad input or usage (a job file, a flag) | 2 | no |
//! | every frame rendered, a check failed | 3 (0 under [`ChecksExit::Report`]) | no |
//! | anything else failed (a full disk, frames missing after a farm run) | 1 | yes |
//! | stopped by SIGINT / SIGTERM | 130 / 143 | - |

use crate::error::JobError;

/// What a run whose frames all rendered exits with when checks failed.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum ChecksExit {
    /// Exit 3: the checks' verdict is the run's.
    #[default]
    Fail,
    /// Exit 0: the frames rendered; the verdict stays in the report (farm tasks, so that the
    /// merge step decides).
    Report,
}

/// How a run ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Outcome {
    /// Every frame rendered and passed its checks.
    Passed,
    /// Every frame rendered; these frames failed a check.
    ChecksFailed {
        /// The frames whose checks failed, in order.
        frames: Vec<i64>,
    },
    /// The input was wrong (a job file, a case, an option): retrying will not help.
    BadInput,
    /// Anything else failed; worth retrying.
    Failed,
    /// Stopped by a signal: SIGTERM (`terminated`) or SIGINT.
    Stopped {
        /// Whether it was SIGTERM (143) rather than SIGINT (130).
        terminated: bool,
    },
}

impl Outcome {
    /// The outcome of a run whose frames all rendered, from the frames that failed a check.
    pub fn of_checks(frames_failed: &[i64]) -> Outcome {
        if frames_failed.is_empty() {
            Outcome::Passed
        } else {
            Outcome::ChecksFailed { frames: frames_failed.to_vec() }
        }
    }

    /// The outcome of a run that stopped with `e`.
    pub fn of_error(e: &JobError) -> Outcome {
        match e {
            JobError::Input(_) => Outcome::BadInput,
            JobError::Cancelled { .. } => Outcome::Stopped { terminated: true },
            _ => Outcome::Failed,
        }
    }

    /// The exit code, with failed checks exiting as `checks` says.
    pub fn exit_code(&self, checks: ChecksExit) -> u8 {
        match self {
            Outcome::Passed => 0,
            Outcome::ChecksFailed { .. } => match checks {
                ChecksExit::Fail => 3,
                ChecksExit::Report => 0,
            },
            Outcome::BadInput => 2,
            Outcome::Failed => 1,
            Outcome::Stopped { terminated: true } => 143,
            Outcome::Stopped { terminated: false } => 130,
        }
    }

    /// Whether running it again may give another result (only [`Outcome::Failed`]).
    pub fn worth_retrying(&self) -> bool {
        matches!(self, Outcome::Failed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_outcome_has_its_documented_code() {
        let failed = Outcome::of_checks(&[3, 4]);
        assert_eq!(failed, Outcome::ChecksFailed { frames: vec![3, 4] });
        assert_eq!(failed.exit_code(ChecksExit::Fail), 3);
        assert_eq!(failed.exit_code(ChecksExit::Report), 0);
        assert_eq!(Outcome::of_checks(&[]).exit_code(ChecksExit::Fail), 0);
        assert_eq!(Outcome::of_error(&JobError::input("bad")).exit_code(ChecksExit::Fail), 2);
        let disk = JobError::output("/x", std::io::Error::other("disk full"));
        assert_eq!(Outcome::of_error(&disk).exit_code(ChecksExit::Fail), 1);
        assert!(Outcome::of_error(&disk).worth_retrying() && !failed.worth_retrying());
        assert_eq!(Outcome::Stopped { terminated: false }.exit_code(ChecksExit::Fail), 130);
        assert_eq!(Outcome::Stopped { terminated: true }.exit_code(ChecksExit::Fail), 143);
    }
}
