//! `kinetrace merge OUT_DIR`: the farm's last step, joining each chunk's report into the
//! job's and deciding its verdict over the frames the farm job was given.

use std::process::ExitCode;

use anyhow::Result;
use jobs::{FrameSet, JobError};

use super::args::{ChecksExit, MergeArgs};

/// Runs `kinetrace merge`.
pub(crate) fn run(args: MergeArgs) -> Result<ExitCode> {
    let MergeArgs { out_dir, job, frames, checks } = args;
    let frames =
        frames.map(|f| FrameSet::parse(&f).map_err(|e| JobError::input(format!("--frames: {e}")))).transpose()?;
    let report = jobs::merge_reports(&out_dir, job.as_deref(), frames.as_ref())?;
    let s = &report.summary;
    let path = out_dir.join(jobs::layout::report(&report.job, None));
    if !s.frames_missing.is_empty() {
        let missing = FrameSet::describe(&s.frames_missing);
        eprintln!(
            "{}: {} of the job's frames are missing: {missing} ({} merged)",
            crate::paths::shown(&path),
            s.frames_missing.len(),
            s.frames_rendered
        );
        return Ok(ExitCode::from(1));
    }
    println!("{}: {} frame(s) merged", crate::paths::shown(&path), s.frames_rendered);
    if !s.passed {
        eprintln!(
            "{}: checks failed on {} of {} frame(s): {}{}",
            crate::paths::shown(&path),
            s.frames_failed.len(),
            s.frames_rendered,
            FrameSet::describe(&s.frames_failed),
            if matches!(checks, ChecksExit::Report) { " (--checks report: exit 0)" } else { "" }
        );
    }
    Ok(checks.exit_code(&s.frames_failed))
}
