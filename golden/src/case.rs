//! A golden case: a folder holding `case.json` (the job, the frames to check, tolerances
//! that differ from the defaults), the approved frames `frames/<job>.<frame:04>.exr` and the
//! approved per-frame metrics `metrics.json`.
//!
//! ```json
//! {
//!   "version": 1,
//!   "description": "LBS candy wrapper: the twist collapses the forearm",
//!   "job": "job.json",
//!   "frames": "1-3",
//!   "images": true,
//!   "compare": { "mode": "auto" },
//!   "metrics": { "volume_ratio": 0.005 },
//!   "expect_failing": ["local_volume", "cross_section"]
//! }
//! ```
//!
//! (`expect_failing` may also name frames per check: `{"intersection": "9-10"}`, see
//! [`super::expect_failing`].)
//!
//! `job` is a path (relative to the case folder) or an inline job document (its relative
//! paths then resolve against the case folder). `frames` defaults to the job's own frames.
//! `images: false` makes a metrics-only case: no path tracing, only `kinetrace validate`'s
//! pose, skin and checks. `expect_failing` names checks the case exists to show failing
//! (the candy wrapper under LBS): `check` fails if one of them passes on a frame where it
//! is expected to fail.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::expect_failing::ExpectFailing;
use jobs::FrameSet;
use jobs::layout::FrameFiles;
use jobs::spec::parse_spec;
use jobs::{ErrorKind, FieldPath, InputError, JobError, Problem};
use jobs::{LoadedJob, UNNAMED_JOB, load_job, load_spec};

/// The case file's name inside a case folder.
pub const CASE_FILE: &str = "case.json";
/// The approved metrics' file name inside a case folder.
pub const METRICS_FILE: &str = "metrics.json";
/// The folder of the approved frames inside a case folder.
pub const FRAMES_DIR: &str = "frames";

/// How frames are compared (see [`crate::compare`] for the rules per channel).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CompareMode {
    /// Exact where the golden frames were blessed on this platform (`jobs::render_platform`)
    /// and kinetrace version, as `metrics.json` records, tolerant elsewhere: the default.
    #[default]
    Auto,
    /// Every sample bit-equal (after decoding): renders are deterministic on one platform
    /// and version.
    Exact,
    /// Thresholds in the style of OpenImageIO's `idiff`, plus a FLIP mean.
    Tolerant,
}

/// Image tolerances. The defaults of the tolerant mode are Blender's render tests'
/// (`fail = 0.016` on sRGB-encoded values, 1 % of pixels) with a hard cap so that one
/// exploded pixel still fails, and a FLIP mean of 0.05 (wgpu's guidance: 0.01-0.1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ImageTolerances {
    /// How frames are compared. Default `auto`.
    pub mode: CompareMode,
    /// Per-pixel error threshold on the sRGB-encoded beauty and the albedo (idiff `-fail`).
    pub fail: f64,
    /// Percentage of pixels allowed over `fail` (idiff `-failpercent`).
    pub fail_percent: f64,
    /// No pixel may differ by more than this (idiff `-hardfail`).
    pub hard_fail: f64,
    /// Largest mean LDR-FLIP of the beauty.
    pub flip_mean: f64,
    /// Largest relative depth difference (`|dz| / z`) of a pixel; misses (infinite depth)
    /// must stay misses.
    pub depth_relative: f64,
    /// Largest angle between normals, degrees.
    pub normal_deg: f64,
    /// Percentage of pixels whose ids (`id.mesh`, `id.joint`) or check masks may differ
    /// (silhouettes move by a pixel between platforms).
    pub id_percent: f64,
}

impl Default for ImageTolerances {
    fn default() -> Self {
        ImageTolerances {
            mode: CompareMode::Auto,
            fail: 0.016,
            fail_percent: 1.0,
            hard_fail: 0.25,
            flip_mean: 0.05,
            depth_relative: 0.01,
            normal_deg: 5.0,
            id_percent: 1.0,
        }
    }
}

/// Metric tolerances: how much worse than golden a value may get before `check` fails.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MetricTolerances {
    /// Global and local volume ratios: `|ratio - 1|` may grow by this much.
    pub volume_ratio: f64,
    /// Cross-section ratios may drop by this much.
    pub cross_section_ratio: f64,
    /// IK residuals (rig units) may grow by this much.
    pub ik_residual: f64,
    /// Joint-limit excess (degrees, or rig units for sliders) may grow by this much.
    pub joint_limit: f64,
}

impl Default for MetricTolerances {
    fn default() -> Self {
        MetricTolerances { volume_ratio: 0.005, cross_section_ratio: 0.01, ik_residual: 1e-4, joint_limit: 0.5 }
    }
}

/// `job` in `case.json`: a path or an inline job document.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(untagged)]
pub enum JobRef {
    /// A job file, relative to the case folder.
    Path(String),
    /// A job document written into `case.json`.
    Inline(Box<serde_json::Value>),
}

/// `case.json` as written.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CaseFile {
    /// Case format version; must be 1.
    pub version: u32,
    /// What the case shows, for people reading the report. Default empty.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub description: String,
    /// The job to render and check.
    pub job: JobRef,
    /// The frames to check (the job spec's range syntax); `None`: the job's own frames.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frames: Option<String>,
    /// Render and compare images; `false` makes a metrics-only case. Default `true`.
    #[serde(default = "yes", skip_serializing_if = "is_yes")]
    pub images: bool,
    /// Image tolerances that differ from the defaults.
    #[serde(default, skip_serializing_if = "is_default")]
    pub compare: ImageTolerances,
    /// Metric tolerances that differ from the defaults.
    #[serde(default, skip_serializing_if = "is_default")]
    pub metrics: MetricTolerances,
    /// Checks the case exists to show failing, on every frame (a list of report names) or
    /// on some (a map from name to frames); a name that is no check is refused with its
    /// path. `check` fails a frame where one of them passes. Default none.
    #[serde(default, skip_serializing_if = "ExpectFailing::is_empty")]
    pub expect_failing: ExpectFailing,
}

fn yes() -> bool {
    true
}

fn is_yes(b: &bool) -> bool {
    *b
}

fn is_default<T: Default + PartialEq>(t: &T) -> bool {
    *t == T::default()
}

impl CaseFile {
    /// `case.json` as written by `bless --accept-failing`: this case with `expect` as its
    /// `expect_failing` (fields at their defaults are left out; an inline job's keys come
    /// out sorted).
    pub fn to_json_with(&self, expect: ExpectFailing) -> Vec<u8> {
        let file = CaseFile { expect_failing: expect, ..self.clone() };
        (serde_json::to_string_pretty(&file).expect("a case file serialises") + "\n").into_bytes()
    }
}

/// A loaded case, ready to check or bless.
#[derive(Debug)]
pub struct GoldenCase {
    /// The case folder.
    pub dir: PathBuf,
    /// The folder's name.
    pub name: String,
    /// The parsed `case.json`.
    pub file: CaseFile,
    /// The case's job, loaded (rig and clip bound).
    pub job: LoadedJob,
    /// The frames to check (the case's, narrowed by `--frames`).
    pub frames: FrameSet,
}

impl GoldenCase {
    /// Loads `dir/case.json` and its job; `only` narrows the frames (it must be a subset).
    pub fn load(dir: &Path, only: Option<&FrameSet>) -> Result<GoldenCase, JobError> {
        let path = dir.join(CASE_FILE);
        let text = std::fs::read_to_string(&path).map_err(|e| JobError::unreadable(&path, "the case", e))?;
        let de = &mut serde_json::Deserializer::from_str(&text);
        let file: CaseFile = serde_path_to_error::deserialize(de).map_err(|e| Problem::json(Some(&path), e))?;
        // Every wrong value of the case file is listed, as for a job.
        let mut problems = Vec::new();
        if file.version != 1 {
            problems.push(Problem::field("version", format!("must be 1, got {}", file.version)));
        }
        let t = &file.compare;
        for (field, v) in [
            ("fail", t.fail),
            ("fail_percent", t.fail_percent),
            ("hard_fail", t.hard_fail),
            ("flip_mean", t.flip_mean),
            ("depth_relative", t.depth_relative),
            ("normal_deg", t.normal_deg),
            ("id_percent", t.id_percent),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                let field = FieldPath::root().key("compare").key(field);
                problems.push(Problem::field(field, format!("must be a number >= 0, got {v}")));
            }
        }
        let m = &file.metrics;
        for (field, v) in [
            ("volume_ratio", m.volume_ratio),
            ("cross_section_ratio", m.cross_section_ratio),
            ("ik_residual", m.ik_residual),
            ("joint_limit", m.joint_limit),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                let field = FieldPath::root().key("metrics").key(field);
                problems.push(Problem::field(field, format!("must be a number >= 0, got {v}")));
            }
        }
        if let Some(e) = InputError::new(problems) {
            return Err(e.map(|p| p.in_file(&path)).into());
        }
        let job = match &file.job {
            JobRef::Path(p) => load_job(&jobs::resolve(dir, p))?,
            JobRef::Inline(v) => {
                // Problems of the inline job document (named `job` while it is parsed and
                // loaded) are the case file's, under its field `job`; problems inside the
                // files it names keep those files.
                let inline = |mut p: Problem| {
                    if p.file.as_deref() == Some(Path::new(UNNAMED_JOB)) {
                        p.file = Some(path.clone());
                        p.field = std::mem::take(&mut p.field).under(&FieldPath::root().key("job"));
                    }
                    p
                };
                let (spec, _) = parse_spec(&v.to_string(), UNNAMED_JOB).map_err(|e| e.map(inline))?;
                load_spec(spec, None, dir.to_path_buf()).map_err(|e| e.map_problems(inline))?
            }
        };
        let frames = match &file.frames {
            None => job.frames().clone(),
            Some(f) => FrameSet::parse(f).map_err(|e| Problem::field("frames", e.0).in_file(&path))?,
        };
        let mut frames = job.frames_among(Some(&frames)).map_err(|e| e.map_problems(|p| p.in_file(&path)))?;
        if let Some(only) = only {
            let picked: Vec<i64> = frames.frames().iter().copied().filter(|f| only.frames().contains(f)).collect();
            if picked.is_empty() {
                // `only` is the caller's option `frames`, not the case file's field.
                let message =
                    format!("{}: none of the case's frames ({}) in {}", only.spec(), frames.spec(), dir.display());
                return Err(Problem::field("frames", message).kind(ErrorKind::Mismatch).into());
            }
            let spec = picked.iter().map(i64::to_string).collect::<Vec<_>>().join(",");
            frames = FrameSet::parse(&spec).expect("a list of distinct frames parses");
        }
        let name = dir
            .canonicalize()
            .ok()
            .and_then(|d| d.file_name().map(|n| n.to_string_lossy().into_owned()))
            .unwrap_or_else(|| dir.display().to_string());
        Ok(GoldenCase { dir: dir.to_path_buf(), name, file, job, frames })
    }

    /// The approved EXR of `frame`.
    pub fn golden_frame(&self, frame: i64) -> PathBuf {
        self.dir.join(FRAMES_DIR).join(FrameFiles::new(&self.job.spec().name, frame).exr())
    }

    /// Every frame of the case, not narrowed by `--frames`.
    pub fn all_frames(&self) -> FrameSet {
        self.file.frames.as_deref().and_then(|f| FrameSet::parse(f).ok()).unwrap_or_else(|| self.job.frames().clone())
    }

    /// The case's approved metrics file, `metrics.json`.
    pub fn metrics_path(&self) -> PathBuf {
        self.dir.join(METRICS_FILE)
    }
}

/// The case folders named by `paths`: a folder with a `case.json` is a case; any other
/// folder is searched (one level deep, sorted) for case folders.
pub fn find_cases(paths: &[PathBuf]) -> Result<Vec<PathBuf>, JobError> {
    let mut out = Vec::new();
    for p in paths {
        if p.join(CASE_FILE).is_file() {
            out.push(p.clone());
            continue;
        }
        if p.is_file() && p.file_name().is_some_and(|n| n == CASE_FILE) {
            out.push(p.parent().map_or_else(|| PathBuf::from("."), Path::to_path_buf));
            continue;
        }
        let entries = std::fs::read_dir(p).map_err(|e| {
            Problem::new(format!("not a golden case or a folder of cases: {e}"))
                .kind(ErrorKind::Io)
                .in_file(p)
                .with_source(e)
        })?;
        let mut found: Vec<PathBuf> =
            entries.filter_map(|e| e.ok().map(|e| e.path())).filter(|d| d.join(CASE_FILE).is_file()).collect();
        if found.is_empty() {
            let message = format!("no {CASE_FILE} in it or in its sub-folders");
            return Err(Problem::new(message).kind(ErrorKind::NotFound).in_file(p).into());
        }
        found.sort();
        out.extend(found);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn expect_failing_refuses_a_name_that_is_no_check_with_its_path() {
        let dir = tempfile::tempdir().unwrap();
        let case = r#"{"version": 1, "job": "job.json", "expect_failing": ["local_volume", "local_volumes"]}"#;
        std::fs::write(dir.path().join(CASE_FILE), case).unwrap();
        let e = GoldenCase::load(dir.path(), None).unwrap_err().to_string();
        assert!(e.contains("case.json") && e.contains("expect_failing[1]") && e.contains("local_volumes"), "{e}");
    }
}
