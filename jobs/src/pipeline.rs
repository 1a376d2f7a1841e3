//! The render pipeline: for every frame, sample -> FK -> skin -> BVH -> path trace ->
//! checks -> EXR + PNG, with a report written after every frame so that a run that stops
//! keeps what it finished. The CLI and (later) the REST server both call [`run_job`].

use std::path::{Path, PathBuf};
use std::time::Instant;

use anim::skinning::Skinning;
use raytracer::{Compression, ExrOptions, PixelType, RenderSettings, SceneAccel, UpdateHint};

use crate::camera::CameraPlan;
use crate::checks::{CheckBaseline, run_checks_with_masks};
use crate::error::JobError;
use crate::evaluate::Evaluator;
use crate::frames::FrameSet;
use crate::load::{LoadedJob, resolve};
use crate::motion::MotionSlices;
use crate::report::{BvhReport, CameraReport, FrameReport, IkGoalReport, Report, Settings, StageTimings, Summary};
use crate::scene::{ClipBounds, build_scene, plan_lights};
use crate::spec::{ClipSpec, CompressionSpec, PixelSpec, SkinningSpec};

/// What the caller may override at run time.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Frames to render instead of the spec's (camera framing still uses the spec's).
    pub frames: Option<FrameSet>,
    /// Output folder instead of the spec's `output.dir`.
    pub out_dir: Option<PathBuf>,
    /// Worker threads (default: all cores).
    pub threads: Option<usize>,
}

/// Told about progress; the CLI draws a bar or logs lines, a server updates a job row.
pub trait Progress: Sync {
    fn start(&self, _total_frames: usize) {}
    fn frame_done(&self, _frame: &FrameReport) {}
}

/// A progress sink that ignores everything.
pub struct NoProgress;
impl Progress for NoProgress {}

pub fn skinning_of(spec: SkinningSpec) -> Skinning {
    match spec {
        SkinningSpec::Rigid => Skinning::Rigid,
        SkinningSpec::Lbs => Skinning::Lbs,
        SkinningSpec::Dqs => Skinning::Dqs,
    }
}

/// The output folder a run will write to.
pub fn output_dir(job: &LoadedJob, opts: &RunOptions) -> PathBuf {
    opts.out_dir.clone().unwrap_or_else(|| resolve(&job.base_dir, &job.spec.output.dir))
}

/// Runs the job on a pool of `opts.threads` threads and returns the report (also written to
/// `<out>/report.json`). Failed checks are in the report, not an error.
pub fn run_job(job: &LoadedJob, opts: &RunOptions, progress: &dyn Progress) -> Result<Report, JobError> {
    let threads = opts.threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    if threads == 0 || threads > 1024 {
        return Err(JobError::input(format!("--threads must be between 1 and 1024, got {threads}")));
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| JobError::Render { frame: 0, message: format!("cannot start {threads} worker threads: {e}") })?;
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
    let out_dir = output_dir(job, opts);
    std::fs::create_dir_all(&out_dir)
        .map_err(|e| JobError::Output { path: out_dir.clone(), message: e.to_string() })?;
    let frames = opts.frames.clone().unwrap_or_else(|| job.frames.clone());
    let skinning = skinning_of(spec.skinning);
    let mut eval = Evaluator::new(&job.rig, &job.clip, skinning);
    for name in spec.skinning_by_mesh.keys() {
        if !job.rig.meshes.iter().any(|m| &m.name == name) {
            let names: Vec<&str> = job.rig.meshes.iter().map(|m| m.name.as_str()).collect();
            return Err(JobError::input(format!(
                "skinning_by_mesh: the rig has no mesh named '{name}' (it has: {})",
                names.join(", ")
            )));
        }
    }
    eval.mesh_skinning =
        job.rig.meshes.iter().map(|m| spec.skinning_by_mesh.get(&m.name).map(|s| skinning_of(*s))).collect();

    // Framing and ground over all of the spec's frames, so any subset renders identically.
    // The same pass finds the static meshes: skinned positions bitwise equal on every frame.
    let mut bounds: Option<ClipBounds> = None;
    let mut statics = StaticMeshes::default();
    for &f in job.frames.frames() {
        eval.evaluate(f as f64 / spec.fps, true);
        statics.observe(&eval);
        if let Some((lo, hi)) = eval.bounds() {
            bounds = Some(match bounds {
                None => ClipBounds { min: lo, max: hi },
                Some(b) => ClipBounds { min: b.min.min(lo), max: b.max.max(hi) },
            });
        }
    }
    let bounds = bounds.unwrap_or(ClipBounds { min: glam::Vec3::splat(-1.0), max: glam::Vec3::splat(1.0) });
    let r = &spec.render;
    let (camera_plan, camera_warnings) = CameraPlan::new(&r.camera, &job.rig, &bounds, r.width, r.height)?;
    // The report's camera: the first frame's (a glTF camera may move; frames report theirs).
    let first = frames.frames().first().or(job.frames.frames().first()).copied().unwrap_or(0);
    eval.evaluate(first as f64 / spec.fps, false);
    let first_camera = camera_plan.camera(&eval.world).map_err(|message| JobError::Render { frame: first, message })?;
    let mut motion = MotionSlices::new(r.motion_blur.as_ref(), spec.fps, &eval);
    crate::scene::check_material_overrides(&job.rig, r).map_err(JobError::input)?;
    let lights = plan_lights(r);
    let ground_height = Some(bounds.min.y);
    let baseline = CheckBaseline::with_skinning(&job.rig, &eval.mesh_skinning, skinning);
    let mut warnings = job.rig.warnings.clone();
    warnings.extend(baseline.notes(&job.rig));
    warnings.extend(camera_warnings);

    let mut report = Report {
        kinetrace_version: env!("CARGO_PKG_VERSION").to_string(),
        job: spec.name.clone(),
        spec: job.spec_path.as_ref().map(|p| p.display().to_string()),
        rig: job.rig_path.display().to_string(),
        clip: describe_clip(&spec.clip),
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
        summary: Summary { passed: true, ..Default::default() },
    };
    let report_path = out_dir.join("report.json");
    let exr_options = ExrOptions {
        pixel_type: match spec.output.pixel {
            PixelSpec::Half => PixelType::Half,
            PixelSpec::Float => PixelType::Float,
        },
        compression: match spec.output.compression {
            CompressionSpec::None => Compression::None,
            CompressionSpec::Rle => Compression::Rle,
            CompressionSpec::Zip => Compression::Zip,
            CompressionSpec::Piz => Compression::Piz,
            CompressionSpec::Pxr24 => Compression::Pxr24,
        },
        attributes: Vec::new(),
    };

    let mut bvh = BvhState { accel: SceneAccel::default(), static_meshes: statics.flags(), previous_trace_ms: None };
    progress.start(frames.len());
    for &frame in frames.frames() {
        match render_frame(
            job,
            &mut eval,
            frame,
            &camera_plan,
            &mut motion,
            &lights,
            ground_height,
            &baseline,
            &out_dir,
            &exr_options,
            &mut bvh,
        ) {
            Ok(fr) => {
                if !fr.passed {
                    report.summary.passed = false;
                    report.summary.frames_failed.push(frame);
                }
                progress.frame_done(&fr);
                report.frames.push(fr);
                report.summary.frames_rendered = report.frames.len();
                report.summary.total_seconds = started.elapsed().as_secs_f64();
                report.write(&report_path)?;
            }
            Err(e) => {
                report.summary.error = Some(e.to_string());
                report.summary.passed = false;
                report.summary.total_seconds = started.elapsed().as_secs_f64();
                report.write(&report_path)?;
                return Err(e);
            }
        }
    }
    report.summary.total_seconds = started.elapsed().as_secs_f64();
    report.write(&report_path)?;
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
            ik.goals.len(),
            ik.base.as_deref().map_or_else(|| "rest pose".to_string(), describe_clip)
        ),
        ClipSpec::Bvh(b) => format!("bvh {} (retargeted)", b.path),
    }
}

/// `<name>.<frame:04>`
pub fn frame_stem(name: &str, frame: i64) -> String {
    format!("{name}.{frame:04}")
}

#[allow(clippy::too_many_arguments)]
fn render_frame(
    job: &LoadedJob,
    eval: &mut Evaluator,
    frame: i64,
    camera_plan: &CameraPlan,
    motion: &mut Option<MotionSlices>,
    lights: &[raytracer::Light],
    ground_height: Option<f32>,
    baseline: &CheckBaseline,
    out_dir: &Path,
    exr_options: &ExrOptions,
    bvh: &mut BvhState,
) -> Result<FrameReport, JobError> {
    let spec = &job.spec;
    let r = &spec.render;
    let t_start = Instant::now();
    let time = frame as f64 / spec.fps;
    let et = eval.evaluate(time, true);

    // The checks run first: their per-face masks go into the scene as EXR channels.
    let tc = Instant::now();
    let (mut checks, masks) = run_checks_with_masks(&spec.checks, baseline, eval);
    checks.extend(ik_check(&job.clip, eval));
    let checks_time = tc.elapsed();

    let t0 = Instant::now();
    let mut scene = build_scene(&job.rig, &job.assets, eval, r, ground_height, lights, &job.environment, &masks);
    for (mesh, &is_static) in scene.meshes.iter_mut().zip(&bvh.static_meshes) {
        mesh.is_static = is_static;
    }
    let hint = UpdateHint { previous_trace_ms: bvh.previous_trace_ms, ..Default::default() };
    let bvh_update = bvh.accel.update(&scene, &hint).map_err(|e| JobError::Render { frame, message: e.to_string() })?;
    let accel = &bvh.accel;
    let camera = camera_plan.camera(&eval.world).map_err(|message| JobError::Render { frame, message })?;
    // Motion blur: the slices' poses, scenes and BVHs (the checks stay on the frame's pose).
    let slice_times = match motion.as_mut() {
        None => Default::default(),
        Some(m) => m
            .prepare(time, camera_plan, &hint, |slice_eval| {
                let mut s =
                    build_scene(&job.rig, &job.assets, slice_eval, r, ground_height, lights, &job.environment, &[]);
                for (mesh, &is_static) in s.meshes.iter_mut().zip(&bvh.static_meshes) {
                    mesh.is_static = is_static;
                }
                s
            })
            .map_err(|message| JobError::Render { frame, message })?,
    };
    let t1 = Instant::now();
    let settings =
        RenderSettings { width: r.width, height: r.height, spp: r.spp, max_depth: r.max_depth, seed: r.seed, frame };
    let frame_slice = raytracer::SceneSlice { scene: &scene, accel, camera: &camera };
    let slices = motion.as_ref().map(MotionSlices::slices).unwrap_or_default();
    let film = raytracer::render_motion(frame_slice, &slices, &settings)
        .map_err(|e| JobError::Render { frame, message: e.to_string() })?;
    let t2 = Instant::now();
    bvh.previous_trace_ms = Some(ms(t2 - t1));

    let stem = frame_stem(&spec.name, frame);
    let exr_name = format!("{stem}.exr");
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
    raytracer::write_exr(&exr_path, &film, &opts)
        .map_err(|e| JobError::Output { path: exr_path.clone(), message: e.to_string() })?;
    // The preview is the clean beauty image; the check overlay is its own image, written
    // where a check failed (or always / never, as `output.check_overlay` says).
    let failed = checks.iter().any(|c| !c.passed);
    let png = if spec.output.png {
        let preview = |name: String, overlay: bool| {
            let p = out_dir.join(&name);
            let volume_threshold = spec.checks.max_local_volume_change.unwrap_or(0.1) as f32;
            let opts = raytracer::PreviewOptions { exposure: spec.output.exposure, overlay, volume_threshold };
            raytracer::write_png_preview(&p, &film, &opts)
                .map_err(|e| JobError::Output { path: p.clone(), message: e.to_string() })
                .map(|()| name)
        };
        let overlay = match spec.output.check_overlay {
            crate::spec::OverlaySpec::Always => true,
            crate::spec::OverlaySpec::Failed => failed,
            crate::spec::OverlaySpec::Never => false,
        };
        if overlay {
            preview(format!("{stem}.checks.png"), true)?;
        }
        Some(preview(format!("{stem}.png"), false)?)
    } else {
        None
    };
    let t4 = Instant::now();
    let passed = checks.iter().all(|c| c.passed);
    Ok(FrameReport {
        frame,
        time,
        exr: exr_name,
        png,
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
    })
}

/// The BVH carried from frame to frame: the static meshes' layer is built once, the moving
/// meshes' one refitted or rebuilt (see `raytracer::bvh_update`).
struct BvhState {
    accel: SceneAccel,
    /// Per rig mesh: it never moves over the spec's frames.
    static_meshes: Vec<bool>,
    /// Render milliseconds of the previous frame, for the refit-or-rebuild choice.
    previous_trace_ms: Option<f64>,
}

/// Finds the meshes whose skinned positions are bitwise the same on every frame observed
/// (a glTF without skin or node animation is all static). Uses the spec's whole frame range,
/// so every chunk of a job agrees.
#[derive(Default)]
struct StaticMeshes {
    first: Vec<Vec<glam::Vec3>>,
    moving: Vec<bool>,
}

impl StaticMeshes {
    fn observe(&mut self, eval: &Evaluator) {
        if self.first.is_empty() {
            self.first = eval.skinned.iter().map(|s| s.positions.clone()).collect();
            self.moving = vec![false; self.first.len()];
            return;
        }
        let bits = |v: &glam::Vec3| v.to_array().map(f32::to_bits);
        for ((first, now), moving) in self.first.iter().zip(&eval.skinned).zip(&mut self.moving) {
            *moving = *moving
                || first.len() != now.positions.len()
                || first.iter().zip(&now.positions).any(|(a, b)| bits(a) != bits(b));
        }
    }

    fn flags(&self) -> Vec<bool> {
        self.moving.iter().map(|m| !m).collect()
    }
}

/// The `ik` check, when the IK clip sets `max_residual` or `max_angle_residual_deg`: fails
/// the frame when a goal ends farther from its target (or its orientation) than that.
fn ik_check(clip: &anim::Clip, eval: &Evaluator) -> Option<crate::checks::CheckResult> {
    let anim::Clip::Ik(ik) = clip else { return None };
    let s = ik.settings();
    if s.max_residual.is_none() && s.max_angle_residual.is_none() {
        return None;
    }
    let (max_d, max_a) = (s.max_residual.unwrap_or(f64::INFINITY), s.max_angle_residual.unwrap_or(f64::INFINITY));
    let mut failed = Vec::new();
    for g in &eval.ik {
        let angle = g.angle_residual_deg.unwrap_or(0.0);
        if g.residual > max_d || angle > max_a.to_degrees() {
            failed.push(format!(
                "{} ({:.3e} from its target{})",
                g.goal,
                g.residual,
                g.angle_residual_deg.map_or(String::new(), |a| format!(", {a:.2} degrees off"))
            ));
        }
    }
    let passed = failed.is_empty();
    Some(crate::checks::CheckResult {
        check: "ik".into(),
        passed,
        message: if passed {
            "every IK goal reached its target within the allowed residual".into()
        } else {
            format!("IK goals beyond the allowed residual: {}", failed.join(", "))
        },
        subjects: eval.ik.iter().map(|g| g.goal.clone()).collect(),
        values: eval.ik.iter().map(|g| g.residual).collect(),
        details: serde_json::Value::Null,
    })
}
