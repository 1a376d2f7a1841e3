//! `kinetrace render JOB`: every frame of a job through `jobs::run_job`, with a progress
//! bar, the checks' verdict on stderr and the exit code of `jobs::outcome`.

use std::process::ExitCode;

use anyhow::Result;
use jobs::{FrameSet, JobError, RunOptions, load_job, run_job};

use super::args::{ChecksExit, RenderArgs};
use crate::progress::CliProgress;

/// Runs `kinetrace render`.
pub(crate) fn run(args: RenderArgs) -> Result<ExitCode> {
    let RenderArgs { job, frames, out, threads, force, max_job_memory, checks } = args;
    let loaded = load_job(&job)?;
    check_job_memory(&loaded, max_job_memory)?;
    let frames =
        frames.map(|f| FrameSet::parse(&f).map_err(|e| JobError::input(format!("--frames: {e}")))).transpose()?;
    if let Some(t) = threads {
        jobs::check_threads(t)?;
    }
    let signals = crate::signals::StopSignals::install()?;
    let opts = RunOptions { frames, out_dir: out, threads, force, cancel: Some(signals.token()), pool: None };
    let frames = jobs::frames_to_run(&loaded, &opts)?;
    let report_path = jobs::report_path(&loaded, &opts, &frames);
    let progress = CliProgress::new();
    let result = run_job(&loaded, &opts, &progress);
    progress.finish();
    let report = match result {
        Ok(r) => r,
        Err(JobError::Cancelled { done }) => {
            let signal = signals.received().unwrap_or("a stop request");
            eprintln!(
                "stopped by {signal} after {done} finished frame(s); they are kept, see {}",
                crate::paths::shown(&report_path)
            );
            return Ok(ExitCode::from(signals.exit_code()));
        }
        Err(e) => return Err(e.into()),
    };
    for w in &report.warnings {
        eprintln!("warning: {w}");
    }
    let failed = &report.summary.frames_failed;
    tracing::info!(
        "{} frame(s) done ({} already finished) in {} in {:.1} s",
        report.summary.frames_rendered,
        report.summary.frames_skipped.len(),
        crate::paths::shown(report_path.parent().unwrap_or(&report_path)),
        report.summary.total_seconds
    );
    if !report.summary.passed {
        for f in report.frames.iter().filter(|f| !f.passed) {
            for c in f.checks.iter().filter(|c| !c.passed) {
                eprintln!("frame {}: check {} failed: {}", f.frame, c.check, c.message);
            }
        }
        eprintln!(
            "{} of {} frame(s) failed their checks ({}); see {}{}",
            failed.len(),
            report.frames.len(),
            FrameSet::describe(failed),
            crate::paths::shown(&report_path),
            if matches!(checks, ChecksExit::Report) { " (--checks report: exit 0)" } else { "" }
        );
    }
    Ok(checks.exit_code(&report.summary.frames_failed))
}

/// `--max-job-memory` (default: half the machine's memory) against the job's estimate.
pub(crate) fn check_job_memory(loaded: &jobs::LoadedJob, limit: Option<u64>) -> Result<(), JobError> {
    match limit.or_else(jobs::default_limit) {
        Some(limit) => jobs::check_memory(loaded, limit).map(|_| ()),
        None => Ok(()),
    }
}
