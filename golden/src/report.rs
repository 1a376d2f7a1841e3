//! `report.json` of `kinetrace check`: every case, frame and comparison with its numbers.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use super::case::CompareMode;
use super::compare::ImageComparison;
use super::metrics::MetricFinding;
use jobs::CheckResult;

/// Images written for a frame, relative to the report folder.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct FrameImages {
    /// The approved frame's beauty as a PNG.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub golden: Option<String>,
    /// The beauty rendered now, as a PNG.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub new: Option<String>,
    /// `|golden - new|` on sRGB values, times [`DIFF_GAIN`](super::pictures::DIFF_GAIN).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub diff: Option<String>,
    /// The per-pixel LDR-FLIP error map of the beauty.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub flip: Option<String>,
    /// The deformation masks (intersections red, volume loss blue, gain yellow).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub masks: Option<String>,
}

/// One frame of one case.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct FrameResult {
    /// Frame number.
    pub frame: i64,
    /// The image and the metrics were compared and are within their tolerances.
    pub passed: bool,
    /// The image comparison (cases with images).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub image: Option<ImageComparison>,
    /// Why the image could not be compared (no golden frame, unreadable file).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub image_error: Option<String>,
    /// Differences from the approved metrics that fail the frame.
    pub metrics: Vec<MetricFinding>,
    /// Why the metrics could not be compared (no approved metrics for the frame, unreadable
    /// `metrics.json`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub metrics_error: Option<String>,
    /// The frame's check results as they came out now.
    pub checks: Vec<CheckResult>,
    /// Checks that failed on the frame as the case expects (`case.json` `expect_failing`):
    /// findings the case exists to show, not regressions.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub expected_failures: Vec<String>,
    /// The frame's approved metrics (from `metrics.json`), shown beside the new values.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub golden: Option<super::metrics::FrameMetrics>,
    /// The pictures written for the frame.
    pub images: FrameImages,
}

impl FrameResult {
    /// Every reason the frame failed, one sentence each.
    pub fn failures(&self) -> Vec<String> {
        let mut out = Vec::new();
        out.extend(self.image_error.clone());
        if let Some(i) = &self.image {
            out.extend(i.failures());
        }
        out.extend(self.metrics_error.clone());
        out.extend(self.metrics.iter().map(|m| m.message.clone()));
        out
    }
}

/// Why a case could not be checked at all.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum CaseErrorKind {
    /// The case, its job or an argument is wrong (exit code 2).
    Input,
    /// Rendering or writing failed (exit code 1).
    Other,
}

/// One case.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct CaseResult {
    /// The case folder's name.
    pub name: String,
    /// The case folder.
    pub dir: PathBuf,
    /// The case's `description`.
    #[serde(default)]
    pub description: String,
    /// The case could be checked and every frame passed.
    pub passed: bool,
    /// Why the case could not be checked at all; then `frames` may be empty.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    /// What kind of error `error` is.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error_kind: Option<CaseErrorKind>,
    /// The case compares images (false for a metrics-only case).
    pub images: bool,
    /// The comparison mode that was used (`auto` resolved to `exact` or `tolerant`).
    pub mode: CompareMode,
    /// What differs from the job the case was blessed with (`skinning: lbs -> dqs`,
    /// `rig Fox.glb changed`), from `metrics.json`'s record; empty when nothing does or the
    /// case was blessed before jobs were recorded.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub job_changes: Vec<String>,
    /// Every checked frame.
    pub frames: Vec<FrameResult>,
    /// Wall-clock seconds spent on the case.
    pub seconds: f64,
}

/// Totals over every case of a `check` run.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct CheckSummary {
    /// Cases checked.
    pub cases: usize,
    /// Names of the cases that failed or could not be checked.
    pub cases_failed: Vec<String>,
    /// Frames checked, over all cases.
    pub frames: usize,
    /// Frames that failed, over all cases.
    pub frames_failed: usize,
    /// Every case passed.
    pub passed: bool,
    /// Wall-clock seconds of the run.
    pub seconds: f64,
}

/// `report.json`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct CheckReport {
    /// Version of this report's format (1).
    pub format_version: u32,
    /// Version of the kinetrace that wrote the report.
    pub kinetrace_version: String,
    /// Every case, in the order checked.
    pub cases: Vec<CaseResult>,
    /// Totals over the cases.
    pub summary: CheckSummary,
}

impl CheckReport {
    /// The report of `cases`, with its summary; `seconds` is the run's wall-clock time.
    pub fn new(cases: Vec<CaseResult>, seconds: f64) -> Self {
        let summary = CheckSummary {
            cases: cases.len(),
            cases_failed: cases.iter().filter(|c| !c.passed).map(|c| c.name.clone()).collect(),
            frames: cases.iter().map(|c| c.frames.len()).sum(),
            frames_failed: cases.iter().flat_map(|c| &c.frames).filter(|f| !f.passed).count(),
            passed: cases.iter().all(|c| c.passed),
            seconds,
        };
        CheckReport { format_version: 1, kinetrace_version: env!("CARGO_PKG_VERSION").to_string(), cases, summary }
    }
}
