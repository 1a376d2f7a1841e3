//! Job files for the render farms studios already run: kinetrace does not schedule frames
//! across machines itself; it is a renderer any farm manager can run, one
//! `kinetrace render JOB --frames CHUNK` per task, and these exports describe a job to each
//! manager (see `../shared/notes/farm.md`, sections 1 and 6):
//!
//! * [`slurm`]: an sbatch array script (one array task per chunk) that, run with `bash`,
//!   submits itself and a dependent `kinetrace merge` step;
//! * [`openjd`]: an Open Job Description template (AWS Deadline Cloud's format) with a
//!   chunked frame parameter and a merge step;
//! * [`flamenco`]: a Flamenco custom job type (its JavaScript compiler script);
//! * [`k8s`]: a Kubernetes Indexed Job whose completion index picks the chunk.
//!
//! Every export runs the same command lines, so a frame is the same bits whichever farm
//! rendered it, and they all lean on the renderer's contract: frames that already exist
//! and verify are skipped (a resubmitted job renders only what is missing), each chunk
//! writes its own report, `kinetrace merge` joins them, and exit codes say whether a
//! failure is worth retrying (1) or not (2 bad input, 3 a check failed).
//!
//! Failed checks are findings, not task failures ([`ChecksPolicy`]): by default a render
//! task whose frames rendered exits 0 even when their checks failed, and the merge step,
//! which sees every frame the farm job was given, decides the job's verdict.

pub mod chunks;
pub mod flamenco;
pub mod k8s;
pub mod openjd;
pub mod slurm;

use std::path::PathBuf;

pub use chunks::{Chunk, compact_spec, contiguous_spec, plan_chunks};

use jobs::FrameSet;
use jobs::JobError;

/// Who turns failed checks into a failure the farm sees (`farm export --checks`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum ChecksPolicy {
    /// Render tasks succeed when their frames rendered (`render --checks report`); the merge
    /// step exits 3 naming the frames whose checks failed. The default: every frame is
    /// rendered, and the farm still shows the job's checks failed.
    #[default]
    Merge,
    /// Render tasks and the merge exit 0; the verdict is only in the merged report.
    Report,
    /// A render task whose checks fail exits 3 (the farm fails the task, and most farms then
    /// stop the job: frames after it are not rendered), and so does the merge.
    FailTask,
}

impl ChecksPolicy {
    /// The `--checks` words of a render task's command line.
    pub fn render_flags(self) -> &'static [&'static str] {
        match self {
            Self::Merge | Self::Report => &["--checks", "report"],
            Self::FailTask => &[],
        }
    }

    /// The `--checks` words of the merge step's command line.
    pub fn merge_flags(self) -> &'static [&'static str] {
        match self {
            Self::Report => &["--checks", "report"],
            Self::Merge | Self::FailTask => &[],
        }
    }

    /// The policy in words, for the exports' headers.
    pub fn describe(self) -> &'static str {
        match self {
            Self::Merge => {
                "render tasks succeed when their frames rendered, even if checks failed; the merge exits 3 naming the frames whose checks failed"
            }
            Self::Report => "failed checks fail no task; the verdict is in the merged report",
            Self::FailTask => "a render task whose checks fail exits 3, and so does the merge",
        }
    }
}

/// What every export needs to know about the job, with paths as the farm's workers see
/// them (absolute: a farm task does not start in the submitter's folder).
#[derive(Debug, Clone)]
pub struct FarmJob {
    /// The job's name (its output file prefix).
    pub name: String,
    /// The job file.
    pub job_file: PathBuf,
    /// The folder the frames, frame records and chunk reports go to.
    pub out_dir: PathBuf,
    /// The `kinetrace` executable (a path, or a command name found on the workers' PATH).
    pub kinetrace: String,
    /// The job's frames.
    pub frames: FrameSet,
    /// Frames per task.
    pub chunk_size: usize,
    /// Render threads per task (`--threads`); `None`: all the cores a task gets.
    pub threads: Option<usize>,
    /// Which step fails when checks fail.
    pub checks: ChecksPolicy,
}

/// The farm to write a job for, with the settings only that farm has.
#[derive(Debug, Clone)]
pub enum FarmTarget {
    /// A Slurm batch script (`sbatch`) with one array task per chunk.
    Slurm(slurm::SlurmOptions),
    /// An Open Job Description template (AWS Deadline Cloud, the `openjd` CLI).
    Openjd,
    /// A Flamenco job.
    Flamenco,
    /// A Kubernetes indexed Job, one completion index per chunk.
    K8s(k8s::K8sOptions),
}

impl FarmJob {
    /// Checks what every export relies on; errors name the option's field (`chunk`,
    /// `threads`, `kinetrace`, `output_dir`), which the CLI words as its flag.
    pub fn validate(&self) -> Result<(), JobError> {
        if self.name.is_empty() || !self.name.chars().all(|c| c.is_ascii_alphanumeric() || "_-.".contains(c)) {
            return Err(JobError::input(format!(
                "the job name {:?} must be letters, digits, '_', '-' and '.'",
                self.name
            )));
        }
        if self.chunk_size == 0 {
            return Err(JobError::field("chunk", "must be at least 1 frame"));
        }
        if let Some(t) = self.threads {
            jobs::check_threads(t)?;
        }
        if self.kinetrace.trim().is_empty() {
            return Err(JobError::field("kinetrace", "must name the kinetrace executable"));
        }
        // The job file is the command's argument, not an option: its problems have no field.
        for (field, p) in [(None, &self.job_file), (Some("output_dir"), &self.out_dir)] {
            let problem = |message: String| match field {
                Some(f) => JobError::field(f, message),
                None => JobError::input(format!("the job file {message}")),
            };
            let s = p.to_str().ok_or_else(|| problem(format!("{}: is not valid UTF-8", p.display())))?;
            if !p.is_absolute() {
                return Err(problem(format!(
                    "must be an absolute path on the farm (a task does not start in this folder), got {s}"
                )));
            }
            if s.chars().any(char::is_control) {
                return Err(problem(format!("the path {s:?} holds a control character")));
            }
        }
        Ok(())
    }

    /// The job's chunks.
    pub fn chunks(&self) -> Vec<Chunk> {
        plan_chunks(&self.frames, self.chunk_size)
    }

    /// The job file's path as text (validated as UTF-8 when the job was made).
    pub fn job_file_str(&self) -> &str {
        self.job_file.to_str().expect("validated as UTF-8")
    }

    /// The output folder's path as text (validated as UTF-8 when the job was made).
    pub fn out_dir_str(&self) -> &str {
        self.out_dir.to_str().expect("validated as UTF-8")
    }

    /// The arguments of one chunk's render, after the executable.
    pub fn render_args(&self, frames: &str) -> Vec<String> {
        let mut args =
            vec!["render".into(), self.job_file_str().into(), "--frames".into(), frames.into(), "--out".into()];
        args.push(self.out_dir_str().into());
        if let Some(t) = self.threads {
            args.extend(["--threads".into(), t.to_string()]);
        }
        args.extend(self.checks.render_flags().iter().map(|w| w.to_string()));
        args
    }

    /// The arguments of the merge step over `frames` (the frames the farm job was given),
    /// after the executable (`--job` takes the job's name, so jobs sharing an output folder
    /// merge apart).
    pub fn merge_args(&self, frames: &str) -> Vec<String> {
        let mut args = vec!["merge".into(), self.out_dir_str().into(), "--job".into(), self.name.clone()];
        args.extend(["--frames".into(), frames.into()]);
        args.extend(self.checks.merge_flags().iter().map(|w| w.to_string()));
        args
    }

    /// One line that says what the export holds, for the files' headers.
    pub fn summary_line(&self) -> String {
        let n = self.chunks().len();
        format!(
            "job '{}': frames {} ({} frame(s)) in {n} chunk(s) of at most {}",
            self.name,
            compact_spec(self.frames.frames()),
            self.frames.len(),
            self.chunk_size
        )
    }
}

/// Writes the job for `target`: the text of the file to hand to the farm.
pub fn export(target: &FarmTarget, job: &FarmJob) -> Result<String, JobError> {
    job.validate()?;
    match target {
        FarmTarget::Slurm(o) => slurm::export(job, o),
        FarmTarget::Openjd => openjd::export(job),
        FarmTarget::Flamenco => flamenco::export(job),
        FarmTarget::K8s(o) => k8s::export(job, o),
    }
}

/// Quotes a word for a POSIX shell (`sh`, `bash`): plain words stay as they are.
pub(crate) fn sh_quote(word: &str) -> Result<String, JobError> {
    shlex::try_quote(word)
        .map(|q| q.into_owned())
        .map_err(|e| JobError::input(format!("cannot put {word:?} on a shell command line: {e}")))
}

/// A command line for a POSIX shell.
pub(crate) fn sh_join<S: AsRef<str>>(words: &[S]) -> Result<String, JobError> {
    words.iter().map(|w| sh_quote(w.as_ref())).collect::<Result<Vec<_>, _>>().map(|w| w.join(" "))
}

#[cfg(test)]
pub(crate) mod test_job {
    use super::*;

    /// A job to export in unit tests.
    pub(crate) fn job(frames: &str, chunk: usize) -> FarmJob {
        FarmJob {
            name: "leg_walk".into(),
            job_file: "/farm/jobs/leg walk/leg_walk.job.json".into(),
            out_dir: "/farm/out/leg_walk".into(),
            kinetrace: "/opt/kinetrace/bin/kinetrace".into(),
            frames: FrameSet::parse(frames).unwrap(),
            chunk_size: chunk,
            threads: None,
            checks: ChecksPolicy::default(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::test_job::job;
    use super::*;

    #[test]
    fn validation_names_the_option() {
        let mut j = job("1-10", 0);
        let field = |j: &FarmJob| j.validate().unwrap_err().problems()[0].field.to_string();
        assert_eq!(field(&j), "chunk");
        j.chunk_size = 3;
        j.out_dir = "relative/out".into();
        let e = j.validate().unwrap_err().to_string();
        assert!(e.starts_with("output_dir: ") && e.contains("absolute"), "{e}");
        j.out_dir = "/out".into();
        j.threads = Some(0);
        assert_eq!(
            j.validate().unwrap_err().to_string(),
            "threads: must be between 1 and 1024, got 0",
            "no CLI flag in the library"
        );
        j.threads = Some(jobs::MAX_THREADS + 1);
        assert!(j.validate().unwrap_err().to_string().starts_with("threads: must be between 1 and 1024"));
        j.threads = None;
        j.job_file = "/a\nb.json".into();
        assert!(j.validate().unwrap_err().to_string().contains("control character"));
    }

    #[test]
    fn command_lines_quote_what_needs_it() {
        let j = job("1-10", 4);
        let line = sh_join(&j.render_args("1-4")).unwrap();
        assert_eq!(
            line,
            "render '/farm/jobs/leg walk/leg_walk.job.json' --frames 1-4 --out /farm/out/leg_walk --checks report"
        );
        assert_eq!(sh_join(&j.merge_args("1-4")).unwrap(), "merge /farm/out/leg_walk --job leg_walk --frames 1-4");
        let mut j = j;
        j.checks = ChecksPolicy::FailTask;
        assert!(!sh_join(&j.render_args("1-4")).unwrap().contains("--checks"));
        assert!(!sh_join(&j.merge_args("1-4")).unwrap().contains("--checks"));
        j.checks = ChecksPolicy::Report;
        assert!(sh_join(&j.render_args("1-4")).unwrap().ends_with(" --checks report"));
        assert!(sh_join(&j.merge_args("1-4")).unwrap().ends_with(" --frames 1-4 --checks report"));
        for word in ["it's", "a b", "$HOME", "x\"y", "1-4:2,7"] {
            assert_eq!(shlex::split(&sh_quote(word).unwrap()).unwrap(), [word], "{word}");
        }
    }
}
