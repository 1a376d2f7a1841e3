//! Retargeting motion capture onto another skeleton: a BVH clip drives a glTF, BVH or JSON
//! rig that stands in another rest pose, with other joint frames, names and proportions.
//!
//! # Matching joints (`joint_map`: clip joint -> rig joint)
//! * An explicit `joint_map` pairs **clip (BVH) joint names with rig joint names**, in that
//!   direction, and is used as given.
//! * Without one, both skeletons are labelled **by structure** ([`body`]): hips, spine, chest,
//!   neck and head, two arms branching at the chest, two legs at the hips. Names only decide
//!   left from right and break ties, so `LeftShoulder` (a collarbone in one CMU naming scheme,
//!   the upper arm in the other) maps by what it is. Spine and neck chains with different joint
//!   counts are matched by normalised arc length (the source rotations bracketing each rig
//!   joint are slerped, Unreal's "Interpolated" chain mode). Joints structure does not label
//!   (fingers, helpers) pair by identical names.
//! * When either skeleton is not a humanoid (no hips/chest/limbs), joints pair by name and
//!   common aliases ([`body_part`]), as before; the report says why.
//!
//! Rig joints left undriven keep their rest local pose; [`RetargetReport`] lists them (joints
//! only: not mesh, camera or wrapper nodes) with the clip joints that drive nothing.
//!
//! # Rotations: world-space deltas applied to the rest pose *aligned* with the source's
//! With `R_s` the clip joint's rest world rotation, `Q_s(t)` its world rotation at `t`
//! (`Delta_s(t) = Q_s(t) R_s^-1`, its motion relative to rest, in world space), `R_r` the rig
//! joint's rest world rotation, `q_M` the rotation taking the source's character frame (left,
//! up, forward) to the rig's, and `C_r` the rest-pose alignment, the rig joint's world
//! rotation is
//!
//! ```text
//! W_r(t) = q_M * Delta_s(t) * q_M^-1 * C_r * R_r
//! ```
//!
//! and its local rotation `W_parent(r)(t)^-1 * W_r(t)`. `C_r` puts the rig **in the source's
//! reference pose** before the motion is applied: for the limb bones (collarbone, upper arm,
//! forearm, thigh, shin) it is the shortest-arc rotation taking the rig bone's rest direction
//! onto the source bone's (`q_M` applied), so an arms-down rig driven by a T-pose clip raises
//! its arms to the T first and then every limb points where the clip's does, in every frame.
//! Hands inherit the forearm's alignment; hips, spine, chest, neck, head, feet and toes keep
//! `C = I` (both rests stand upright and flat-footed; aligning those would make the pose lean).
//! This is the bone-direction alignment of Godot's rest fixer and Unreal's auto-align, the
//! shared-pose formula of upf-gti/retargeting-threejs, and reduces to the plain world-delta
//! method (three.js `SkeletonUtils.retarget`) when the rests agree. Without alignment the rest
//! difference survives as a constant offset (an A-pose rig keeps its arms 45 degrees off).
//! With an explicit map the same alignment applies to the limb bones the rig's structure (or
//! the rig joints' names) identify, with bone directions taken to the next mapped joint.
//!
//! # Plausibility
//! Each mapped limb bone's length relative to its skeleton's leg length is compared between
//! the two skeletons: a ratio beyond 2.5x is a warning, beyond 4x the mapping is refused (an arm
//! mapped onto a collarbone, a leg onto a tail).
//!
//! # Root motion
//! The rig joint mapped to the clip's hips (with an explicit map: to the shallowest mapped clip
//! joint) is placed at `k * M * p_s(t)` in world space, where `p_s(t)` is the clip root's world
//! position, `M` the frame rotation and `k` the ratio of leg lengths, rig over clip (thigh plus
//! shin averaged over both legs; the ratio of root heights above the lowest joint when no leg
//! is found). A clip walking on the floor y = 0 with its hips at leg height keeps the rig's
//! feet on its floor (retargeting note §3.3: within 1 cm, where the own-rest hips height ratio
//! floats the character 7 cm). The clip's own unit scale and up axis are
//! [`crate::mocap::BvhOptions`] settings applied when the BVH is read.
//!
//! Rotation chains ignore scale, exact for rigs without non-uniform joint scale.

pub mod body;
pub mod names;

mod bind;

use std::collections::BTreeMap;

#[cfg(test)]
use glam::DVec3;
use glam::{DAffine3, DMat3, DQuat};

pub use body::{Body, Limb, Segment, label};
pub use names::{Side, body_part, name_side};

use crate::error::{Error, Result};
use crate::mocap::MocapClip;
use crate::pose::Pose;
use crate::skeleton::Skeleton;
use crate::track::Animatable;

/// How clip joints are matched to rig joints.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RetargetOptions {
    /// Clip (BVH) joint name -> rig joint name. When given, only these pairs are used.
    pub joint_map: Option<BTreeMap<String, String>>,
    /// Which rig nodes are joints (for a glTF rig: the joints of its skins), by rig index;
    /// other nodes (meshes, cameras, wrapper nodes) are walked through by the labelling and
    /// left out of the "not driven" list. `None`: every node is a joint.
    pub rig_joints: Option<Vec<bool>>,
}

/// What the retargeting matched and what it left out, for the job report.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RetargetReport {
    /// How joints were matched: `structure`, `joint_map` or `names`.
    pub method: String,
    /// (clip joint, rig joint) pairs, in rig order.
    pub mapped: Vec<(String, String)>,
    /// Rig joints that no clip joint drives (they keep their rest pose).
    pub unmapped_rig: Vec<String>,
    /// Clip joints that drive nothing.
    pub unmapped_clip: Vec<String>,
    /// Root translation scale `k` (rig leg length over clip leg length).
    pub root_scale: f64,
    /// Everything else worth a warning: implausible proportions, side names that disagree
    /// with the structure, why structural matching was not possible.
    pub notes: Vec<String>,
}

impl RetargetReport {
    /// One line per fact worth a warning in a job report.
    pub fn warnings(&self) -> Vec<String> {
        let mut w: Vec<String> = self.notes.iter().map(|n| format!("retarget: {n}")).collect();
        if !self.unmapped_rig.is_empty() {
            w.push(format!(
                "retarget: {} rig joint(s) not driven by the clip keep their rest pose: {}",
                self.unmapped_rig.len(),
                self.unmapped_rig.join(", ")
            ));
        }
        if !self.unmapped_clip.is_empty() {
            w.push(format!(
                "retarget: {} clip joint(s) have no rig joint: {}",
                self.unmapped_clip.len(),
                self.unmapped_clip.join(", ")
            ));
        }
        w
    }
}

/// How one rig joint follows the clip: `W = q_M * slerp(Delta_a, Delta_b, w) * pre`, with
/// `pre = q_M^-1 * C * R_r` fixed at bind time.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Drive {
    a: usize,
    b: usize,
    w: f64,
    pre: DQuat,
}

/// A mocap clip bound to another skeleton. Sampling cannot fail.
#[derive(Debug, Clone, PartialEq)]
pub struct RetargetedClip {
    source: MocapClip,
    source_skeleton: Skeleton,
    /// `R_s^-1` per clip joint.
    source_rest_inv: Vec<DQuat>,
    /// Source character frame to rig character frame.
    frame: DMat3,
    q_frame: DQuat,
    /// By rig joint: how it is driven.
    by_rig: Vec<Option<Drive>>,
    /// (clip joint, rig joint) of the root motion.
    root: Option<(usize, usize)>,
    root_scale: f64,
    report: RetargetReport,
}

/// Rest world rotations, scale ignored.
fn rest_world_rotations(skeleton: &Skeleton) -> Vec<DQuat> {
    let mut out: Vec<DQuat> = Vec::with_capacity(skeleton.len());
    for j in skeleton.joints() {
        let parent = j.parent.map_or(DQuat::IDENTITY, |p| out[p]);
        out.push((parent * j.rest.rotation).normalize());
    }
    out
}

#[cfg(test)]
fn rest_world_positions(skeleton: &Skeleton) -> Vec<DVec3> {
    body::rest_positions(skeleton)
}

impl RetargetedClip {
    /// Binds `clip` (on `source`, its BVH skeleton) to `rig`.
    pub fn new(
        source: &Skeleton,
        clip: &MocapClip,
        rig: &Skeleton,
        options: &RetargetOptions,
    ) -> Result<(RetargetedClip, RetargetReport)> {
        if clip.joint_count() != source.len() {
            return Err(Error::new(format!(
                "the clip has {} joints but its skeleton {}",
                clip.joint_count(),
                source.len()
            )));
        }
        if let Some(mask) = &options.rig_joints
            && mask.len() != rig.len()
        {
            return Err(Error::new(format!("rig_joints has {} entries for {} rig joints", mask.len(), rig.len())));
        }
        let binding = bind::bind(source, rig, options)?;
        let (rs, rr) = (rest_world_rotations(source), rest_world_rotations(rig));
        let q_frame = DQuat::from_mat3(&binding.frame).normalize();
        let mut by_rig: Vec<Option<Drive>> = vec![None; rig.len()];
        for l in &binding.links {
            by_rig[l.rig] =
                Some(Drive { a: l.a, b: l.b, w: l.w, pre: (q_frame.inverse() * l.align * rr[l.rig]).normalize() });
        }
        let is_joint = |r: usize| options.rig_joints.as_ref().is_none_or(|m| m[r]);
        let name = |sk: &Skeleton, j: usize| sk.joint(j).name.clone();
        let mut links = binding.links.clone();
        links.sort_by_key(|l| l.rig);
        // A clip joint above a used one (CMU's zero-length `LHipJoint`, a collarbone the rig
        // lacks) shapes its descendants' world rotations: it is not reported as unused.
        let mut used_src: Vec<bool> = (0..source.len()).map(|s| links.iter().any(|l| l.a == s || l.b == s)).collect();
        for s in (0..source.len()).rev() {
            if used_src[s]
                && let Some(p) = source.joint(s).parent
            {
                used_src[p] = true;
            }
        }
        let report = RetargetReport {
            method: binding.method.to_string(),
            mapped: links.iter().map(|l| (name(source, if l.w > 0.5 { l.b } else { l.a }), name(rig, l.rig))).collect(),
            unmapped_rig: (0..rig.len())
                .filter(|&r| by_rig[r].is_none() && is_joint(r) && bind::has_rotation(rig, r))
                .map(|r| name(rig, r))
                .collect(),
            unmapped_clip: (0..source.len())
                .filter(|&s| !used_src[s] && bind::has_rotation(source, s))
                .map(|s| name(source, s))
                .collect(),
            root_scale: binding.root_scale,
            notes: binding.notes,
        };
        let clip = RetargetedClip {
            source: clip.clone(),
            source_skeleton: source.clone(),
            source_rest_inv: rs.iter().map(|q| q.inverse()).collect(),
            frame: binding.frame,
            q_frame,
            by_rig,
            root: binding.root,
            root_scale: binding.root_scale,
            report: report.clone(),
        };
        Ok((clip, report))
    }

    /// The source clip's span: from its first to its last frame.
    pub fn duration(&self) -> f64 {
        self.source.duration()
    }

    /// The source clip's seconds per frame (the BVH's `Frame Time`).
    pub fn frame_time(&self) -> f64 {
        self.source.frame_time()
    }

    /// Root translation scale `k` (rig leg length over clip leg length), applied to the clip's root
    /// motion.
    pub fn root_scale(&self) -> f64 {
        self.root_scale
    }

    /// The rotation taking the clip's character frame (left, up, forward) to the rig's.
    pub fn frame_rotation(&self) -> DQuat {
        self.q_frame
    }

    /// What was matched and what was left out.
    pub fn report(&self) -> &RetargetReport {
        &self.report
    }

    /// Writes the rig's pose at `time` into `pose` (which holds the rig's rest pose on entry,
    /// as [`crate::Clip::sample`] leaves it). The source is resampled by
    /// [`MocapClip::sample`] (slerp between frames), so any job frame rate works.
    pub fn sample(&self, rig: &Skeleton, time: f64, pose: &mut Pose) {
        let mut src = Pose::rest(&self.source_skeleton);
        self.source.sample(time, &mut src);
        self.apply(rig, &src, pose);
    }

    /// Like [`Self::sample`], on the source clip's frame `index` exactly.
    pub fn sample_frame(&self, rig: &Skeleton, index: usize, pose: &mut Pose) {
        let mut src = Pose::rest(&self.source_skeleton);
        self.source.sample_frame(index, &mut src);
        self.apply(rig, &src, pose);
    }

    fn apply(&self, rig: &Skeleton, src: &Pose, pose: &mut Pose) {
        // Source world rotations, their deltas from rest, then the rig's, parents first.
        let mut delta: Vec<DQuat> = Vec::with_capacity(self.source_skeleton.len());
        let mut q_src: Vec<DQuat> = Vec::with_capacity(self.source_skeleton.len());
        for (j, joint) in self.source_skeleton.joints().iter().enumerate() {
            let parent = joint.parent.map_or(DQuat::IDENTITY, |p| q_src[p]);
            let q = parent * src.local[j].rotation;
            q_src.push(q);
            delta.push(q * self.source_rest_inv[j]);
        }
        let mut w_rig: Vec<DQuat> = Vec::with_capacity(rig.len());
        for (r, joint) in rig.joints().iter().enumerate() {
            let parent = joint.parent.map_or(DQuat::IDENTITY, |p| w_rig[p]);
            match &self.by_rig[r] {
                Some(d) => {
                    let motion = if d.a == d.b { delta[d.a] } else { DQuat::interpolate(delta[d.a], delta[d.b], d.w) };
                    let world = self.q_frame * motion * d.pre;
                    pose.local[r].rotation = (parent.inverse() * world).normalize();
                    w_rig.push(world);
                }
                None => w_rig.push(parent * pose.local[r].rotation),
            }
        }
        if let Some((s, r)) = self.root {
            // World position of the clip root at this time, then the rig root's local
            // translation that puts it at k * M times that.
            let mut p = src.local[s].translation;
            let mut j = s;
            while let Some(parent) = self.source_skeleton.joint(j).parent {
                p = src.local[parent].to_affine().transform_point3(p);
                j = parent;
            }
            let target = self.frame * p * self.root_scale;
            let mut parent_world = DAffine3::IDENTITY;
            let mut chain = Vec::new();
            let mut a = rig.joint(r).parent;
            while let Some(x) = a {
                chain.push(x);
                a = rig.joint(x).parent;
            }
            for &x in chain.iter().rev() {
                parent_world *= pose.local[x].to_affine();
            }
            pose.local[r].translation = parent_world.inverse().transform_point3(target);
        }
    }
}

#[cfg(test)]
mod tests;
