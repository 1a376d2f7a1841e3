//! Errors of the jobs layer. Each variant maps to one process exit code at the edge
//! (see `server`): bad input is 2, everything else that stops a run is 1. A run that
//! finishes with failed checks is not an error: its report says so (exit code 3).

use std::path::PathBuf;

/// Why a job could not be loaded or run.
#[derive(Debug, thiserror::Error)]
pub enum JobError {
    /// The job, a file it names, or a command-line argument is wrong.
    #[error("{0}")]
    Input(String),
    /// Writing output failed (disk full, no permission, ...).
    #[error("cannot write {}: {message}", path.display())]
    Output {
        /// The file or folder that could not be written.
        path: PathBuf,
        /// What the operating system or encoder said.
        message: String,
    },
    /// The renderer refused the scene or failed.
    #[error("rendering frame {frame} failed: {message}")]
    Render {
        /// The frame being rendered; 0 when the failure came before any frame (starting the
        /// worker threads).
        frame: i64,
        /// What went wrong.
        message: String,
    },
    /// The run's [`CancelToken`](crate::CancelToken) was raised; `done` frames had finished
    /// (they stay on disk with their records), the frame in flight was dropped.
    #[error("the run was stopped after {done} finished frame(s)")]
    Cancelled {
        /// Frames finished before the stop.
        done: usize,
    },
}

impl JobError {
    /// An [`JobError::Input`] error with `message`.
    pub fn input(message: impl std::fmt::Display) -> Self {
        JobError::Input(message.to_string())
    }

    /// Whether this is the user's input (exit code 2) rather than a failure (1).
    pub fn is_input(&self) -> bool {
        matches!(self, JobError::Input(_))
    }
}

impl From<anim::Error> for JobError {
    fn from(e: anim::Error) -> Self {
        JobError::Input(e.to_string())
    }
}
