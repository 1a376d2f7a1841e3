//! `report.json` of `kinetrace check`: every case, frame and comparison with its numbers.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use super::case::CompareMode;
use super::compare::ImageComparison;
use super::metrics::MetricFinding;
use crate::checks::CheckResult;

/// Images written for a frame, relative to the report folder.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct FrameImages {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub golden: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub new: Option<String>,
    /// `|golden - new|` on sRGB values, times [`DIFF_GAIN`](super::pictures::DIFF_GAIN).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub diff: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub flip: Option<String>,
    /// The deformation masks (intersections red, volume loss blue, gain yellow).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub masks: Option<String>,
}

/// One frame of one case.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct FrameResult {
    pub frame: i64,
    pub passed: bool,
    /// The image comparison (cases with images).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub image: Option<ImageComparison>,
    /// Why the image could not be compared (no golden frame, unreadable file).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub image_error: Option<String>,
    /// Differences from the approved metrics that fail the frame.
    pub metrics: Vec<MetricFinding>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub metrics_error: Option<String>,
    /// The frame's check results as they came out now.
    pub checks: Vec<CheckResult>,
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
    pub name: String,
    pub dir: PathBuf,
    #[serde(default)]
    pub description: String,
    pub passed: bool,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error_kind: Option<CaseErrorKind>,
    pub images: bool,
    pub mode: CompareMode,
    pub frames: Vec<FrameResult>,
    pub seconds: f64,
}

#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct CheckSummary {
    pub cases: usize,
    pub cases_failed: Vec<String>,
    pub frames: usize,
    pub frames_failed: usize,
    pub passed: bool,
    pub seconds: f64,
}

/// `report.json`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct CheckReport {
    pub format_version: u32,
    pub kinetrace_version: String,
    pub cases: Vec<CaseResult>,
    pub summary: CheckSummary,
}

impl CheckReport {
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
