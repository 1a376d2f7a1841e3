//! `kinetrace pose`: a rig evaluated at chosen times, as JSON, for inspecting rigs and for
//! comparing against other implementations (three.js, pybvh). World-space joint positions
//! and rotations in rig order and, on request, the skinned vertices of every primitive.
//!
//! Two forms: a rig with an optional clip file ([`PoseRequest`]), or a whole job
//! ([`PoseJobRequest`]), whose clip is evaluated whatever its kind (keyframes, embedded, BVH
//! retargeted with its `joint_map`, IK, IK layered on another clip) with the job's fps and
//! skinning. Both turn what they are given into a [`ClipSpec`] and bind it through
//! [`crate::load::bind_job_clip`], the path `render` uses; there is no other.
//!
//! Errors about the request name its fields (`rig`, `clip`, `animation`, `times`, `fps`); the
//! CLI words them as its flags.

use std::path::PathBuf;

use anim::Clip;
use anim::skinning::Skinning;
use anim::transform::rotation_of;
use serde::Serialize;

use crate::error::{ErrorKind, FieldPath, JobError, Problem};
use crate::evaluate::Evaluator;
use crate::frames::FrameSet;
use crate::load::{bind_job_clip, clip_file_spec, load_job, own_clip_spec};
use crate::spec::{AnimationRef, ClipSpec, EmbeddedClipSpec};

/// When to sample.
#[derive(Debug, Clone)]
pub enum PoseTimes {
    /// Explicit times in seconds.
    Times(Vec<f64>),
    /// Frame numbers at a rate (default: the BVH's own rate, else 24 fps).
    Frames {
        /// The frame numbers; frame `f` is sampled at `f / fps` seconds.
        frames: FrameSet,
        /// Frames per second; `None` for the default above.
        fps: Option<f64>,
    },
}

/// `kinetrace pose --job`: the job's rig and clip, at the job's frames unless `times` says
/// otherwise (`Frames` at the job's fps; a `fps` given there is an error).
#[derive(Debug, Clone)]
pub struct PoseJobRequest {
    /// The job file.
    pub job: PathBuf,
    /// `None`: the job's own frames.
    pub times: Option<PoseTimes>,
    /// Also output the skinned vertices of every mesh primitive.
    pub vertices: bool,
}

/// `kinetrace pose --rig`: a rig file, driven by its own animation or a clip file.
#[derive(Debug, Clone)]
pub struct PoseRequest {
    /// The rig file (`.gltf`, `.glb`, `.bvh` or `.json`).
    pub rig: PathBuf,
    /// A clip file to drive the rig instead of its own animation: a JSON keyframe clip, or a
    /// BVH file retargeted onto the rig (joints matched by name and common aliases).
    pub clip: Option<PathBuf>,
    /// The rig file's own animation, by name or index.
    pub animation: Option<String>,
    /// When to sample.
    pub times: PoseTimes,
    /// Also output the skinned vertices of every mesh primitive.
    pub vertices: bool,
    /// Skinning method for the vertices.
    pub skinning: Skinning,
}

/// What `kinetrace pose` prints.
#[derive(Debug, Serialize)]
pub struct PoseOutput {
    /// One pose per requested time, in the order asked.
    pub samples: Vec<PoseSample>,
    /// Recoverable problems: renormalised weights, rig joints a retargeted BVH does not drive.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub warnings: Vec<String>,
}

/// The rig at one time.
#[derive(Debug, Serialize)]
pub struct PoseSample {
    /// Clip time, seconds.
    pub time: f64,
    /// The frame number, when the times were given as frames; `None` for explicit times.
    pub frame: Option<i64>,
    /// Every joint, in rig order.
    pub joints: Vec<JointOut>,
    /// Skinned vertices per primitive, when asked for (`vertices`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub meshes: Option<Vec<MeshOut>>,
}

/// One joint's world transform.
#[derive(Debug, Serialize)]
pub struct JointOut {
    /// The joint's name in the rig.
    pub name: String,
    /// The parent joint's name; `None` for a root.
    pub parent: Option<String>,
    /// World position, rig units.
    pub position: [f64; 3],
    /// World rotation as a unit quaternion `[x, y, z, w]`.
    pub rotation: [f64; 4],
}

/// The skinned vertices of one mesh primitive.
#[derive(Debug, Serialize)]
pub struct MeshOut {
    /// The mesh's name (glTF node or JSON body name).
    pub node: String,
    /// Index of the primitive within the glTF mesh (0 for other rigs).
    pub primitive: usize,
    /// World-space positions, rig units, in the primitive's vertex order.
    pub vertices: Vec<[f32; 3]>,
}

/// Evaluates the request.
pub fn pose(req: &PoseRequest) -> Result<PoseOutput, JobError> {
    if !req.rig.is_file() {
        return Err(Problem::not_found("rig", format!("no such file: {}", req.rig.display())).into());
    }
    let mut rig = anim::load_rig(&req.rig)?;
    let spec = match (&req.clip, &req.animation) {
        (Some(_), Some(_)) => {
            return Err(JobError::field("animation", "give either a clip file or an animation of the rig, not both"));
        }
        (Some(path), None) => clip_file_spec(path)?,
        (None, Some(a)) => ClipSpec::Embedded(EmbeddedClipSpec { animation: Some(AnimationRef::Name(a.clone())) }),
        (None, None) => own_clip_spec(&rig),
    };
    let fps_given = match &req.times {
        PoseTimes::Frames { fps, .. } => *fps,
        PoseTimes::Times(_) => None,
    };
    let ik_rate = fps_given.unwrap_or(24.0);
    let clip = bind_job_clip(&spec, &mut rig, std::path::Path::new("."), ik_rate).map_err(request_field)?;
    let warnings = rig.warnings.clone();
    let samples: Vec<(f64, Option<i64>)> = match &req.times {
        PoseTimes::Times(ts) => times_of(ts)?,
        PoseTimes::Frames { frames, fps } => {
            let fps = match (fps, &clip) {
                (Some(f), _) => *f,
                (None, Clip::Mocap(m)) => 1.0 / m.frame_time(),
                (None, Clip::Retargeted(r)) => 1.0 / r.frame_time(),
                (None, _) => 24.0,
            };
            if !(fps.is_finite() && fps > 0.0) {
                return Err(JobError::field("fps", format!("must be > 0, got {fps}")));
            }
            frames.frames().iter().map(|&f| (f as f64 / fps, Some(f))).collect()
        }
    };
    // A BVH frame asked for by number is its motion line exactly, not an interpolation.
    let exact =
        matches!((&req.times, &clip), (PoseTimes::Frames { fps: None, .. }, Clip::Mocap(_) | Clip::Retargeted(_)));
    let mut eval = Evaluator::new(&rig, &clip, req.skinning);
    let out = evaluate_samples(&mut eval, &samples, req.vertices, exact);
    Ok(PoseOutput { samples: out, warnings })
}

/// Evaluates a job's clip (see [`PoseJobRequest`]).
pub fn pose_job(req: &PoseJobRequest) -> Result<PoseOutput, JobError> {
    let job = load_job(&req.job)?;
    let fps = job.spec.fps;
    let samples: Vec<(f64, Option<i64>)> = match &req.times {
        None => job.frames.frames().iter().map(|&f| (f as f64 / fps, Some(f))).collect(),
        Some(PoseTimes::Times(ts)) => times_of(ts)?,
        Some(PoseTimes::Frames { fps: Some(_), .. }) => {
            return Err(Problem::field("fps", "cannot be combined with a job: frames are at the job's fps")
                .kind(ErrorKind::Mismatch)
                .into());
        }
        Some(PoseTimes::Frames { frames, fps: None }) => {
            frames.frames().iter().map(|&f| (f as f64 / fps, Some(f))).collect()
        }
    };
    let skinning = Skinning::from(job.spec.skinning);
    let mut eval = Evaluator::new(&job.rig, &job.clip, skinning);
    eval.mesh_skinning = crate::pipeline::mesh_skinning(&job)?;
    let out = evaluate_samples(&mut eval, &samples, req.vertices, false);
    Ok(PoseOutput { samples: out, warnings: job.rig.warnings.clone() })
}

/// A clip-binding problem named by the request's field: the job field `clip.animation` is
/// the request's `animation`; `clip...` is the request's `clip` (problems inside a clip file
/// name that file and stay as they are).
fn request_field(mut e: Problem) -> Problem {
    let animation = FieldPath::root().key("clip").key("animation");
    if e.field.starts_with(&animation) {
        e.field = e.field.replace_prefix(2, &FieldPath::root().key("animation"));
    }
    e
}

/// Forward kinematics and skinning of the pose already in `eval.pose` (what
/// [`Evaluator::evaluate`] does after sampling).
fn pose_and_skin(eval: &mut Evaluator, vertices: bool) {
    let rig = eval.rig;
    anim::forward_kinematics(&rig.skeleton, &eval.pose.local, glam::DAffine3::IDENTITY, &mut eval.world);
    if vertices {
        for (i, mesh) in rig.meshes.iter().enumerate() {
            let weights =
                eval.pose.morph_weights.get(i).filter(|w| !w.is_empty()).unwrap_or(&mesh.default_morph_weights);
            let method = eval.mesh_skinning.get(i).copied().flatten().unwrap_or(eval.skinning);
            anim::skinning::skin(mesh, &eval.world, method, weights, &mut eval.skinned[i]);
        }
    }
}

fn times_of(ts: &[f64]) -> Result<Vec<(f64, Option<i64>)>, JobError> {
    if let Some(t) = ts.iter().find(|t| !t.is_finite()) {
        return Err(JobError::field("times", format!("{t} is not a finite number of seconds")));
    }
    Ok(ts.iter().map(|&t| (t, None)).collect())
}

/// Poses (and skins) the rig at every sample. With `exact`, a sample with a frame number `f`
/// is the mocap clip's frame `f` itself, and the vertices are skinned from that pose.
fn evaluate_samples(
    eval: &mut Evaluator,
    samples: &[(f64, Option<i64>)],
    vertices: bool,
    exact: bool,
) -> Vec<PoseSample> {
    let (rig, clip) = (eval.rig, eval.clip);
    let mut out = Vec::with_capacity(samples.len());
    for &(time, frame) in samples {
        match (frame, clip) {
            (Some(f @ 0..), Clip::Mocap(m)) if exact => {
                eval.pose.reset(&rig.skeleton);
                m.sample_frame(f as usize, &mut eval.pose);
                pose_and_skin(eval, vertices);
            }
            (Some(f @ 0..), Clip::Retargeted(r)) if exact => {
                eval.pose.reset(&rig.skeleton);
                r.sample_frame(&rig.skeleton, f as usize, &mut eval.pose);
                pose_and_skin(eval, vertices);
            }
            _ => {
                eval.evaluate(time, vertices);
            }
        }
        let joints = rig
            .skeleton
            .joints()
            .iter()
            .zip(&eval.world)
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
                .zip(&eval.skinned)
                .map(|(m, s)| MeshOut {
                    node: m.name.clone(),
                    primitive: m.primitive,
                    vertices: s.positions.iter().map(|p| p.to_array()).collect(),
                })
                .collect()
        });
        out.push(PoseSample { time, frame, joints, meshes });
    }
    out
}
