//! Blessing golden cases: render (or validate) a case now and make the result its approved
//! frames and metrics. [`plan_bless`] works out every file it would write and what changes;
//! the caller decides (the CLI refuses to overwrite git-tracked files that would change
//! unless told `--yes`) and [`BlessPlan::apply`] writes them.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::case::GoldenCase;
use super::check::{produce, read_metrics};
use super::compare::compare_frames;
use super::image::FrameImage;
use super::metrics::{FrameMetrics, MetricsFile, compare_metrics};
use crate::error::JobError;
use crate::frames::FrameSet;

/// Whether a file would be new, changed or left as it is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Change {
    /// No approved version exists yet.
    New,
    /// The approved version differs and would be replaced.
    Changed,
    /// The approved version is byte-identical; nothing is written.
    Unchanged,
}

/// One file bless would write.
#[derive(Debug, Clone)]
pub struct PlannedWrite {
    /// The file to write, inside the case folder.
    pub path: PathBuf,
    /// Its new content.
    pub bytes: Vec<u8>,
    /// How it compares with the file there now.
    pub change: Change,
    /// What differs from the approved version, one line each.
    pub notes: Vec<String>,
}

/// Everything bless would do for one case.
#[derive(Debug)]
pub struct BlessPlan {
    /// The case folder's name.
    pub case: String,
    /// The case folder.
    pub dir: PathBuf,
    /// Every file bless would write (approved frames and `metrics.json`), unchanged ones included.
    pub writes: Vec<PlannedWrite>,
}

impl BlessPlan {
    /// Files that would change or appear.
    pub fn changes(&self) -> impl Iterator<Item = &PlannedWrite> {
        self.writes.iter().filter(|w| w.change != Change::Unchanged)
    }

    /// Writes the files that change (atomically, each).
    pub fn apply(&self) -> Result<(), JobError> {
        for w in self.changes() {
            if let Some(parent) = w.path.parent() {
                std::fs::create_dir_all(parent).map_err(|e| JobError::output(parent.to_path_buf(), e))?;
            }
            crate::report::write_atomic(&w.path, &w.bytes)?;
        }
        Ok(())
    }
}

fn change_of(path: &Path, bytes: &[u8]) -> Change {
    match std::fs::read(path) {
        Err(_) => Change::New,
        Ok(old) if old == bytes => Change::Unchanged,
        Ok(_) => Change::Changed,
    }
}

/// Renders (or validates) the case into a temporary folder and plans the golden files.
pub fn plan_bless(dir: &Path, frames: Option<&FrameSet>, threads: Option<usize>) -> Result<BlessPlan, JobError> {
    let case = GoldenCase::load(dir, frames)?;
    let work = tempfile::tempdir().map_err(|e| JobError::output(std::env::temp_dir(), e))?;
    let new = produce(&case, work.path(), None, threads)?;
    let mut writes = Vec::new();
    if case.file.images {
        for nf in &new {
            let exr = nf.exr.as_ref().expect("a render has its EXR");
            let bytes = std::fs::read(exr).map_err(|e| JobError::output(exr.clone(), e))?;
            let path = case.golden_frame(nf.frame);
            let change = change_of(&path, &bytes);
            let mut notes = Vec::new();
            if change == Change::Changed
                && let (Ok(g), Ok(n)) = (FrameImage::read(&path), FrameImage::read(exr))
            {
                let (cmp, _) = compare_frames(&g, &n, &case.file.compare);
                notes.extend(cmp.failures());
                if notes.is_empty() {
                    notes.push("pixels within the case's tolerance, file bytes differ".into());
                }
            }
            writes.push(PlannedWrite { path, bytes, change, notes });
        }
    }
    // Metrics: the new frames replace theirs; frames outside `--frames` keep theirs.
    let old = read_metrics(&case.metrics_path()).ok();
    let mut by_frame: BTreeMap<i64, FrameMetrics> =
        old.iter().flat_map(|m| m.frames.iter().cloned()).map(|f| (f.frame, f)).collect();
    let mut notes = Vec::new();
    for nf in &new {
        let m = nf.metrics();
        if let Some(g) = by_frame.get(&m.frame) {
            for f in compare_metrics(g, &m, &case.file.metrics, &[]) {
                notes.push(format!("frame {}: {}", m.frame, f.message));
            }
        }
        by_frame.insert(m.frame, m);
    }
    let file = MetricsFile {
        format_version: 1,
        job: case.job.spec.name.clone(),
        platform: Some(raytracer::render_platform()),
        kinetrace_version: Some(env!("CARGO_PKG_VERSION").to_string()),
        frames: by_frame.into_values().collect(),
    };
    let bytes = (serde_json::to_string_pretty(&file).expect("metrics serialise") + "\n").into_bytes();
    let path = case.metrics_path();
    let change = change_of(&path, &bytes);
    writes.push(PlannedWrite { path, bytes, change, notes });
    Ok(BlessPlan { case: case.name, dir: case.dir, writes })
}
