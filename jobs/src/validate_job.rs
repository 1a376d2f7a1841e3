//! `kinetrace validate`: pose, skin and check every frame of a job without path tracing.
//! A rig team checks a thousand-frame clip in seconds; golden cases that hold metrics only
//! are checked this way.
//!
//! It runs the very code the render pipeline runs for these stages ([`Evaluator`],
//! [`CheckBaseline`], [`run_checks_with_masks`]) and writes `<out>/<name>.validate.json`
//! (the frames' check results, IK residuals and verdicts; the motion checks' plots in
//! `<name>.motion.html`) and, per frame, the deformation
//! masks as an image `<name>.<frame:04>.masks.png`: the skinned meshes seen from the front
//! (+z, orthographic, framed on the whole clip), flat-shaded grey, intersecting faces red,
//! joint regions that lost volume blue and gained volume yellow (from half the check's
//! threshold, as in the render previews).

use std::path::{Path, PathBuf};
use std::time::Instant;

use anim::skinning::Skinning;
use glam::Vec3;
use serde::{Deserialize, Serialize};

use crate::checks::ik_check;
use crate::checks::{CheckBaseline, CheckResult, FaceMasks, MotionChecks, run_checks_with_masks};
use crate::error::JobError;
use crate::evaluate::Evaluator;
use crate::frames::FrameSet;
use crate::layout::{self, FrameFiles};
use crate::load::LoadedJob;
use crate::pipeline::mesh_skinning;
use crate::report::IkGoalReport;

/// One frame's checks.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct ValidatedFrame {
    /// Frame number.
    pub frame: i64,
    /// Clip time, seconds.
    pub time: f64,
    /// Every check's result on this frame.
    pub checks: Vec<CheckResult>,
    /// Per IK goal: how close its effector came (IK clips only).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub ik: Vec<IkGoalReport>,
    /// Every check passed.
    pub passed: bool,
    /// The mask image, relative to the output folder (absent when images are off).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub masks: Option<String>,
}

/// `<name>.validate.json`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct ValidateReport {
    /// Version of this report's format.
    pub format_version: u32,
    /// Version of the kinetrace that wrote the report.
    pub kinetrace_version: String,
    /// The job's `name`.
    pub job: String,
    /// The frame range that was validated.
    pub frames_requested: String,
    /// Things worth a look that did not stop the run, one sentence each.
    pub warnings: Vec<String>,
    /// One entry per frame, in frame order.
    pub frames: Vec<ValidatedFrame>,
    /// Frames where a check failed (empty when all passed).
    pub frames_failed: Vec<i64>,
    /// No frame failed.
    pub passed: bool,
    /// Wall-clock seconds of the run.
    pub total_seconds: f64,
}

/// What `validate` is asked for.
#[derive(Debug, Clone, Default)]
pub struct ValidateOptions {
    /// Frames instead of the job's (they must be among the job's).
    pub frames: Option<FrameSet>,
    /// Where to write the report and the masks; `None`: write nothing.
    pub out_dir: Option<PathBuf>,
    /// Write the mask images (with `out_dir`).
    pub mask_images: bool,
}

/// Poses, skins and checks the frames; failed checks are in the report, not an error.
pub fn validate_job(job: &LoadedJob, opts: &ValidateOptions) -> Result<ValidateReport, JobError> {
    let started = Instant::now();
    let spec = &job.spec;
    let frames = job.frames_among(opts.frames.as_ref())?;
    let skinning = Skinning::from(spec.skinning);
    let mut eval = Evaluator::new(&job.rig, &job.clip, skinning);
    eval.mesh_skinning = mesh_skinning(job)?;
    let baseline = CheckBaseline::with_skinning(&job.rig, &eval.mesh_skinning, skinning);
    let mut warnings = job.rig.warnings.clone();
    warnings.extend(baseline.notes(&job.rig));
    warnings.extend(crate::job_warnings::job_warnings(job));
    if let Some(dir) = &opts.out_dir {
        std::fs::create_dir_all(dir).map_err(|e| JobError::output(dir.clone(), e))?;
    }
    // The motion checks over the job's whole range, once (cached beside the report), and
    // their plots.
    let (motion, _) = MotionChecks::for_job(job, &mut eval, opts.out_dir.as_deref())?;
    warnings.extend(motion.warnings.iter().cloned());
    if let Some(dir) = &opts.out_dir
        && motion.analysis.is_some()
    {
        crate::motion_plot::write_motion_html(dir, &spec.name, &motion, &spec.checks)?;
    }
    // The mask images' framing: the clip's bounds over the job's frames (like the renders).
    let view = (opts.mask_images && opts.out_dir.is_some()).then(|| {
        let b = crate::plan::JobPlan::compute(job, &mut eval).bounds();
        (b.min, b.max)
    });
    let threshold = spec.checks.max_local_volume_change.unwrap_or(0.1) as f32;
    let mut out = Vec::with_capacity(frames.len());
    for &frame in frames.frames() {
        let time = frame as f64 / spec.fps;
        eval.evaluate(time, true);
        let (mut checks, masks) = run_checks_with_masks(&spec.checks, &baseline, &eval);
        checks.extend(ik_check(&job.clip, &eval));
        checks.extend(motion.results(&spec.checks, frame));
        let mut masks_name = None;
        if let (Some(dir), Some(view)) = (&opts.out_dir, view) {
            let name = FrameFiles::new(&spec.name, frame).masks_png();
            let (w, h) = (spec.render.width.clamp(16, 1024), spec.render.height.clamp(16, 1024));
            let rgb = rasterize_masks(&eval, &masks, view, w, h, threshold);
            write_png(&dir.join(&name), w, h, &rgb)?;
            masks_name = Some(name);
        }
        let passed = checks.iter().all(|c| c.passed);
        out.push(ValidatedFrame {
            frame,
            time,
            checks,
            ik: eval.ik.iter().map(IkGoalReport::from).collect(),
            passed,
            masks: masks_name,
        });
    }
    let frames_failed: Vec<i64> = out.iter().filter(|f| !f.passed).map(|f| f.frame).collect();
    let report = ValidateReport {
        format_version: 1,
        kinetrace_version: env!("CARGO_PKG_VERSION").to_string(),
        job: spec.name.clone(),
        frames_requested: frames.spec().to_string(),
        warnings,
        passed: frames_failed.is_empty(),
        frames_failed,
        frames: out,
        total_seconds: started.elapsed().as_secs_f64(),
    };
    if let Some(dir) = &opts.out_dir {
        let text = serde_json::to_string_pretty(&report).expect("reports always serialise");
        crate::files::write_atomic(&dir.join(layout::validate_report(&spec.name)), text.as_bytes())?;
    }
    Ok(report)
}

/// Draws the skinned meshes with their masks: orthographic along -z, z-buffered,
/// edge-function triangle fill (pixel centres), flat shading by the face normal's z.
/// Hand-written: a few lines of rasterisation instead of tracing rays for a check view.
pub(crate) fn rasterize_masks(
    eval: &Evaluator,
    masks: &[FaceMasks],
    (lo, hi): (Vec3, Vec3),
    width: u32,
    height: u32,
    volume_threshold: f32,
) -> Vec<[u8; 3]> {
    let (w, h) = (width as usize, height as usize);
    let mut rgb = vec![[28u8, 30, 36]; w * h];
    let mut depth = vec![f32::NEG_INFINITY; w * h];
    let size = (hi - lo).max(Vec3::splat(1e-6));
    let scale = 0.92 * (w as f32 / size.x).min(h as f32 / size.y);
    let centre = (lo + hi) * 0.5;
    let to_px =
        |p: Vec3| Vec3::new((p.x - centre.x) * scale + w as f32 * 0.5, h as f32 * 0.5 - (p.y - centre.y) * scale, p.z);
    for (mi, (mesh, skinned)) in eval.rig.meshes.iter().zip(&eval.skinned).enumerate() {
        for (f, tri) in mesh.indices.iter().enumerate() {
            let [a, b, c] = tri.map(|v| skinned.positions.get(v as usize).copied().unwrap_or(Vec3::NAN));
            if !(a.is_finite() && b.is_finite() && c.is_finite()) {
                continue;
            }
            let n = (b - a).cross(c - a).normalize_or_zero();
            let shade = 0.3 + 0.6 * n.z.abs();
            let m = masks.get(mi);
            let hit = m.and_then(|m| m.intersection.get(f)).is_some_and(|v| *v > 0.5);
            let vol = m.and_then(|m| m.volume.get(f)).copied().unwrap_or(0.0);
            let base = if hit {
                [0.95, 0.15, 0.12]
            } else if vol < -0.5 * volume_threshold {
                [0.2, 0.35, 1.0]
            } else if vol > 0.5 * volume_threshold {
                [1.0, 0.85, 0.2]
            } else {
                [0.8, 0.8, 0.8]
            };
            let colour = base.map(|c: f32| (c * shade * 255.0).clamp(0.0, 255.0) as u8);
            let (pa, pb, pc) = (to_px(a), to_px(b), to_px(c));
            let area = (pb.x - pa.x) * (pc.y - pa.y) - (pb.y - pa.y) * (pc.x - pa.x);
            if area.abs() < 1e-12 {
                continue;
            }
            let x0 = pa.x.min(pb.x).min(pc.x).floor().max(0.0) as usize;
            let x1 = (pa.x.max(pb.x).max(pc.x).ceil() as usize).min(w);
            let y0 = pa.y.min(pb.y).min(pc.y).floor().max(0.0) as usize;
            let y1 = (pa.y.max(pb.y).max(pc.y).ceil() as usize).min(h);
            for y in y0..y1 {
                for x in x0..x1 {
                    let (px, py) = (x as f32 + 0.5, y as f32 + 0.5);
                    let e = |p: Vec3, q: Vec3| ((q.x - p.x) * (py - p.y) - (q.y - p.y) * (px - p.x)) / area;
                    let (wa, wb, wc) = (e(pb, pc), e(pc, pa), e(pa, pb));
                    if wa < 0.0 || wb < 0.0 || wc < 0.0 {
                        continue;
                    }
                    let z = wa * pa.z + wb * pb.z + wc * pc.z;
                    let i = y * w + x;
                    if z > depth[i] {
                        depth[i] = z;
                        rgb[i] = colour;
                    }
                }
            }
        }
    }
    rgb
}

/// Writes an 8-bit RGB PNG atomically.
pub(crate) fn write_png(path: &Path, width: u32, height: u32, rgb: &[[u8; 3]]) -> Result<(), JobError> {
    let bytes = crate::files::png_bytes(width, height, rgb).map_err(|e| JobError::output(path.to_path_buf(), e))?;
    crate::files::write_atomic(path, &bytes)
}
