//! Evaluating a rig at one time: sample the clip, run forward kinematics, skin every mesh.
//! The render pipeline and `kinetrace pose` both go through here, so they cannot disagree.

use std::time::{Duration, Instant};

use anim::skinning::{SkinnedVertices, Skinning, skin};
use anim::{Clip, Pose, Rig, forward_kinematics};
use glam::{DAffine3, Vec3};

/// Reusable buffers for evaluating one rig frame after frame.
pub struct Evaluator<'a> {
    /// The rig evaluated.
    pub rig: &'a Rig,
    /// The clip that drives it.
    pub clip: &'a Clip,
    /// Skinning method of every mesh without an override.
    pub skinning: Skinning,
    /// Per-mesh overrides of `skinning`, indexed like `rig.meshes` (empty: none).
    pub mesh_skinning: Vec<Option<Skinning>>,
    /// The local joint values of the last evaluation.
    pub pose: Pose,
    /// World transform per joint of the last evaluation, in rig order.
    pub world: Vec<DAffine3>,
    /// Skinned vertices per mesh of the last evaluation, indexed like `rig.meshes`.
    pub skinned: Vec<SkinnedVertices>,
    /// Per IK goal, how close the last evaluation came (empty unless the clip is an IK clip).
    pub ik: Vec<anim::ik::GoalResult>,
}

/// Time spent in each stage of one evaluation.
#[derive(Debug, Clone, Copy, Default)]
pub struct EvalTimings {
    /// Sampling the clip (and solving IK).
    pub sample: Duration,
    /// Forward kinematics.
    pub fk: Duration,
    /// Skinning the meshes.
    pub skin: Duration,
}

impl<'a> Evaluator<'a> {
    /// Buffers sized for `rig`, every mesh skinned with `skinning`.
    pub fn new(rig: &'a Rig, clip: &'a Clip, skinning: Skinning) -> Self {
        Evaluator {
            rig,
            clip,
            skinning,
            mesh_skinning: Vec::new(),
            pose: Pose::rest(&rig.skeleton),
            world: Vec::with_capacity(rig.skeleton.len()),
            skinned: vec![SkinnedVertices::default(); rig.meshes.len()],
            ik: Vec::new(),
        }
    }

    /// Poses the rig at `time` seconds; `with_skin` also skins the meshes.
    pub fn evaluate(&mut self, time: f64, with_skin: bool) -> EvalTimings {
        let t0 = Instant::now();
        match self.clip {
            // IK is solved while sampling (after the base clip, before FK): keep its report.
            Clip::Ik(ik) => {
                self.pose.reset(&self.rig.skeleton);
                self.ik = ik.sample(&self.rig.skeleton, time, &mut self.pose);
            }
            clip => clip.sample(&self.rig.skeleton, time, &mut self.pose),
        }
        let t1 = Instant::now();
        forward_kinematics(&self.rig.skeleton, &self.pose.local, DAffine3::IDENTITY, &mut self.world);
        let t2 = Instant::now();
        if with_skin {
            for (i, mesh) in self.rig.meshes.iter().enumerate() {
                let weights =
                    self.pose.morph_weights.get(i).filter(|w| !w.is_empty()).unwrap_or(&mesh.default_morph_weights);
                let method = self.mesh_skinning.get(i).copied().flatten().unwrap_or(self.skinning);
                skin(mesh, &self.world, method, weights, &mut self.skinned[i]);
            }
        }
        let t3 = Instant::now();
        EvalTimings { sample: t1 - t0, fk: t2 - t1, skin: t3 - t2 }
    }

    /// Axis-aligned bounds of the skinned vertices (or of the joints when there is no mesh).
    pub fn bounds(&self) -> Option<(Vec3, Vec3)> {
        let mut lo = Vec3::splat(f32::INFINITY);
        let mut hi = Vec3::splat(f32::NEG_INFINITY);
        let mut any = false;
        for p in self.skinned.iter().flat_map(|s| &s.positions) {
            if p.is_finite() {
                lo = lo.min(*p);
                hi = hi.max(*p);
                any = true;
            }
        }
        if !any {
            for m in &self.world {
                let p = m.translation.as_vec3();
                lo = lo.min(p);
                hi = hi.max(p);
                any = true;
            }
        }
        any.then_some((lo, hi))
    }
}
