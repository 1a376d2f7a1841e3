//! Blessing golden cases: render (or validate) a case now and make the result its approved
//! frames and metrics. [`plan_bless`] works out every file it would write and what changes;
//! the caller decides (the CLI refuses to overwrite git-tracked files that would change
//! unless told `--yes`) and [`BlessPlan::apply`] writes them.
//!
//! Nothing failing is blessed unseen: frames whose checks fail where the case does not
//! expect it are listed in [`BlessPlan::unexpected_failures`] (the CLI refuses them), and
//! with `accept_failing` the plan also rewrites `case.json`'s `expect_failing` to exactly
//! the checks and frames that fail.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use super::blessed_job::BlessedJob;
use super::case::{CASE_FILE, GoldenCase};
use super::check::{produce, read_metrics};
use super::compare::compare_frames;
use super::expect_failing::ExpectFailing;
use super::image::FrameImage;
use super::metrics::{FrameMetrics, MetricsFile, compare_metrics};
use jobs::CheckName;
use jobs::FrameSet;
use jobs::JobError;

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
    /// Every file bless would write (approved frames and `metrics.json`, and `case.json`
    /// when accepting failures), unchanged ones included.
    pub writes: Vec<PlannedWrite>,
    /// Per frame, the checks that fail where the case's `expect_failing` does not expect it
    /// (before any `accept_failing` rewrite).
    pub unexpected_failures: Vec<(i64, Vec<CheckName>)>,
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
            jobs::write_atomic(&w.path, &w.bytes)?;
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

/// `expect_failing` after blessing `new`: the checks that fail now on the blessed frames,
/// plus what was expected on the case's other frames (`--frames` blessed only some).
fn accepted(case: &GoldenCase, new: &[super::check::NewFrame]) -> ExpectFailing {
    let all = case.all_frames();
    let blessed: BTreeSet<i64> = new.iter().map(|f| f.frame).collect();
    let mut sets: BTreeMap<CheckName, BTreeSet<i64>> = BTreeMap::new();
    for (check, frames) in case.file.expect_failing.entries() {
        let frames = frames.unwrap_or(&all).frames().iter().filter(|f| !blessed.contains(f)).copied();
        sets.entry(check).or_default().extend(frames);
    }
    for nf in new {
        for c in nf.checks.iter().filter(|c| !c.passed) {
            sets.entry(c.check).or_default().insert(nf.frame);
        }
    }
    sets.retain(|_, f| !f.is_empty());
    let every: BTreeSet<i64> = all.frames().iter().copied().collect();
    ExpectFailing::from_entries(
        sets.into_iter()
            .map(|(c, f)| {
                let frames = (f != every).then(|| {
                    let list: Vec<i64> = f.into_iter().collect();
                    FrameSet::parse(&FrameSet::describe(&list)).expect("sorted distinct frames parse")
                });
                (c, frames)
            })
            .collect(),
    )
}

/// Renders (or validates) the case into a temporary folder and plans the golden files;
/// `accept_failing` also plans `case.json` with `expect_failing` set to what fails now.
pub fn plan_bless(
    dir: &Path,
    frames: Option<&FrameSet>,
    threads: Option<usize>,
    accept_failing: bool,
) -> Result<BlessPlan, JobError> {
    let case = GoldenCase::load(dir, frames)?;
    let work = tempfile::tempdir().map_err(|e| JobError::output(std::env::temp_dir(), e))?;
    let new = produce(&case, work.path(), None, threads)?;
    let unexpected_failures: Vec<(i64, Vec<CheckName>)> = new
        .iter()
        .map(|nf| {
            let checks = nf
                .checks
                .iter()
                .filter(|c| !c.passed && !case.file.expect_failing.expects(c.check, nf.frame))
                .map(|c| c.check)
                .collect::<Vec<_>>();
            (nf.frame, checks)
        })
        .filter(|(_, c)| !c.is_empty())
        .collect();
    let mut writes = Vec::new();
    if accept_failing {
        let expect = accepted(&case, &new);
        if expect != case.file.expect_failing {
            let path = case.dir.join(CASE_FILE);
            let bytes = case.file.to_json_with(expect.clone());
            let change = change_of(&path, &bytes);
            let shown = serde_json::to_string(&expect).expect("expect_failing serialises");
            writes.push(PlannedWrite { path, bytes, change, notes: vec![format!("expect_failing: {shown}")] });
        }
    }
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
        job: case.job.spec().name.clone(),
        platform: Some(jobs::render_platform()),
        kinetrace_version: Some(env!("CARGO_PKG_VERSION").to_string()),
        blessed_job: Some(BlessedJob::of(&case.job)?),
        frames: by_frame.into_values().collect(),
    };
    let bytes = (serde_json::to_string_pretty(&file).expect("metrics serialise") + "\n").into_bytes();
    let path = case.metrics_path();
    let change = change_of(&path, &bytes);
    writes.push(PlannedWrite { path, bytes, change, notes });
    Ok(BlessPlan { case: case.name, dir: case.dir, writes, unexpected_failures })
}
