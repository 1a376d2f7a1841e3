//! The render pipeline: for every frame, sample -> FK -> skin -> BVH -> path trace ->
//! checks -> EXR + PNG -> frame record. The CLI, the REST service and farm tasks all call
//! [`run_job`], so a frame is the same bits whichever way it was asked for.
//!
//! The run contract (what a farm or the service may rely on):
//! * only frames of the job's own range run (`RunOptions::frames` outside it is an input
//!   error), and any subset renders each frame to the same bits as a run over the whole
//!   range: framing, ground and static meshes come from the job's [`JobPlan`], which is
//!   computed over the whole range once and cached beside the outputs;
//! * a frame whose record verifies (see [`crate::frame_record`]) is skipped unless
//!   `RunOptions::force`; files are written temp + fsync + rename, the record last, so a run
//!   killed at any moment leaves only whole frames under final names;
//! * the report (`<name>.report.json`, or `<name>.report.<first>-<last>.json` for a subset)
//!   is written when the run starts (saying it has not finished), and again when it ends,
//!   stops or fails: never once per frame, so the cost of a frame does not grow with the job;
//! * a raised [`CancelToken`] stops the run between frames or between tiles of a frame.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use anim::skinning::Skinning;
use raytracer::{ExrOptions, RenderSettings, SceneAccel, UpdateHint};

use crate::camera::CameraPlan;
use crate::cancel::CancelToken;
use crate::checks::{CheckBaseline, MotionChecks, run_checks_with_masks};
use crate::error::{FieldPath, InputError, JobError, Problem};
use crate::evaluate::Evaluator;
use crate::frame_record::{FileDigest, FrameRecord};
use crate::frames::FrameSet;
use crate::inputs::resolve;
use crate::layout::{self, FrameFiles};
use crate::load::LoadedJob;
use crate::motion_blur::MotionSlices;
use crate::plan::JobPlan;
use crate::report::{
    BvhReport, CameraReport, FrameReport, IkGoalReport, REPORT_FORMAT_VERSION, Report, Settings, StageTimings, Summary,
};
use crate::scene::{build_scene, plan_lights};
use crate::spec::ClipSpec;

/// What the caller may override at run time.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Frames to render instead of the spec's; every one must be in the spec's range
    /// (camera framing still uses the spec's).
    pub frames: Option<FrameSet>,
    /// Output folder instead of the spec's `output.dir`.
    pub out_dir: Option<PathBuf>,
    /// Worker threads (default: all cores); a new pool of them is made for the run unless
    /// `pool` is given.
    pub threads: Option<usize>,
    /// A thread pool to run on instead of one made per run (a service running job after job
    /// keeps one); `threads`, when also given, must be its size.
    pub pool: Option<Arc<rayon::ThreadPool>>,
    /// Render frames again even when their outputs are already there and verify.
    pub force: bool,
    /// Raised from outside to stop the run (between frames, or between tiles of a frame).
    pub cancel: Option<CancelToken>,
}

/// Told about progress; the CLI draws a bar or logs lines, a server updates a job row.
pub trait Progress: Sync {
    /// The run starts; `_total_frames` frames will be rendered or skipped.
    fn start(&self, _total_frames: usize) {}
    /// Frame `_frame` starts rendering now (it was not finished by an earlier run).
    fn frame_started(&self, _frame: i64) {}
    /// A frame was rendered now.
    fn frame_done(&self, _frame: &FrameReport) {}
    /// A frame finished by an earlier run (its record verified); it counts as done.
    fn frame_skipped(&self, _frame: &FrameReport) {}
}

/// A progress sink that ignores everything.
pub struct NoProgress;
impl Progress for NoProgress {}

/// Each rig mesh's skinning method: the job's `skinning_by_mesh`, else the method the rig
/// file asks for (an FBX or USD mesh's dual quaternions), else `None` (the job's
/// `skinning`); the one reading of it that `render`, `validate` and `pose --job` share. Every
/// name that is not one of the rig's meshes is a problem.
pub(crate) fn mesh_skinning(job: &LoadedJob) -> Result<Vec<Option<Skinning>>, InputError> {
    let by_mesh = &job.spec.skinning_by_mesh;
    let names: Vec<&str> = job.rig.meshes.iter().map(|m| m.name.as_str()).collect();
    let problems = by_mesh
        .keys()
        .filter(|name| !names.contains(&name.as_str()))
        .map(|name| {
            let p = Problem::not_found(
                FieldPath::root().key("skinning_by_mesh").key(name.as_str()),
                format!("the rig has no mesh named '{name}' (it has: {})", names.join(", ")),
            );
            match &job.spec_path {
                Some(file) => p.in_file(file),
                None => p,
            }
        })
        .collect();
    match InputError::new(problems) {
        Some(e) => Err(e),
        None => {
            Ok(job.rig.meshes.iter().map(|m| by_mesh.get(&m.name).map(|s| Skinning::from(*s)).or(m.skinning)).collect())
        }
    }
}

/// The output folder a run will write to.
pub fn output_dir(job: &LoadedJob, opts: &RunOptions) -> PathBuf {
    opts.out_dir.clone().unwrap_or_else(|| resolve(&job.base_dir, &job.spec.output.dir))
}

/// A folder that cannot be created: the user's input (exit 2) when the OS says the path is
/// wrong (missing parent, not a folder, no permission, read-only), named by the option
/// (`out`, the CLI's `--out`) or the job's field (`output.dir`) with the OS reason; any
/// other failure (a full disk) is an output failure worth retrying.
pub(crate) fn output_dir_error(dir: &Path, from_option: bool, e: std::io::Error) -> JobError {
    use std::io::ErrorKind as K;
    if matches!(
        e.kind(),
        K::NotFound | K::PermissionDenied | K::NotADirectory | K::ReadOnlyFilesystem | K::AlreadyExists
    ) {
        let field = if from_option { "out" } else { "output.dir" };
        return JobError::field(field, format!("cannot create {}: {e}", dir.display()));
    }
    JobError::output(dir.to_path_buf(), e)
}

/// The frames a run covers: `opts.frames`, checked against the job's range, or the job's.
pub fn frames_to_run(job: &LoadedJob, opts: &RunOptions) -> Result<FrameSet, JobError> {
    job.frames_among(opts.frames.as_ref())
}

/// Where a run over `frames` writes its report (see [`layout::report`]).
pub fn report_path(job: &LoadedJob, opts: &RunOptions, frames: &FrameSet) -> PathBuf {
    let chunk = (frames.frames() != job.frames.frames())
        .then(|| (frames.frames().first().copied(), frames.frames().last().copied()))
        .and_then(|(a, b)| Some((a?, b?)));
    output_dir(job, opts).join(layout::report(&job.spec.name, chunk))
}

/// Runs the job on `opts.pool`, or on a new pool of `opts.threads` threads, and returns the
/// report (also written to [`report_path`]). Failed checks are in the report, not an error; a
/// raised cancel token gives [`JobError::Cancelled`] after the report is written.
pub fn run_job(job: &LoadedJob, opts: &RunOptions, progress: &dyn Progress) -> Result<Report, JobError> {
    if let Some(pool) = &opts.pool {
        let threads = pool.current_num_threads();
        if opts.threads.is_some_and(|t| t != threads) {
            let message =
                format!("is {}, but the pool given to run on has {threads} threads", opts.threads.unwrap_or(0));
            return Err(JobError::field("threads", message));
        }
        return pool.install(|| run_in_pool(job, opts, threads, progress));
    }
    let threads = opts.threads.unwrap_or_else(crate::threads::all_cores);
    let pool = crate::threads::worker_pool(threads)?;
    pool.install(|| run_in_pool(job, opts, threads, progress))
}

fn ms(d: std::time::Duration) -> f64 {
    d.as_secs_f64() * 1000.0
}

fn run_in_pool(
    job: &LoadedJob,
    opts: &RunOptions,
    threads: usize,
    progress: &dyn Progress,
) -> Result<Report, JobError> {
    let started = Instant::now();
    let spec = &job.spec;
    let frames = frames_to_run(job, opts)?;
    let out_dir = output_dir(job, opts);
    std::fs::create_dir_all(&out_dir).map_err(|e| output_dir_error(&out_dir, opts.out_dir.is_some(), e))?;
    let skinning = Skinning::from(spec.skinning);
    let mut eval = Evaluator::new(&job.rig, &job.clip, skinning);
    eval.mesh_skinning = mesh_skinning(job)?;

    // Framing, ground and static meshes over all of the spec's frames (cached per job), so
    // any subset renders identically and a one-frame task costs about one frame.
    let (plan, plan_source) = JobPlan::for_job(job, &mut eval, &out_dir)?;
    tracing::debug!(source = ?plan_source, "job plan");
    // The motion checks judge the clip over time: analysed once over the whole range (cached
    // like the plan), so every chunk reads the same verdicts.
    let (motion_checks, motion_source) = MotionChecks::for_job(job, &mut eval, Some(&out_dir))?;
    let plot = out_dir.join(crate::layout::motion_html(&spec.name));
    if motion_checks.analysis.is_some() && (motion_source == crate::plan::PlanSource::Computed || !plot.exists()) {
        crate::motion_plot::write_motion_html(&out_dir, &spec.name, &motion_checks, &spec.checks)?;
    }
    let bounds = plan.bounds();
    let r = &spec.render;
    let (camera_plan, camera_warnings) = CameraPlan::new(&r.camera, &job.rig, &bounds, r.width, r.height)?;
    // The report's camera: the first frame's (a glTF camera may move; frames report theirs).
    let first = frames.frames().first().or(job.frames.frames().first()).copied().unwrap_or(0);
    eval.evaluate(first as f64 / spec.fps, false);
    let first_camera = camera_plan.camera(&eval.world).map_err(|source| JobError::Camera {
        frame: first,
        slice: None,
        source: Box::new(source),
    })?;
    let mut motion = MotionSlices::new(r.motion_blur.as_ref(), spec.fps, &eval);
    crate::scene::check_material_overrides(&job.rig, r)?;
    let lights = plan_lights(r);
    let ground_height = Some(bounds.min.y);
    let baseline = CheckBaseline::with_skinning(&job.rig, &eval.mesh_skinning, skinning);
    let mut warnings = job.rig.warnings.clone();
    warnings.extend(baseline.notes(&job.rig));
    warnings.extend(camera_warnings);
    warnings.extend(crate::job_warnings::job_warnings(job));
    warnings.extend(motion_checks.warnings.iter().cloned());

    let mut report = Report {
        format_version: REPORT_FORMAT_VERSION,
        kinetrace_version: env!("CARGO_PKG_VERSION").to_string(),
        job: spec.name.clone(),
        spec: job.spec_path.as_ref().map(|p| p.display().to_string()),
        rig: job.rig_path.display().to_string(),
        clip: describe_clip(&spec.clip),
        job_hash: job.content_hash.clone(),
        job_frames: job.frames.spec().to_string(),
        frames_requested: frames.spec().to_string(),
        settings: Settings {
            width: r.width,
            height: r.height,
            spp: r.spp,
            max_depth: r.max_depth,
            seed: r.seed,
            fps: spec.fps,
            skinning: skinning.name().into(),
            threads,
            motion_blur: r.motion_blur,
        },
        camera: CameraReport { gltf_camera: camera_plan.gltf_name(), ..CameraReport::from(&first_camera) },
        warnings,
        frames: Vec::new(),
        summary: Summary {
            passed: true,
            interrupted: Some("the run has not finished (it is still running, or it was killed)".into()),
            ..Default::default()
        },
    };
    let report_path = report_path(job, opts, &frames);
    report.write(&report_path)?;
    let exr_options = ExrOptions {
        pixel_type: spec.output.pixel.into(),
        compression: spec.output.compression.into(),
        attributes: Vec::new(),
    };

    let mut bvh = BvhState { accel: SceneAccel::default(), static_meshes: plan.static_meshes, previous_trace_ms: None };
    let ctx = FrameContext {
        job,
        camera_plan: &camera_plan,
        lights: &lights,
        ground_height,
        baseline: &baseline,
        motion: &motion_checks,
        out_dir: &out_dir,
        exr_options: &exr_options,
        cancel: opts.cancel.as_ref(),
    };
    let finish = |report: &mut Report, interrupted: Option<String>| -> Result<(), JobError> {
        report.summary.frames_rendered = report.frames.len();
        report.summary.frames_missing =
            frames.frames().iter().copied().filter(|f| !report.frames.iter().any(|r| r.frame == *f)).collect();
        report.summary.interrupted = interrupted;
        report.summary.total_seconds = started.elapsed().as_secs_f64();
        report.write(&report_path)
    };
    progress.start(frames.len());
    for &frame in frames.frames() {
        let done =
            (!opts.force).then(|| FrameRecord::verified(&out_dir, &spec.name, &job.content_hash, frame)).flatten();
        let result = match done {
            Some(record) => {
                report.summary.frames_skipped.push(frame);
                progress.frame_skipped(&record.report);
                Ok(record.report)
            }
            None if opts.cancel.as_ref().is_some_and(CancelToken::is_cancelled) => Err(JobError::Cancelled { done: 0 }),
            None => {
                progress.frame_started(frame);
                render_frame(&ctx, &mut eval, frame, &mut motion, &mut bvh).inspect(|fr| progress.frame_done(fr))
            }
        };
        match result {
            Ok(fr) => {
                if !fr.passed {
                    report.summary.passed = false;
                    report.summary.frames_failed.push(frame);
                }
                report.frames.push(fr);
            }
            Err(JobError::Cancelled { .. }) => {
                let done = report.frames.len();
                finish(&mut report, Some(format!("stopped on request after {done} finished frame(s)")))?;
                return Err(JobError::Cancelled { done });
            }
            Err(e) => {
                report.summary.error = Some(e.to_string());
                report.summary.passed = false;
                finish(&mut report, Some(format!("stopped by an error at frame {frame}")))?;
                return Err(e);
            }
        }
    }
    finish(&mut report, None)?;
    Ok(report)
}

fn describe_clip(c: &ClipSpec) -> String {
    match c {
        ClipSpec::Embedded(e) => match &e.animation {
            None => "embedded (first animation)".into(),
            Some(a) => format!("embedded '{}'", a.selector()),
        },
        ClipSpec::Keyframes(k) => match &k.path {
            Some(p) => format!("keyframes {p}"),
            None => "keyframes (inline)".into(),
        },
        ClipSpec::Rest(_) => "rest pose".into(),
        ClipSpec::Ik(ik) => format!(
            "ik ({} goals) on {}",
            ik.layer.goals.len(),
            ik.base.as_deref().map_or_else(|| "rest pose".to_string(), describe_clip)
        ),
        ClipSpec::Bvh(b) => format!("bvh {} (retargeted)", b.path),
        ClipSpec::Fbx(f) => match &f.animation {
            Some(a) => format!("fbx {} '{}' (retargeted)", f.path, a.selector()),
            None => format!("fbx {} (retargeted)", f.path),
        },
        ClipSpec::Usd(u) => match &u.animation {
            Some(a) => format!("usd {} '{}' (retargeted)", u.path, a.selector()),
            None => format!("usd {} (retargeted)", u.path),
        },
    }
}

/// What every frame of a run shares.
struct FrameContext<'a> {
    job: &'a LoadedJob,
    camera_plan: &'a CameraPlan,
    lights: &'a [raytracer::Light],
    ground_height: Option<f32>,
    baseline: &'a CheckBaseline,
    motion: &'a MotionChecks,
    out_dir: &'a Path,
    exr_options: &'a ExrOptions,
    cancel: Option<&'a CancelToken>,
}

/// Renders, checks and writes one frame, then its record.
fn render_frame(
    ctx: &FrameContext<'_>,
    eval: &mut Evaluator,
    frame: i64,
    motion: &mut Option<MotionSlices>,
    bvh: &mut BvhState,
) -> Result<FrameReport, JobError> {
    let FrameContext {
        job,
        camera_plan,
        lights,
        ground_height,
        baseline,
        motion: motion_checks,
        out_dir,
        exr_options,
        cancel,
    } = *ctx;
    let spec = &job.spec;
    let r = &spec.render;
    let t_start = Instant::now();
    let time = frame as f64 / spec.fps;
    let et = eval.evaluate(time, true);

    // The checks run first: their per-face masks go into the scene as EXR channels.
    let tc = Instant::now();
    let (mut checks, masks) = run_checks_with_masks(&spec.checks, baseline, eval);
    checks.extend(crate::checks::ik_check(&job.clip, eval));
    checks.extend(motion_checks.results(&spec.checks, frame));
    let checks_time = tc.elapsed();

    let t0 = Instant::now();
    let mut scene = build_scene(&job.rig, &job.assets, eval, r, ground_height, lights, &job.environment, &masks);
    for (mesh, &is_static) in scene.meshes.iter_mut().zip(&bvh.static_meshes) {
        mesh.is_static = is_static;
    }
    let hint = UpdateHint { previous_trace_ms: bvh.previous_trace_ms, ..Default::default() };
    let bvh_update =
        bvh.accel.update(&scene, &hint).map_err(|source| JobError::Render { frame, slice: None, source })?;
    let accel = &bvh.accel;
    let camera = camera_plan.camera(&eval.world).map_err(|source| JobError::Camera {
        frame,
        slice: None,
        source: Box::new(source),
    })?;
    // Motion blur: the slices' poses, scenes and BVHs (the checks stay on the frame's pose).
    let slice_times = match motion.as_mut() {
        None => Default::default(),
        Some(m) => m.prepare(frame, time, camera_plan, &hint, |slice_eval| {
            let mut s = build_scene(&job.rig, &job.assets, slice_eval, r, ground_height, lights, &job.environment, &[]);
            for (mesh, &is_static) in s.meshes.iter_mut().zip(&bvh.static_meshes) {
                mesh.is_static = is_static;
            }
            s
        })?,
    };
    let t1 = Instant::now();
    let settings =
        RenderSettings { width: r.width, height: r.height, spp: r.spp, max_depth: r.max_depth, seed: r.seed, frame };
    let frame_slice = raytracer::SceneSlice { scene: &scene, accel, camera: &camera };
    let slices = motion.as_ref().map(MotionSlices::slices).unwrap_or_default();
    let film = match cancel {
        None => raytracer::render_motion(frame_slice, &slices, &settings),
        Some(c) => raytracer::render_motion_until(frame_slice, &slices, &settings, c.flag()),
    }
    .map_err(|e| match e {
        raytracer::RenderError::Stopped => JobError::Cancelled { done: 0 },
        source => JobError::Render { frame, slice: None, source },
    })?;
    let t2 = Instant::now();
    bvh.previous_trace_ms = Some(ms(t2 - t1));

    let names = FrameFiles::new(&spec.name, frame);
    let exr_name = names.exr();
    let mut opts = exr_options.clone();
    opts.attributes = vec![
        ("kinetrace/job".into(), spec.name.clone()),
        ("kinetrace/frame".into(), frame.to_string()),
        ("kinetrace/time".into(), format!("{time}")),
        ("kinetrace/spp".into(), r.spp.to_string()),
        ("kinetrace/seed".into(), r.seed.to_string()),
        ("kinetrace/version".into(), env!("CARGO_PKG_VERSION").to_string()),
    ];
    let exr_path = out_dir.join(&exr_name);
    raytracer::write_exr(&exr_path, &film, &opts).map_err(|e| JobError::output(exr_path.clone(), e))?;
    // The preview is the clean beauty image; the check overlay is its own image, written
    // where a check failed (or always / never, as `output.check_overlay` says).
    let failed = checks.iter().any(|c| !c.passed);
    let png = if spec.output.png {
        let preview = |name: String, overlay: bool| {
            let p = out_dir.join(&name);
            let volume_threshold = spec.checks.max_local_volume_change.unwrap_or(0.1) as f32;
            let opts = raytracer::PreviewOptions { exposure: spec.output.exposure, overlay, volume_threshold };
            raytracer::write_png_preview(&p, &film, &opts).map_err(|e| JobError::output(p.clone(), e)).map(|()| name)
        };
        let overlay = match spec.output.check_overlay {
            crate::spec::OverlaySpec::Always => true,
            crate::spec::OverlaySpec::Failed => failed,
            crate::spec::OverlaySpec::Never => false,
        };
        let checks_png = overlay.then(|| preview(names.checks_png(), true)).transpose()?;
        Some((preview(names.png(), false)?, checks_png))
    } else {
        None
    };
    let (png, checks_png) = png.map_or((None, None), |(p, c)| (Some(p), c));
    let t4 = Instant::now();
    let passed = checks.iter().all(|c| c.passed);
    let report = FrameReport {
        frame,
        time,
        exr: exr_name,
        png,
        checks_png,
        timings_ms: StageTimings {
            sample: ms(et.sample + slice_times.eval.sample),
            fk: ms(et.fk + slice_times.eval.fk),
            skin: ms(et.skin + slice_times.eval.skin),
            // With motion blur: every slice's scene and BVH (their posing counts above).
            bvh: ms((t1 - t0).saturating_sub(slice_times.eval.sample + slice_times.eval.fk + slice_times.eval.skin)),
            render: ms(t2 - t1),
            checks: ms(checks_time),
            write: ms(t4 - t2),
            total: ms(t4 - t_start),
        },
        triangles: accel.triangle_count(),
        rays: film.stats.total_rays,
        nonfinite_samples: film.stats.nonfinite_samples,
        checks,
        passed,
        ik: eval.ik.iter().map(IkGoalReport::from).collect(),
        camera: camera_plan.moves().then(|| CameraReport::from(&camera)),
        bvh: Some(BvhReport::from(&bvh_update)),
    };
    // The record goes last: it vouches for files that are already whole on disk.
    let mut files = vec![FileDigest::of(out_dir, &report.exr)?];
    for png in report.png.iter().chain(&report.checks_png) {
        files.push(FileDigest::of(out_dir, png)?);
    }
    let record = FrameRecord {
        format_version: crate::frame_record::FRAME_RECORD_VERSION,
        kinetrace_version: env!("CARGO_PKG_VERSION").to_string(),
        job_hash: job.content_hash.clone(),
        frame,
        files,
        report,
    };
    record.write(out_dir, &names)?;
    Ok(record.report)
}

/// The BVH carried from frame to frame: the static meshes' layer is built once, the moving
/// meshes' one refitted or rebuilt (see `raytracer::accel::bvh_update`).
struct BvhState {
    accel: SceneAccel,
    /// Per rig mesh: it never moves over the spec's frames.
    static_meshes: Vec<bool>,
    /// Render milliseconds of the previous frame, for the refit-or-rebuild choice.
    previous_trace_ms: Option<f64>,
}
