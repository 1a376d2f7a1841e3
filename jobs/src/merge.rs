//! `kinetrace merge`: one report for a job rendered in chunks (farm tasks, restarts).
//!
//! Each chunk wrote `<name>.report.<first>-<last>.json` and a record per finished frame.
//! The merged report takes its header (settings, camera, warnings) from the newest report of
//! the job in the folder and its frames from the frame records of that version of the job
//! (same content hash, files verified), so a frame that a killed chunk finished counts even
//! though its chunk never wrote a final report. Frames of the job's range (or of the
//! frames asked for: a farm job over part of the range) without a record are listed in
//! `summary.frames_missing`.

use std::path::{Path, PathBuf};
use std::time::SystemTime;

use crate::error::{ErrorKind, JobError, Problem};
use crate::frame_record::{FrameRecord, records_in};
use crate::frames::FrameSet;
use crate::layout;
use crate::report::Report;

/// Merges the reports and frame records of job `name` (or of the only job in the folder)
/// in `out_dir` and writes `<name>.report.json` there. Returns the merged report.
///
/// `frames` are the frames to merge (those a farm job was given, `merge --frames`); `None`:
/// the job's whole range, as its newest report gives it.
pub fn merge_reports(out_dir: &Path, name: Option<&str>, frames: Option<&FrameSet>) -> Result<Report, JobError> {
    let reports = reports_in(out_dir)?;
    let mut names: Vec<&str> = reports.iter().map(|(_, _, r)| r.job.as_str()).collect();
    names.sort_unstable();
    names.dedup();
    let name = match (name, names.as_slice()) {
        (Some(n), _) if names.contains(&n) => n.to_string(),
        (Some(n), _) => {
            let message = format!(
                "no report of job '{n}' here (jobs with reports: {})",
                if names.is_empty() { "none".into() } else { names.join(", ") }
            );
            return Err(Problem::not_found("job", message).in_file(out_dir).into());
        }
        (None, [only]) => only.to_string(),
        (None, []) => {
            let message = "no kinetrace report here (<name>.report*.json); is this a render's output folder?";
            return Err(Problem::new(message).kind(ErrorKind::NotFound).in_file(out_dir).into());
        }
        (None, many) => {
            let message = format!("reports of several jobs ({}); name the job to merge", many.join(", "));
            return Err(Problem::new(message).in_file(out_dir).into());
        }
    };
    let mut ours: Vec<(PathBuf, SystemTime, Report)> = reports.into_iter().filter(|(_, _, r)| r.job == name).collect();
    ours.sort_by_key(|(_, t, _)| *t);
    let (_, _, newest) = ours.last().expect("at least one report of the job");
    let mut merged = newest.clone();
    let hash = merged.job_hash.clone();
    let expected = match frames {
        Some(f) => f.clone(),
        None => FrameSet::parse(&merged.job_frames).map_err(|e| {
            Problem::field("job_frames", format!("'{}' of the newest report: {e}", merged.job_frames)).in_file(out_dir)
        })?,
    };

    for (path, _, r) in &ours {
        if r.job_hash != hash {
            merged.warnings.push(format!(
                "{} is from another version of the job (content hash {}), its frames are not merged",
                file_name(path),
                short(&r.job_hash)
            ));
        } else if let Some(why) = &r.summary.interrupted {
            merged.warnings.push(format!("{} did not finish: {why}", file_name(path)));
        }
    }
    merged.frames.clear();
    for (_, record) in records_in(out_dir, &name)? {
        if !expected.frames().contains(&record.frame) {
            continue;
        }
        if let Some(r) = FrameRecord::verified(out_dir, &name, &hash, record.frame) {
            merged.frames.push(r.report);
        }
    }
    let s = &mut merged.summary;
    s.frames_rendered = merged.frames.len();
    s.frames_failed = merged.frames.iter().filter(|f| !f.passed).map(|f| f.frame).collect();
    s.frames_missing =
        expected.frames().iter().copied().filter(|f| !merged.frames.iter().any(|r| r.frame == *f)).collect();
    s.frames_skipped.clear();
    s.passed = s.frames_failed.is_empty();
    s.error = None;
    s.interrupted = (!s.frames_missing.is_empty()).then(|| format!("{} frame(s) missing", s.frames_missing.len()));
    s.total_seconds = ours.iter().filter(|(_, _, r)| r.job_hash == hash).map(|(_, _, r)| r.summary.total_seconds).sum();
    merged.frames_requested = match frames {
        Some(f) => f.spec().to_string(),
        None => merged.job_frames.clone(),
    };
    merged.write(&out_dir.join(layout::report(&name, None)))?;
    Ok(merged)
}

/// The kinetrace reports in `out_dir` (`*.report.json`, `*.report.<a>-<b>.json`) with their
/// modification times.
fn reports_in(out_dir: &Path) -> Result<Vec<(PathBuf, SystemTime, Report)>, JobError> {
    let entries = std::fs::read_dir(out_dir).map_err(|e| JobError::unreadable(out_dir, "the output folder", e))?;
    let mut out = Vec::new();
    for entry in entries.flatten() {
        let file = entry.file_name().to_string_lossy().into_owned();
        if !layout::is_report(&file) {
            continue;
        }
        let path = entry.path();
        let time = entry.metadata().and_then(|m| m.modified()).unwrap_or(SystemTime::UNIX_EPOCH);
        out.push((path.clone(), time, Report::read(&path)?));
    }
    Ok(out)
}

fn file_name(p: &Path) -> String {
    p.file_name().map_or_else(|| p.display().to_string(), |n| n.to_string_lossy().into_owned())
}

fn short(hash: &str) -> &str {
    &hash[..hash.len().min(12)]
}
