//! The record of one finished frame: `<out>/<name>.<frame:04>.frame.json`.
//!
//! It is written last, after the frame's EXR and PNG are on disk under their final names, and
//! holds the job's content hash, each output file's size and sha256, and the frame's report.
//! So a record that reads and verifies proves the frame is complete and belongs to this
//! version of the job: a run skips such frames (a restarted farm task, a service after a
//! crash), and `kinetrace merge` builds a job's report from the records of all chunks. The
//! records are the run's incremental state; the report is a summary written at the end,
//! so the cost per frame does not grow with the length of the job.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::JobError;
use crate::inputs::sha256_hex;
use crate::layout::FrameFiles;
use crate::report::FrameReport;

/// Version of the record format; a record of another version is not trusted (re-rendered).
pub(crate) const FRAME_RECORD_VERSION: u32 = 1;

/// The record of one finished frame, as written to `<name>.<frame:04>.frame.json`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct FrameRecord {
    /// See [`FRAME_RECORD_VERSION`].
    pub format_version: u32,
    /// The kinetrace that rendered the frame: a frame of another version is rendered again
    /// (the job's content hash does not cover the renderer).
    pub kinetrace_version: String,
    /// Content hash of the job the frame belongs to (see `inputs::content_hash`).
    pub job_hash: String,
    /// Frame number.
    pub frame: i64,
    /// The frame's output files, names relative to the output folder.
    pub files: Vec<FileDigest>,
    /// The frame's entry of the run report.
    pub report: FrameReport,
}

/// One output file as it was written.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, Eq)]
pub struct FileDigest {
    /// File name, relative to the output folder.
    pub name: String,
    /// Size in bytes.
    pub bytes: u64,
    /// sha256 of the content, lowercase hex.
    pub sha256: String,
}

impl FileDigest {
    /// Digests `out_dir/name` as it is on disk now.
    pub fn of(out_dir: &Path, name: &str) -> Result<FileDigest, JobError> {
        let path = out_dir.join(name);
        let bytes = std::fs::read(&path).map_err(|e| JobError::output(path, e))?;
        Ok(FileDigest { name: name.to_string(), bytes: bytes.len() as u64, sha256: sha256_hex(&bytes) })
    }

    /// The file exists with exactly the recorded size and digest (the size is checked first,
    /// so a truncated file costs no hashing).
    fn verifies(&self, out_dir: &Path) -> bool {
        let path = out_dir.join(&self.name);
        match std::fs::metadata(&path) {
            Ok(m) if m.len() == self.bytes => {}
            _ => return false,
        }
        std::fs::read(&path).is_ok_and(|b| sha256_hex(&b) == self.sha256)
    }
}

impl FrameRecord {
    /// Writes the record atomically beside the frame.
    pub fn write(&self, out_dir: &Path, files: &FrameFiles) -> Result<(), JobError> {
        let path = out_dir.join(files.record());
        let text = serde_json::to_vec_pretty(self).expect("frame records always serialise");
        crate::files::write_atomic(&path, &text)
    }

    /// Reads a record; `None` when it is missing or unreadable (the frame is then rendered).
    pub fn read(path: &Path) -> Option<FrameRecord> {
        let bytes = std::fs::read(path).ok()?;
        serde_json::from_slice::<FrameRecord>(&bytes).ok().filter(|r| r.format_version == FRAME_RECORD_VERSION)
    }

    /// The record of `frame` in `out_dir` when it is for this job (same content hash and
    /// frame), was written by this version of kinetrace, and every file it lists is there, whole and unchanged.
    pub fn verified(out_dir: &Path, job_name: &str, job_hash: &str, frame: i64) -> Option<FrameRecord> {
        let record = Self::read(&out_dir.join(FrameFiles::new(job_name, frame).record()))?;
        (record.job_hash == job_hash
            && record.kinetrace_version == env!("CARGO_PKG_VERSION")
            && record.frame == frame
            && !record.files.is_empty()
            && record.files.iter().all(|f| f.verifies(out_dir)))
        .then_some(record)
    }
}

/// The records of job `name` in `out_dir` (any hash), sorted by frame.
pub(crate) fn records_in(out_dir: &Path, name: &str) -> Result<Vec<(PathBuf, FrameRecord)>, JobError> {
    let entries = std::fs::read_dir(out_dir).map_err(|e| JobError::unreadable(out_dir, "the output folder", e))?;
    let mut out = Vec::new();
    for entry in entries.flatten() {
        let file = entry.file_name().to_string_lossy().into_owned();
        // `<name>.<frame>.frame.json` with the frame number alone in the middle, so that job
        // `walk` does not pick up `walk.v2.0001.frame.json`.
        if crate::layout::record_frame(name, &file).is_none() {
            continue;
        }
        if let Some(r) = FrameRecord::read(&entry.path()) {
            out.push((entry.path(), r));
        }
    }
    out.sort_by_key(|(_, r)| r.frame);
    Ok(out)
}
