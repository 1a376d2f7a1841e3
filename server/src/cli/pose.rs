//! `kinetrace pose`: joint transforms (and skinned vertices) as JSON on stdout, for inspecting
//! rigs and comparing against other implementations (three.js, pybvh). The rig and its clip
//! are bound and posed by the core ([`jobs::Posing`], the binding `render` uses); this file
//! is the command: which times, and the JSON it prints.
//!
//! Two forms: `--rig` with an optional `--clip` or `--animation` at `--times` or `--frames`
//! (frames at `--fps`, default the motion capture's own rate, else 24), or `--job`, whose
//! clip is evaluated whatever its kind at the job's frames and fps unless `--times` or
//! `--frames` say otherwise.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use jobs::anim::skinning::Skinning;
use jobs::anim::transform::rotation_of;
use jobs::{ErrorKind, FrameSet, JobError, PoseAt, PoseClip, Posing, Problem};
use serde::Serialize;

use super::args::{PoseArgs, SkinningArg};

/// Runs `kinetrace pose`.
pub(crate) fn run(args: PoseArgs) -> Result<ExitCode> {
    let PoseArgs { job, rig, clip, animation, times, frames, fps, vertices, skinning } = args;
    let times = match (times, frames) {
        (Some(t), _) => Some(PoseTimes::Times(t)),
        (None, Some(f)) => Some(PoseTimes::Frames {
            frames: FrameSet::parse(&f).map_err(|e| JobError::input(format!("--frames: {e}")))?,
            fps,
        }),
        (None, None) => None,
    };
    let out = match (job, rig) {
        (Some(job), _) => pose_job(&job, times, vertices)?,
        (None, Some(rig)) => {
            let times = times.ok_or_else(|| JobError::input("give --times or --frames"))?;
            let skinning = jobs::spec::SkinningSpec::from(skinning.unwrap_or(SkinningArg::Lbs)).into();
            pose_rig(&RigRequest { rig, clip, animation, times, vertices, skinning })?
        }
        (None, None) => return Err(JobError::input("give --job or --rig").into()),
    };
    // A reader that stops early (`kinetrace pose ... | head`) is not an error.
    let write = || -> std::io::Result<()> {
        let mut stdout = std::io::stdout().lock();
        serde_json::to_writer(&mut stdout, &out)?;
        writeln!(stdout)?;
        stdout.flush()
    };
    match write() {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(ExitCode::SUCCESS),
        r => r.map(|_| ExitCode::SUCCESS).map_err(Into::into),
    }
}

/// When to sample.
#[derive(Debug, Clone)]
enum PoseTimes {
    /// Explicit times in seconds.
    Times(Vec<f64>),
    /// Frame numbers at a rate (default: the motion capture's own rate, else 24 fps).
    Frames {
        /// The frame numbers; frame `f` is sampled at `f / fps` seconds.
        frames: FrameSet,
        /// Frames per second; `None` for the default above.
        fps: Option<f64>,
    },
}

/// `kinetrace pose --rig`: a rig file, driven by its own animation or a clip file.
struct RigRequest {
    rig: PathBuf,
    clip: Option<PathBuf>,
    animation: Option<String>,
    times: PoseTimes,
    vertices: bool,
    skinning: Skinning,
}

/// What `kinetrace pose` prints.
#[derive(Debug, Serialize)]
struct PoseOutput {
    /// One pose per requested time, in the order asked.
    samples: Vec<PoseSample>,
    /// Recoverable problems: renormalised weights, rig joints a retargeted clip does not drive.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    warnings: Vec<String>,
}

/// The rig at one time.
#[derive(Debug, Serialize)]
struct PoseSample {
    /// Clip time, seconds.
    time: f64,
    /// The frame number, when the times were given as frames; `None` for explicit times.
    frame: Option<i64>,
    /// Every joint, in rig order.
    joints: Vec<JointOut>,
    /// Skinned vertices per primitive, when asked for.
    #[serde(skip_serializing_if = "Option::is_none")]
    meshes: Option<Vec<MeshOut>>,
}

/// One joint's world transform.
#[derive(Debug, Serialize)]
struct JointOut {
    /// The joint's name in the rig.
    name: String,
    /// The parent joint's name; `None` for a root.
    parent: Option<String>,
    /// World position, rig units.
    position: [f64; 3],
    /// World rotation as a unit quaternion `[x, y, z, w]`.
    rotation: [f64; 4],
}

/// The skinned vertices of one mesh primitive.
#[derive(Debug, Serialize)]
struct MeshOut {
    /// The mesh's name (glTF node or JSON body name).
    node: String,
    /// Index of the primitive within the glTF mesh (0 for other rigs).
    primitive: usize,
    /// World-space positions, rig units, in the primitive's vertex order.
    vertices: Vec<[f32; 3]>,
}

/// `--rig`: the rig driven by its own animation, one named, or a clip file.
fn pose_rig(req: &RigRequest) -> Result<PoseOutput, JobError> {
    let clip = match (&req.clip, &req.animation) {
        (Some(_), Some(_)) => {
            return Err(JobError::field("animation", "give either a clip file or an animation of the rig, not both"));
        }
        (Some(path), None) => PoseClip::File(path.clone()),
        (None, Some(a)) => PoseClip::Animation(a.clone()),
        (None, None) => PoseClip::Own,
    };
    let fps_given = match &req.times {
        PoseTimes::Frames { fps, .. } => *fps,
        PoseTimes::Times(_) => None,
    };
    let posing = Posing::of_rig(&req.rig, &clip, req.skinning, fps_given.unwrap_or(24.0))?;
    let samples: Vec<(PoseAt, Option<i64>)> = match &req.times {
        PoseTimes::Times(ts) => times_of(ts)?,
        PoseTimes::Frames { frames, fps } => {
            // A motion-capture frame asked for by number is its motion line exactly.
            let (fps, exact) = match (fps, posing.motion_fps()) {
                (Some(f), _) => (*f, false),
                (None, Some(own)) => (own, true),
                (None, None) => (24.0, false),
            };
            if !(fps.is_finite() && fps > 0.0) {
                return Err(JobError::field("fps", format!("must be > 0, got {fps}")));
            }
            let at = |f: i64| if exact { PoseAt::MotionFrame { frame: f, fps } } else { PoseAt::Time(f as f64 / fps) };
            frames.frames().iter().map(|&f| (at(f), Some(f))).collect()
        }
    };
    Ok(evaluate(&posing, &samples, req.vertices))
}

/// `--job`: the job's clip at the job's frames and fps, or at the times asked.
fn pose_job(job: &std::path::Path, times: Option<PoseTimes>, vertices: bool) -> Result<PoseOutput, JobError> {
    let job = jobs::load_job(job)?;
    let fps = job.spec().fps;
    let at_frames =
        |frames: &FrameSet| frames.frames().iter().map(|&f| (PoseAt::Time(f as f64 / fps), Some(f))).collect();
    let samples: Vec<(PoseAt, Option<i64>)> = match &times {
        None => at_frames(job.frames()),
        Some(PoseTimes::Times(ts)) => times_of(ts)?,
        Some(PoseTimes::Frames { fps: Some(_), .. }) => {
            return Err(Problem::field("fps", "cannot be combined with a job: frames are at the job's fps")
                .kind(ErrorKind::Mismatch)
                .into());
        }
        Some(PoseTimes::Frames { frames, fps: None }) => at_frames(frames),
    };
    Ok(evaluate(&Posing::of_job(job)?, &samples, vertices))
}

fn times_of(ts: &[f64]) -> Result<Vec<(PoseAt, Option<i64>)>, JobError> {
    if let Some(t) = ts.iter().find(|t| !t.is_finite()) {
        return Err(JobError::field("times", format!("{t} is not a finite number of seconds")));
    }
    Ok(ts.iter().map(|&t| (PoseAt::Time(t), None)).collect())
}

/// Poses (and skins) the rig at every sample, in the JSON shape `pose` prints.
fn evaluate(posing: &Posing, samples: &[(PoseAt, Option<i64>)], vertices: bool) -> PoseOutput {
    let rig = posing.rig();
    let samples = samples
        .iter()
        .map(|&(at, frame)| {
            let posed = posing.pose(at, vertices);
            let time = match at {
                PoseAt::Time(t) => t,
                PoseAt::MotionFrame { frame, fps } => frame as f64 / fps,
            };
            let joints = rig
                .skeleton
                .joints()
                .iter()
                .zip(&posed.world)
                .map(|(j, m)| JointOut {
                    name: j.name.clone(),
                    parent: j.parent.map(|p| rig.skeleton.joint(p).name.clone()),
                    position: m.translation.to_array(),
                    rotation: rotation_of(m).to_array(),
                })
                .collect();
            let meshes = vertices.then(|| {
                rig.meshes
                    .iter()
                    .zip(&posed.vertices)
                    .map(|(m, v)| MeshOut {
                        node: m.name.clone(),
                        primitive: m.primitive,
                        vertices: v.iter().map(|p| p.to_array()).collect(),
                    })
                    .collect()
            });
            PoseSample { time, frame, joints, meshes }
        })
        .collect();
    PoseOutput { samples, warnings: posing.warnings().to_vec() }
}
