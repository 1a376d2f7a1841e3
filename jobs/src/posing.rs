//! A rig with its clip bound exactly as `render` binds it, posed (and skinned) at any time:
//! what `kinetrace pose` prints and what the peer comparisons (three.js, pybvh) read.
//!
//! Two ways in: a loaded job ([`Posing::of_job`]: its clip whatever the kind, its fps and
//! skinning, per-mesh methods included) or a rig file with its own animation, one of its
//! animations by name, or a clip file ([`Posing::of_rig`]). Both bind through
//! [`crate::load::bind_job_clip`], the path `render` uses; there is no other. The command
//! around it (which times, the JSON it prints) is the binary's.
//!
//! Errors about the request name its fields (`rig`, `clip`, `animation`, `fps`), which the
//! CLI words as its flags.

use std::path::{Path, PathBuf};

use anim::skinning::{SkinnedVertices, Skinning};
use anim::{Clip, Rig};
use glam::{DAffine3, Vec3};

use crate::error::{FieldPath, JobError, Problem};
use crate::evaluate::Evaluator;
use crate::load::{LoadedJob, bind_job_clip, clip_file_spec, own_clip_spec};
use crate::spec::{AnimationRef, ClipSpec, EmbeddedClipSpec};

/// What drives a rig given by file ([`Posing::of_rig`]).
#[derive(Debug, Clone, PartialEq)]
pub enum PoseClip {
    /// The rig file's own animation (the first), or its rest pose when it has none.
    Own,
    /// One of the rig file's animations, by name or index.
    Animation(String),
    /// A clip file: a JSON keyframe clip, or motion (BVH, FBX, USD) retargeted onto the rig.
    File(PathBuf),
}

/// Where in the clip to pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PoseAt {
    /// A clip time in seconds (interpolated between keys or motion frames).
    Time(f64),
    /// A motion-capture clip's frame itself, its motion line exactly, not an interpolation;
    /// for other clips, or a negative frame, the time `frame / fps`.
    MotionFrame {
        /// The frame number.
        frame: i64,
        /// The rate that turns it into a time where it is not a motion frame.
        fps: f64,
    },
}

/// A posed rig: world transforms of every joint, and the skinned vertices when asked for.
#[derive(Debug, Clone)]
pub struct Posed {
    /// One world transform per joint, in rig order.
    pub world: Vec<DAffine3>,
    /// One entry per mesh primitive of the rig, in rig order: world-space positions in the
    /// primitive's vertex order; empty when the vertices were not asked for.
    pub vertices: Vec<Vec<Vec3>>,
}

/// A rig with its clip bound, ready to pose (see the module docs).
#[derive(Debug, Clone)]
pub struct Posing {
    rig: Rig,
    clip: Clip,
    skinning: Skinning,
    mesh_skinning: Vec<Option<Skinning>>,
}

impl Posing {
    /// The job's rig and clip, skinned as the job says (the job is taken apart, not copied).
    pub fn of_job(job: LoadedJob) -> Result<Posing, JobError> {
        let mesh_skinning = crate::pipeline::mesh_skinning(&job)?;
        Ok(Posing { skinning: Skinning::from(job.spec.skinning), mesh_skinning, rig: job.rig, clip: job.clip })
    }

    /// A rig file driven by `clip`, skinned with `skinning`; `ik_rate` is the rate an IK
    /// clip's warm starts are put on (a job's fps).
    pub fn of_rig(rig: &Path, clip: &PoseClip, skinning: Skinning, ik_rate: f64) -> Result<Posing, JobError> {
        if !rig.is_file() {
            return Err(Problem::not_found("rig", format!("no such file: {}", rig.display())).into());
        }
        let mut loaded = anim::load_rig(rig)?;
        let spec = match clip {
            PoseClip::File(path) => clip_file_spec(path)?,
            PoseClip::Animation(a) => {
                ClipSpec::Embedded(EmbeddedClipSpec { animation: Some(AnimationRef::Name(a.clone())) })
            }
            PoseClip::Own => own_clip_spec(&loaded),
        };
        let bound = bind_job_clip(&spec, &mut loaded, Path::new("."), ik_rate).map_err(request_field)?;
        Ok(Posing { rig: loaded, clip: bound, skinning, mesh_skinning: Vec::new() })
    }

    /// The rig.
    pub fn rig(&self) -> &Rig {
        &self.rig
    }

    /// The bound clip.
    pub fn clip(&self) -> &Clip {
        &self.clip
    }

    /// What the loader and the binding noticed (renormalised weights, rig joints a
    /// retargeted clip does not drive).
    pub fn warnings(&self) -> &[String] {
        &self.rig.warnings
    }

    /// The clip's own frame rate, for motion capture (a BVH's, or a retargeted clip's).
    pub fn motion_fps(&self) -> Option<f64> {
        match &self.clip {
            Clip::Mocap(m) => Some(1.0 / m.frame_time()),
            Clip::Retargeted(r) => Some(1.0 / r.frame_time()),
            _ => None,
        }
    }

    /// Poses (and with `vertices`, skins) the rig at `at`.
    pub fn pose(&self, at: PoseAt, vertices: bool) -> Posed {
        let mut eval = Evaluator::new(&self.rig, &self.clip, self.skinning);
        eval.mesh_skinning = self.mesh_skinning.clone();
        match (at, &self.clip) {
            (PoseAt::MotionFrame { frame: f @ 0.., .. }, Clip::Mocap(m)) => {
                eval.pose.reset(&self.rig.skeleton);
                m.sample_frame(f as usize, &mut eval.pose);
                pose_and_skin(&mut eval, vertices);
            }
            (PoseAt::MotionFrame { frame: f @ 0.., .. }, Clip::Retargeted(r)) => {
                eval.pose.reset(&self.rig.skeleton);
                r.sample_frame(&self.rig.skeleton, f as usize, &mut eval.pose);
                pose_and_skin(&mut eval, vertices);
            }
            (PoseAt::MotionFrame { frame, fps }, _) => {
                eval.evaluate(frame as f64 / fps, vertices);
            }
            (PoseAt::Time(t), _) => {
                eval.evaluate(t, vertices);
            }
        }
        let vertices = if vertices {
            eval.skinned.iter().map(|s: &SkinnedVertices| s.positions.clone()).collect()
        } else {
            Vec::new()
        };
        Posed { world: eval.world, vertices }
    }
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
    anim::forward_kinematics(&rig.skeleton, &eval.pose.local, DAffine3::IDENTITY, &mut eval.world);
    if vertices {
        for (i, mesh) in rig.meshes.iter().enumerate() {
            let weights =
                eval.pose.morph_weights.get(i).filter(|w| !w.is_empty()).unwrap_or(&mesh.default_morph_weights);
            let method = eval.mesh_skinning.get(i).copied().flatten().unwrap_or(eval.skinning);
            anim::skinning::skin(mesh, &eval.world, method, weights, &mut eval.skinned[i]);
        }
    }
}
