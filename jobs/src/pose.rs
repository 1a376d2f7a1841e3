//! `kinetrace pose`: a rig evaluated at chosen times, as JSON, for inspecting rigs and for
//! comparing against other implementations (three.js, pybvh). World-space joint positions
//! and rotations in rig order and, on request, the skinned vertices of every primitive.

use std::path::PathBuf;

use anim::skinning::Skinning;
use anim::transform::rotation_of;
use anim::{Clip, Rig};
use serde::Serialize;

use crate::error::JobError;
use crate::evaluate::Evaluator;
use crate::frames::FrameSet;
use crate::load::read_keyframe_file;

/// When to sample.
#[derive(Debug, Clone)]
pub enum PoseTimes {
    /// Explicit times in seconds.
    Times(Vec<f64>),
    /// Frame numbers at a rate (default: the BVH's own rate, else 24 fps).
    Frames { frames: FrameSet, fps: Option<f64> },
}

#[derive(Debug, Clone)]
pub struct PoseRequest {
    pub rig: PathBuf,
    /// A clip file to drive the rig instead of its own animation: a JSON keyframe clip, or a
    /// BVH file retargeted onto the rig (joints matched by name and common aliases).
    pub clip: Option<PathBuf>,
    /// The rig file's own animation, by name or index.
    pub animation: Option<String>,
    pub times: PoseTimes,
    pub vertices: bool,
    pub skinning: Skinning,
}

#[derive(Debug, Serialize)]
pub struct PoseOutput {
    pub samples: Vec<PoseSample>,
    /// Recoverable problems: renormalised weights, rig joints a retargeted BVH does not drive.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub warnings: Vec<String>,
}

#[derive(Debug, Serialize)]
pub struct PoseSample {
    pub time: f64,
    pub frame: Option<i64>,
    pub joints: Vec<JointOut>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub meshes: Option<Vec<MeshOut>>,
}

#[derive(Debug, Serialize)]
pub struct JointOut {
    pub name: String,
    pub parent: Option<String>,
    pub position: [f64; 3],
    /// World rotation as a unit quaternion `[x, y, z, w]`.
    pub rotation: [f64; 4],
}

#[derive(Debug, Serialize)]
pub struct MeshOut {
    pub node: String,
    pub primitive: usize,
    pub vertices: Vec<[f32; 3]>,
}

/// Evaluates the request.
pub fn pose(req: &PoseRequest) -> Result<PoseOutput, JobError> {
    if !req.rig.is_file() {
        return Err(JobError::input(format!("--rig: no such file: {}", req.rig.display())));
    }
    let rig = Rig::load(&req.rig)?;
    let mut warnings = rig.warnings.clone();
    let clip = match (&req.clip, &req.animation) {
        (Some(_), Some(_)) => return Err(JobError::input("give either --clip or --animation, not both")),
        (Some(path), None) => {
            if !path.is_file() {
                return Err(JobError::input(format!("--clip: no such file: {}", path.display())));
            }
            let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
            match ext.as_deref() {
                Some("json") => {
                    let desc = read_keyframe_file(path)?;
                    Clip::Keyframes(anim::clip::KeyframeClip::bind(&desc, &rig.skeleton).map_err(|e| e.in_file(path))?)
                }
                Some("bvh") => {
                    let bvh = anim::mocap::load_bvh(path, &anim::mocap::BvhOptions::default())?;
                    let options = anim::retarget::RetargetOptions::default();
                    let (clip, report) =
                        anim::retarget::RetargetedClip::new(&bvh.skeleton, &bvh.clip, &rig.skeleton, &options)
                            .map_err(|e| e.in_file(path))?;
                    warnings.extend(report.warnings());
                    Clip::Retargeted(Box::new(clip))
                }
                _ => {
                    return Err(JobError::input(format!(
                        "--clip {}: clip files are JSON keyframe clips (.json) or BVH motion (.bvh)",
                        path.display()
                    )));
                }
            }
        }
        (None, Some(a)) => {
            rig.animation(a).map_err(|e| JobError::input(format!("--animation: {}", e.message)))?.clip.clone()
        }
        (None, None) => rig.default_clip(),
    };
    let samples: Vec<(f64, Option<i64>)> = match &req.times {
        PoseTimes::Times(ts) => {
            if let Some(t) = ts.iter().find(|t| !t.is_finite()) {
                return Err(JobError::input(format!("--times: {t} is not a finite number of seconds")));
            }
            ts.iter().map(|&t| (t, None)).collect()
        }
        PoseTimes::Frames { frames, fps } => {
            let fps = match (fps, &clip) {
                (Some(f), _) => *f,
                (None, Clip::Mocap(m)) => 1.0 / m.frame_time(),
                (None, Clip::Retargeted(r)) => 1.0 / r.frame_time(),
                (None, _) => 24.0,
            };
            if !(fps.is_finite() && fps > 0.0) {
                return Err(JobError::input(format!("--fps must be > 0, got {fps}")));
            }
            frames.frames().iter().map(|&f| (f as f64 / fps, Some(f))).collect()
        }
    };
    let mut eval = Evaluator::new(&rig, &clip, req.skinning);
    let mut out = Vec::with_capacity(samples.len());
    for (time, frame) in samples {
        eval.evaluate(time, req.vertices);
        // A BVH frame asked for by number is its motion line exactly, not an interpolation.
        if let (Some(f @ 0..), PoseTimes::Frames { fps: None, .. }) = (frame, &req.times) {
            let exact = match &clip {
                Clip::Mocap(m) => {
                    m.sample_frame(f as usize, &mut eval.pose);
                    true
                }
                Clip::Retargeted(r) => {
                    eval.pose.reset(&rig.skeleton);
                    r.sample_frame(&rig.skeleton, f as usize, &mut eval.pose);
                    true
                }
                _ => false,
            };
            if exact {
                anim::forward_kinematics(&rig.skeleton, &eval.pose.local, glam::DAffine3::IDENTITY, &mut eval.world);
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
        let meshes = req.vertices.then(|| {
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
    Ok(PoseOutput { samples: out, warnings })
}
