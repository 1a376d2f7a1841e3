//! Errors of the jobs layer. Each variant maps to one process exit code at the edge
//! (see `server`): bad input is 2, everything else that stops a run is 1. A run that
//! finishes with failed checks is not an error: its report says so (exit code 3).
//!
//! Bad input is an [`InputError`]: every [`Problem`] found, each with its kind, file, line,
//! field path, message and source kept apart, so the CLI can print them as sentences and the
//! REST API can send them as JSON (`server/src/serve/api.rs`). Nothing here names a
//! command-line flag: a problem with an option names the option's field (`threads`), and
//! the CLI words it as its flag.

use std::fmt;
use std::path::{Path, PathBuf};

/// One thing wrong with the input: `anim`'s located error, which the whole workspace uses
/// for a problem with a file or a field (kind, file, line, field path, message, source).
pub use anim::error::{Error as Problem, ErrorKind, FieldPath, Segment};

/// Everything wrong with an input, in the order found; never empty. Where the user fixes a
/// file (a job document), every problem is collected, not only the first.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}", Lines(&self.problems))]
pub struct InputError {
    problems: Vec<Problem>,
}

impl InputError {
    /// The error of `problems`; `None` when there are none.
    pub fn new(problems: Vec<Problem>) -> Option<InputError> {
        (!problems.is_empty()).then_some(InputError { problems })
    }

    /// Every problem, in the order found.
    pub fn problems(&self) -> &[Problem] {
        &self.problems
    }

    /// The problems, to be moved elsewhere.
    pub fn into_problems(self) -> Vec<Problem> {
        self.problems
    }

    /// Each problem with `f` applied (to name a file, to put a field under a prefix).
    pub fn map(self, f: impl FnMut(Problem) -> Problem) -> InputError {
        InputError { problems: self.problems.into_iter().map(f).collect() }
    }
}

impl From<Problem> for InputError {
    fn from(p: Problem) -> Self {
        InputError { problems: vec![p] }
    }
}

/// `motion slice k: ` before a slice's error, nothing otherwise.
struct SliceLabel(Option<usize>);

impl fmt::Display for SliceLabel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.0 {
            Some(k) => write!(f, "motion slice {k}: "),
            None => Ok(()),
        }
    }
}

/// Problems one per line.
struct Lines<'a>(&'a [Problem]);

impl fmt::Display for Lines<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, p) in self.0.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            write!(f, "{p}")?;
        }
        Ok(())
    }
}

/// Why a job could not be loaded or run.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum JobError {
    /// The job, a file it names, or an option is wrong: every problem found.
    #[error(transparent)]
    Input(#[from] InputError),
    /// Writing output failed (disk full, no permission, an encoder's error, ...).
    #[error("cannot write {}: {source}", path.display())]
    Output {
        /// The file or folder that could not be written.
        path: PathBuf,
        /// What the operating system or the encoder said.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// The renderer refused the scene or failed on a frame.
    #[error("rendering frame {frame} failed: {}{source}", SliceLabel(*slice))]
    Render {
        /// The frame being rendered.
        frame: i64,
        /// The motion-blur slice, when the failure was in one.
        slice: Option<usize>,
        /// The renderer's error.
        #[source]
        source: raytracer::RenderError,
    },
    /// The camera could not be placed on its glTF node in a frame's pose (a degenerate node
    /// matrix).
    #[error("rendering frame {frame} failed: {}{source}", SliceLabel(*slice))]
    Camera {
        /// The frame being rendered.
        frame: i64,
        /// The motion-blur slice, when the failure was in one.
        slice: Option<usize>,
        /// Why the camera cannot be placed (boxed: the variant would make every `JobError`
        /// large).
        #[source]
        source: Box<anim::Error>,
    },
    /// The worker threads of a run could not be started.
    #[error("cannot start {threads} worker threads: {source}")]
    Threads {
        /// How many were asked for.
        threads: usize,
        /// What rayon said.
        #[source]
        source: rayon::ThreadPoolBuildError,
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
    /// A one-problem input error with only a message (the kind is
    /// [`ErrorKind::InvalidValue`]).
    pub fn input(message: impl fmt::Display) -> Self {
        Problem::new(message.to_string()).into()
    }

    /// A one-problem input error about the field `field` (`threads`, `render.camera.name`).
    pub fn field(field: impl Into<FieldPath>, message: impl fmt::Display) -> Self {
        Problem::field(field, message.to_string()).into()
    }

    /// A one-problem input error: `file` cannot be read.
    pub fn unreadable(file: &Path, what: &str, err: std::io::Error) -> Self {
        Problem::new(format!("cannot read {what}: {err}")).kind(ErrorKind::Io).in_file(file).with_source(err).into()
    }

    /// Writing `path` failed with `source`.
    pub fn output(path: impl Into<PathBuf>, source: impl std::error::Error + Send + Sync + 'static) -> Self {
        JobError::Output { path: path.into(), source: Box::new(source) }
    }

    /// Whether this is the user's input (exit code 2) rather than a failure (1).
    pub fn is_input(&self) -> bool {
        matches!(self, JobError::Input(_))
    }

    /// The problems of an input error; empty for the other variants.
    pub fn problems(&self) -> &[Problem] {
        match self {
            JobError::Input(i) => i.problems(),
            _ => &[],
        }
    }

    /// An input error with `f` applied to each problem; other errors unchanged.
    pub fn map_problems(self, f: impl FnMut(Problem) -> Problem) -> Self {
        match self {
            JobError::Input(i) => JobError::Input(i.map(f)),
            e => e,
        }
    }
}

impl From<Problem> for JobError {
    fn from(p: Problem) -> Self {
        JobError::Input(p.into())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::error::Error as _;

    #[test]
    fn an_input_error_keeps_every_problem_apart_and_prints_one_per_line() {
        let e = InputError::new(vec![
            Problem::field("render.spp", "must be between 1 and 65536, got 0").in_file(Path::new("job.json")),
            Problem::not_found("clip.channels[0].joint", "the rig has no joint named 'elbow'"),
        ])
        .unwrap();
        assert_eq!(
            e.to_string(),
            "job.json: render.spp: must be between 1 and 65536, got 0\n\
             clip.channels[0].joint: the rig has no joint named 'elbow'"
        );
        assert_eq!(e.problems()[1].kind, ErrorKind::NotFound);
        assert_eq!(e.problems()[1].field.segments()[2], Segment::Index(0));
        assert!(InputError::new(Vec::new()).is_none());
        let j = JobError::from(e);
        assert!(j.is_input() && j.problems().len() == 2);
    }

    #[test]
    fn render_and_output_failures_keep_their_source() {
        let e = JobError::Render { frame: 3, slice: None, source: raytracer::RenderError::Stopped };
        assert_eq!(e.to_string(), "rendering frame 3 failed: rendering was stopped");
        assert!(e.source().unwrap().downcast_ref::<raytracer::RenderError>().is_some());
        assert!(!e.is_input() && e.problems().is_empty());
        let e = JobError::output("/out/a.exr", std::io::Error::from(std::io::ErrorKind::StorageFull));
        assert!(e.to_string().starts_with("cannot write /out/a.exr: "), "{e}");
        let io = e.source().unwrap().downcast_ref::<std::io::Error>().unwrap();
        assert_eq!(io.kind(), std::io::ErrorKind::StorageFull);
    }

    #[test]
    fn an_unreadable_file_keeps_the_io_error() {
        let missing = Path::new("/nonexistent/job.json");
        let e = JobError::unreadable(missing, "the job file", std::fs::read(missing).unwrap_err());
        let p = &e.problems()[0];
        assert_eq!((p.kind, p.file.as_deref()), (ErrorKind::Io, Some(missing)));
        assert!(p.source().unwrap().downcast_ref::<std::io::Error>().is_some());
        assert!(e.to_string().starts_with("/nonexistent/job.json: cannot read the job file: "), "{e}");
    }
}
