//! Checking golden cases: produce the case's frames now (render them, take them from a
//! folder a farm rendered into, or for metrics-only cases validate without path tracing),
//! compare each with its approved frame and metrics, and write the pictures of the frames
//! that fail.

use std::path::{Path, PathBuf};
use std::time::Instant;

use super::blessed_job::BlessedJob;
use super::case::{CompareMode, GoldenCase, ImageTolerances};
use super::compare::compare_frames;
use super::image::FrameImage;
use super::metrics::MetricsFile;
use super::metrics::{FrameMetrics, compare_metrics};
use super::pictures;
use super::report::{CaseErrorKind, CaseResult, FrameImages, FrameResult};
use jobs::CheckResult;
use jobs::FrameSet;
use jobs::IkGoalReport;
use jobs::layout::FrameFiles;
use jobs::{ErrorKind, JobError, Problem};
use jobs::{NoProgress, RunOptions, run_job};
use jobs::{ValidateOptions, validate_job};

/// How `check` runs.
#[derive(Debug, Clone, Default)]
pub struct CheckOptions {
    /// Only these frames of each case.
    pub frames: Option<FrameSet>,
    /// The report folder; every case's renders and pictures go into `<report>/<case>/`.
    pub report_dir: PathBuf,
    /// Frames already rendered (`<job>.<frame:04>.exr`) instead of rendering them.
    pub rendered: Option<PathBuf>,
    /// Render threads (default: all cores).
    pub threads: Option<usize>,
}

/// One frame as it came out now.
pub struct NewFrame {
    /// Frame number.
    pub frame: i64,
    /// The EXR (cases with images).
    pub exr: Option<PathBuf>,
    /// The frame's check results.
    pub checks: Vec<CheckResult>,
    /// Per IK goal: how close its effector came (IK clips only).
    pub ik: Vec<IkGoalReport>,
    /// The validate mask picture (metrics-only cases).
    pub masks_png: Option<PathBuf>,
}

impl NewFrame {
    /// The frame's metrics, in the form `metrics.json` approves.
    pub fn metrics(&self) -> FrameMetrics {
        FrameMetrics::new(self.frame, &self.checks, &self.ik)
    }
}

/// Renders (or validates) the case's frames into `work`.
pub fn produce(
    case: &GoldenCase,
    work: &Path,
    rendered: Option<&Path>,
    threads: Option<usize>,
) -> Result<Vec<NewFrame>, JobError> {
    let name = &case.job.spec().name;
    if case.file.images && rendered.is_none() {
        // `force`: a check renders with this binary, never reuses frames in the work folder.
        let opts = RunOptions {
            frames: Some(case.frames.clone()),
            out_dir: Some(work.to_path_buf()),
            threads,
            force: true,
            ..Default::default()
        };
        let report = run_job(&case.job, &opts, &NoProgress)?;
        return Ok(report
            .frames
            .iter()
            .map(|f| NewFrame {
                frame: f.frame,
                exr: Some(work.join(&f.exr)),
                checks: f.checks.clone(),
                ik: f.ik.clone(),
                masks_png: None,
            })
            .collect());
    }
    // Metrics without path tracing; images (if any) from the rendered folder.
    let masks = !case.file.images;
    let opts =
        ValidateOptions { frames: Some(case.frames.clone()), out_dir: Some(work.to_path_buf()), mask_images: masks };
    let report = validate_job(&case.job, &opts)?;
    Ok(report
        .frames
        .into_iter()
        .map(|f| NewFrame {
            frame: f.frame,
            exr: rendered.map(|d| d.join(FrameFiles::new(name, f.frame).exr())),
            checks: f.checks,
            ik: f.ik,
            masks_png: f.masks.map(|m| work.join(m)),
        })
        .collect())
}

/// `auto` becomes `exact` when the golden frames were blessed on this platform by this
/// version of kinetrace (renders are bit-identical then), `tolerant` otherwise.
pub fn resolve_mode(mut tol: ImageTolerances, golden: Option<&MetricsFile>) -> ImageTolerances {
    if tol.mode == CompareMode::Auto {
        let same = golden.is_some_and(|g| {
            g.platform.as_deref() == Some(jobs::render_platform().as_str())
                && g.kinetrace_version.as_deref() == Some(env!("CARGO_PKG_VERSION"))
        });
        tol.mode = if same { CompareMode::Exact } else { CompareMode::Tolerant };
    }
    tol
}

/// Reads a case's `metrics.json`.
pub fn read_metrics(path: &Path) -> Result<MetricsFile, Problem> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        Problem::new(format!("no approved metrics ({e}); run `kinetrace bless` on the case"))
            .kind(ErrorKind::Io)
            .in_file(path)
            .with_source(e)
    })?;
    serde_json::from_str(&text).map_err(|e| {
        Problem::new(format!("not a metrics file: {e}")).kind(ErrorKind::Shape).in_file(path).with_source(e)
    })
}

fn write_file(path: &Path, bytes: &[u8]) -> Result<(), JobError> {
    jobs::write_atomic(path, bytes)
}

/// Checks one case folder; every problem ends up in the result, nothing is returned early.
pub fn check_case(dir: &Path, opts: &CheckOptions) -> CaseResult {
    let started = Instant::now();
    let fallback_name = dir.file_name().map_or_else(|| dir.display().to_string(), |n| n.to_string_lossy().into_owned());
    let mut result = CaseResult {
        name: fallback_name,
        dir: dir.to_path_buf(),
        description: String::new(),
        passed: false,
        error: None,
        error_kind: None,
        images: true,
        mode: Default::default(),
        job_changes: Vec::new(),
        frames: Vec::new(),
        seconds: 0.0,
    };
    let fail = |mut r: CaseResult, e: JobError| {
        r.error_kind = Some(if e.is_input() { CaseErrorKind::Input } else { CaseErrorKind::Other });
        r.error = Some(e.to_string());
        r.seconds = started.elapsed().as_secs_f64();
        r
    };
    let case = match GoldenCase::load(dir, opts.frames.as_ref()) {
        Ok(c) => c,
        Err(e) => return fail(result, e),
    };
    result.name = case.name.clone();
    result.description = case.file.description.clone();
    result.images = case.file.images;
    result.mode = case.file.compare.mode;
    let case_dir = opts.report_dir.join(&case.name);
    let work = case_dir.join("render");
    if let Err(e) = std::fs::create_dir_all(&work) {
        return fail(result, JobError::output(work, e));
    }
    let new = match produce(&case, &work, opts.rendered.as_deref(), opts.threads) {
        Ok(n) => n,
        Err(e) => return fail(result, e),
    };
    let golden_metrics = read_metrics(&case.metrics_path());
    let tolerances = resolve_mode(case.file.compare, golden_metrics.as_ref().ok());
    // What differs from the job that was blessed: the likely cause of any difference below.
    if let Some(blessed) = golden_metrics.as_ref().ok().and_then(|g| g.blessed_job.as_ref()) {
        match BlessedJob::of(&case.job) {
            Ok(now) => result.job_changes = blessed.differences(&now),
            Err(e) => result.job_changes = vec![format!("cannot compare with the blessed job: {e}")],
        }
    }
    result.mode = tolerances.mode;
    let threshold = case.job.spec().checks.max_local_volume_change.unwrap_or(0.1);
    for nf in &new {
        let files = FrameFiles::new(&case.job.spec().name, nf.frame);
        let stem = files.stem();
        let mut fr = FrameResult {
            frame: nf.frame,
            passed: false,
            image: None,
            image_error: None,
            metrics: Vec::new(),
            metrics_error: None,
            checks: nf.checks.clone(),
            expected_failures: nf
                .checks
                .iter()
                .filter(|c| !c.passed && case.file.expect_failing.expects(c.check, nf.frame))
                .map(|c| c.check.to_string())
                .collect(),
            golden: None,
            images: FrameImages::default(),
        };
        match &golden_metrics {
            Err(e) => fr.metrics_error = Some(e.to_string()),
            Ok(g) => match g.frames.iter().find(|f| f.frame == nf.frame) {
                None => {
                    fr.metrics_error = Some(format!(
                        "{}: frame {} has no approved metrics; run `kinetrace bless`",
                        case.metrics_path().display(),
                        nf.frame
                    ))
                }
                Some(gm) => {
                    let expected = case.file.expect_failing.checks_at(nf.frame);
                    fr.metrics = compare_metrics(gm, &nf.metrics(), &case.file.metrics, &expected);
                    fr.golden = Some(gm.clone());
                }
            },
        }
        let mut pics: Vec<(&str, Option<Vec<u8>>)> = Vec::new();
        if let Some(exr) = &nf.exr {
            let golden_path = case.golden_frame(nf.frame);
            match (FrameImage::read(&golden_path), FrameImage::read(exr)) {
                (Err(e), _) => {
                    fr.image_error = Some(if golden_path.exists() {
                        e.to_string()
                    } else {
                        format!("{}: no approved frame; run `kinetrace bless` on the case", golden_path.display())
                    })
                }
                (_, Err(e)) => fr.image_error = Some(format!("the new frame: {e}")),
                (Ok(g), Ok(n)) => {
                    let (cmp, map) = compare_frames(&g, &n, &tolerances);
                    if !cmp.passed || !fr.metrics.is_empty() || fr.metrics_error.is_some() {
                        pics.push(("new", pictures::beauty(&n).png().ok()));
                        if (g.width, g.height) == (n.width, n.height) {
                            pics.push(("golden", pictures::beauty(&g).png().ok()));
                            pics.push(("diff", pictures::difference(&g, &n).png().ok()));
                            let map = map.unwrap_or_else(|| {
                                super::flip::flip_map(
                                    &g.srgb(),
                                    &n.srgb(),
                                    n.width,
                                    n.height,
                                    super::flip::PIXELS_PER_DEGREE,
                                )
                            });
                            pics.push(("flip", pictures::flip_heat(&map, n.width, n.height).png().ok()));
                        }
                        if let Some(m) = pictures::masks_over(&n, threshold) {
                            pics.push(("masks", m.png().ok()));
                        }
                    }
                    fr.image = Some(cmp);
                }
            }
        }
        fr.passed = fr.image_error.is_none()
            && fr.image.as_ref().is_none_or(|i| i.passed)
            && fr.metrics_error.is_none()
            && fr.metrics.is_empty();
        if !fr.passed
            && let Some(m) = &nf.masks_png
        {
            pics.push(("masks", std::fs::read(m).ok()));
        }
        for (kind, bytes) in pics {
            // A picture that cannot be made is left out of the HTML report; the verdict stands.
            let Some(bytes) = bytes else { continue };
            let rel = format!("{}/{stem}.{kind}.png", case.name);
            if write_file(&opts.report_dir.join(&rel), &bytes).is_ok() {
                let slot = match kind {
                    "new" => &mut fr.images.new,
                    "golden" => &mut fr.images.golden,
                    "diff" => &mut fr.images.diff,
                    "flip" => &mut fr.images.flip,
                    _ => &mut fr.images.masks,
                };
                *slot = Some(rel);
            }
        }
        result.frames.push(fr);
    }
    result.passed = !result.frames.is_empty() && result.frames.iter().all(|f| f.passed);
    result.seconds = started.elapsed().as_secs_f64();
    result
}

#[cfg(test)]
mod mode_tests {
    use super::*;

    #[test]
    fn auto_is_exact_only_on_the_blessing_platform_and_version() {
        let golden = |platform: &str, version: &str| MetricsFile {
            format_version: 1,
            job: "j".into(),
            platform: Some(platform.into()),
            kinetrace_version: Some(version.into()),
            blessed_job: None,
            frames: Vec::new(),
        };
        let auto = ImageTolerances::default();
        assert_eq!(auto.mode, CompareMode::Auto);
        let here = jobs::render_platform();
        let v = env!("CARGO_PKG_VERSION");
        assert_eq!(resolve_mode(auto, Some(&golden(&here, v))).mode, CompareMode::Exact);
        assert_eq!(resolve_mode(auto, Some(&golden("aarch64-macos scalar", v))).mode, CompareMode::Tolerant);
        assert_eq!(resolve_mode(auto, Some(&golden(&here, "0.0.0"))).mode, CompareMode::Tolerant);
        assert_eq!(resolve_mode(auto, None).mode, CompareMode::Tolerant);
        let exact = ImageTolerances { mode: CompareMode::Exact, ..auto };
        assert_eq!(resolve_mode(exact, Some(&golden("elsewhere", v))).mode, CompareMode::Exact);
    }
}
