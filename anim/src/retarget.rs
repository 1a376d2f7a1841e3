//! Retargeting motion capture onto another skeleton: a BVH clip drives a glTF or JSON rig.
//!
//! # Matching joints
//! An explicit map (clip joint name -> rig joint name) is used as given. Without one, a clip
//! joint matches the rig joint of the same name, else the rig joint with the same *body part*
//! (see [`body_part`]): names are reduced to a side (left/right) and a part through a table
//! of common aliases (`Hips`/`hip`/`pelvis`, `LeftUpLeg`/`thigh_l`/`upperleg.L`, ...). A part
//! that several rig joints claim is ambiguous and left unmapped. Unmapped rig joints keep
//! their rest pose; [`RetargetReport`] lists them (and the clip joints that drive nothing).
//!
//! # Rotations: the world-space delta method
//! Two skeletons rarely agree on joint frames: a BVH joint's rest rotation is the identity
//! with its bone along the OFFSET, a glTF joint may have any rest rotation. What transfers is
//! the rotation *relative to the rest pose, measured in world space*. With `A_s` the clip
//! joint's rest world rotation, `Q_s(t)` its world rotation at `t`, and `B_r` the rig joint's
//! rest world rotation, the rig joint's world rotation is
//!
//! ```text
//! W_r(t) = Q_s(t) * A_s^-1 * B_r
//! ```
//!
//! (the delta `Q_s A_s^-1` takes the clip's rest frame to its posed frame, and is applied to
//! the rig's rest frame), and its local rotation is `W_parent(r)(t)^-1 * W_r(t)`. This is the
//! method of three.js `SkeletonUtils.retarget` and of Monzani et al., "Using an Intermediate
//! Skeleton and Inverse Kinematics for Motion Retargeting" (Eurographics 2000, §3): when both
//! skeletons stand in the same rest posture (both T-poses, say) every bone then points the
//! same way as the clip's, whatever the joint frames. A rest-posture difference (A-pose vs
//! T-pose) is kept as an offset, as in those methods.
//!
//! # Root motion
//! The rig joint mapped to the clip's root is placed at `k * p_s(t)` in world space, where
//! `p_s(t)` is the clip root's world position and `k` the ratio of leg lengths, rig over clip
//! (upper leg to foot, summed over the bones of the chain, averaged over the sides both have;
//! the ratio of root heights above the lowest joint when no leg is mapped). This is three.js's
//! `hip` handling with `scale = k`: a clip that walks on the ground at y = 0 with its hips at
//! leg height puts the rig's hips at the rig's leg height. The clip's own unit scale and up
//! axis are [`crate::mocap::BvhOptions`] settings applied when the BVH is read.
//!
//! Both skeletons' world axes are taken to agree (glTF is Y-up; a Z-up BVH is converted on
//! load). Rotation chains ignore scale, exact for rigs without non-uniform joint scale.

use std::collections::{BTreeMap, HashMap};

use glam::{DAffine3, DQuat, DVec3};

use crate::clip::Pose;
use crate::error::{Error, Result};
use crate::fk::forward_kinematics;
use crate::mocap::MocapClip;
use crate::skeleton::Skeleton;

/// How clip joints are matched to rig joints.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RetargetOptions {
    /// Clip joint name -> rig joint name. When given, only these pairs are used.
    pub joint_map: Option<BTreeMap<String, String>>,
}

/// What the retargeting matched and what it left out, for the job report.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RetargetReport {
    /// (clip joint, rig joint) pairs, in rig order.
    pub mapped: Vec<(String, String)>,
    /// Rig joints that no clip joint drives (they keep their rest pose).
    pub unmapped_rig: Vec<String>,
    /// Clip joints that drive nothing.
    pub unmapped_clip: Vec<String>,
    /// Root translation scale `k` (rig leg length over clip leg length).
    pub root_scale: f64,
}

impl RetargetReport {
    /// One line per fact worth a warning in a job report.
    pub fn warnings(&self) -> Vec<String> {
        let mut w = Vec::new();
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

#[derive(Debug, Clone, PartialEq)]
struct Pair {
    clip: usize,
    rig: usize,
    /// `A_s^-1 * B_r`, so that `W_r = Q_s * pre`.
    pre: DQuat,
}

/// A mocap clip bound to another skeleton through a joint map. Sampling cannot fail.
#[derive(Debug, Clone, PartialEq)]
pub struct RetargetedClip {
    source: MocapClip,
    source_skeleton: Skeleton,
    /// By rig joint: the pair that drives it.
    by_rig: Vec<Option<Pair>>,
    /// The rig joint placed by the clip root, and `k`.
    root: Option<(usize, usize)>,
    root_scale: f64,
    report: RetargetReport,
}

/// Rest world rotations, scale ignored.
fn rest_world_rotations(skeleton: &Skeleton) -> Vec<DQuat> {
    let mut out: Vec<DQuat> = Vec::with_capacity(skeleton.len());
    for j in skeleton.joints() {
        let parent = j.parent.map_or(DQuat::IDENTITY, |p| out[p]);
        out.push(parent * j.rest.rotation);
    }
    out
}

fn rest_world_positions(skeleton: &Skeleton) -> Vec<DVec3> {
    let mut world = Vec::new();
    forward_kinematics(skeleton, &skeleton.rest_pose(), DAffine3::IDENTITY, &mut world);
    world.iter().map(|m| m.translation).collect()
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
        let pairs = match &options.joint_map {
            Some(map) => explicit_pairs(source, rig, map)?,
            None => matched_pairs(source, rig),
        };
        if pairs.is_empty() {
            return Err(Error::new(
                "no clip joint matches a rig joint (by name or by a common alias); give a joint_map",
            ));
        }
        let (a, b) = (rest_world_rotations(source), rest_world_rotations(rig));
        let mut by_rig = vec![None; rig.len()];
        for &(s, r) in &pairs {
            by_rig[r] = Some(Pair { clip: s, rig: r, pre: a[s].inverse() * b[r] });
        }
        // The root: the rig joint driven by the shallowest mapped clip joint (the clip root
        // itself when it is mapped).
        let depth = |sk: &Skeleton, mut j: usize| {
            let mut d = 0;
            while let Some(p) = sk.joint(j).parent {
                d += 1;
                j = p;
            }
            d
        };
        let root = pairs.iter().min_by_key(|(s, _)| (depth(source, *s), *s)).copied();
        let root_scale = leg_ratio(source, rig, &pairs, root);
        let name = |sk: &Skeleton, j: usize| sk.joint(j).name.clone();
        let mut mapped: Vec<(usize, usize)> = pairs.clone();
        mapped.sort_by_key(|&(_, r)| r);
        let report = RetargetReport {
            mapped: mapped.iter().map(|&(s, r)| (name(source, s), name(rig, r))).collect(),
            unmapped_rig: (0..rig.len()).filter(|&r| by_rig[r].is_none()).map(|r| name(rig, r)).collect(),
            unmapped_clip: (0..source.len())
                .filter(|s| !pairs.iter().any(|(ps, _)| ps == s))
                .map(|s| name(source, s))
                .collect(),
            root_scale,
        };
        let clip = RetargetedClip {
            source: clip.clone(),
            source_skeleton: source.clone(),
            by_rig,
            root,
            root_scale,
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

    pub fn root_scale(&self) -> f64 {
        self.root_scale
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
        // Source world rotations, then the rig's, parents first.
        let mut q_src: Vec<DQuat> = Vec::with_capacity(self.source_skeleton.len());
        for (j, joint) in self.source_skeleton.joints().iter().enumerate() {
            let parent = joint.parent.map_or(DQuat::IDENTITY, |p| q_src[p]);
            q_src.push(parent * src.local[j].rotation);
        }
        let mut w_rig: Vec<DQuat> = Vec::with_capacity(rig.len());
        for (r, joint) in rig.joints().iter().enumerate() {
            let parent = joint.parent.map_or(DQuat::IDENTITY, |p| w_rig[p]);
            match &self.by_rig[r] {
                Some(pair) => {
                    let world = q_src[pair.clip] * pair.pre;
                    pose.local[r].rotation = (parent.inverse() * world).normalize();
                    w_rig.push(world);
                }
                None => w_rig.push(parent * pose.local[r].rotation),
            }
        }
        if let Some((s, r)) = self.root {
            // World position of the clip root at this time, then the rig root's local
            // translation that puts it at k times that.
            let mut p = src.local[s].translation;
            let mut j = s;
            while let Some(parent) = self.source_skeleton.joint(j).parent {
                p = src.local[parent].to_affine().transform_point3(p);
                j = parent;
            }
            let target = p * self.root_scale;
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

fn explicit_pairs(source: &Skeleton, rig: &Skeleton, map: &BTreeMap<String, String>) -> Result<Vec<(usize, usize)>> {
    let mut pairs = Vec::with_capacity(map.len());
    let mut used = HashMap::new();
    for (from, to) in map {
        let field = format!("joint_map.{from}");
        let s = source.find(from).ok_or_else(|| Error::field(&field, format!("the clip has no joint '{from}'")))?;
        let r = rig.find(to).ok_or_else(|| Error::field(&field, format!("the rig has no joint '{to}'")))?;
        if let Some(other) = used.insert(r, from) {
            return Err(Error::field(field, format!("rig joint '{to}' is already driven by clip joint '{other}'")));
        }
        pairs.push((s, r));
    }
    Ok(pairs)
}

/// Pairs by exact name first, then by body part where both sides name it exactly once.
fn matched_pairs(source: &Skeleton, rig: &Skeleton) -> Vec<(usize, usize)> {
    let mut rig_parts: HashMap<(Side, &'static str), Vec<usize>> = HashMap::new();
    for (r, j) in rig.joints().iter().enumerate() {
        if let Some(key) = body_part(&j.name) {
            rig_parts.entry(key).or_default().push(r);
        }
    }
    let mut src_parts: HashMap<(Side, &'static str), usize> = HashMap::new();
    for j in source.joints() {
        if let Some(key) = body_part(&j.name) {
            *src_parts.entry(key).or_default() += 1;
        }
    }
    let mut taken = vec![false; rig.len()];
    let mut pairs = Vec::new();
    let mut by_part = Vec::new();
    for (s, j) in source.joints().iter().enumerate() {
        if let Some(r) = rig.find(&j.name) {
            taken[r] = true;
            pairs.push((s, r));
        } else {
            by_part.push(s);
        }
    }
    for s in by_part {
        let Some(key) = body_part(&source.joint(s).name) else { continue };
        if let (Some([r]), Some(1)) = (rig_parts.get(&key).map(Vec::as_slice), src_parts.get(&key))
            && !taken[*r]
        {
            taken[*r] = true;
            pairs.push((s, *r));
        }
    }
    pairs
}

/// Rig leg length over clip leg length (see the module docs).
fn leg_ratio(source: &Skeleton, rig: &Skeleton, pairs: &[(usize, usize)], root: Option<(usize, usize)>) -> f64 {
    let (ps, pr) = (rest_world_positions(source), rest_world_positions(rig));
    // Length of the chain from `top` down to `bottom` (a descendant) on one skeleton.
    let chain = |sk: &Skeleton, pos: &[DVec3], top: usize, bottom: usize| -> Option<f64> {
        let (mut j, mut len) = (bottom, 0.0);
        while j != top {
            let p = sk.joint(j).parent?;
            len += (pos[j] - pos[p]).length();
            j = p;
        }
        Some(len)
    };
    let rig_of = |s: usize| pairs.iter().find(|(ps, _)| *ps == s).map(|(_, r)| *r);
    let mut ratios = Vec::new();
    for side in [Side::Left, Side::Right] {
        let find = |part: &str| {
            let s = source.joints().iter().position(|j| body_part(&j.name) == Some((side, part)))?;
            Some((s, rig_of(s)?))
        };
        if let (Some((s_top, r_top)), Some((s_foot, r_foot))) = (find("upperleg"), find("foot"))
            && let (Some(ls), Some(lr)) = (chain(source, &ps, s_top, s_foot), chain(rig, &pr, r_top, r_foot))
            && ls > 1e-12
            && lr > 1e-12
        {
            ratios.push(lr / ls);
        }
    }
    if !ratios.is_empty() {
        return ratios.iter().sum::<f64>() / ratios.len() as f64;
    }
    // No legs: root height above the lowest joint, when both have one.
    let height = |pos: &[DVec3], root: usize| pos[root].y - pos.iter().map(|p| p.y).fold(f64::INFINITY, f64::min);
    match root {
        Some((s, r)) if height(&ps, s) > 1e-12 && height(&pr, r) > 1e-12 => height(&pr, r) / height(&ps, s),
        _ => 1.0,
    }
}

/// Which side of the body a joint is on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Side {
    Left,
    Right,
    Centre,
}

/// Body parts and the names they go by once side markers, separators, letter case and common
/// rig prefixes are removed (BVH/CMU, Mixamo, Unreal, Blender Rigify/metarig, Unity humanoid).
const PARTS: &[(&str, &[&str])] = &[
    ("hips", &["hips", "hip", "pelvis", "root_hips"]),
    ("spine", &["spine", "lowerback", "spine0", "spine01", "abdomen", "torso"]),
    ("chest", &["spine1", "spine02", "chest", "spine001"]),
    ("upperchest", &["spine2", "spine03", "upperchest", "spine002"]),
    ("neck", &["neck", "neck01", "neck1"]),
    ("head", &["head"]),
    ("shoulder", &["shoulder", "collar", "clavicle", "clav"]),
    ("upperarm", &["arm", "uparm", "upperarm", "humerus", "shoulderjoint"]),
    ("forearm", &["forearm", "lowarm", "lowerarm", "elbow"]),
    ("hand", &["hand", "wrist"]),
    ("upperleg", &["upleg", "thigh", "upperleg", "femur"]),
    ("lowerleg", &["leg", "lowleg", "lowerleg", "shin", "calf", "knee", "tibia"]),
    ("foot", &["foot", "ankle"]),
    ("toe", &["toebase", "toe", "toes", "ball"]),
];

/// `(side, part)` for a joint name, e.g. `LeftUpLeg`, `thigh_l`, `upperleg.L`,
/// `mixamorig:LeftUpLeg` -> `(Left, "upperleg")`; `Hips`/`hip`/`pelvis` -> `(Centre, "hips")`.
pub fn body_part(name: &str) -> Option<(Side, &'static str)> {
    // Drop a namespace (`mixamorig:`) and split camel case and separators into words.
    let name = name.rsplit([':', '|']).next().unwrap_or(name);
    let mut words: Vec<String> = Vec::new();
    let mut cur = String::new();
    let chars: Vec<char> = name.chars().collect();
    for (i, &c) in chars.iter().enumerate() {
        let boundary = !c.is_alphanumeric()
            || (c.is_uppercase() && i > 0 && chars[i - 1].is_lowercase())
            || (c.is_uppercase()
                && i > 0
                && chars[i - 1].is_uppercase()
                && chars.get(i + 1).is_some_and(|n| n.is_lowercase()));
        if boundary && !cur.is_empty() {
            words.push(std::mem::take(&mut cur));
        }
        if c.is_alphanumeric() {
            cur.extend(c.to_lowercase());
        }
    }
    if !cur.is_empty() {
        words.push(cur);
    }
    // Rig prefixes that carry no meaning.
    while words.first().is_some_and(|w| {
        matches!(w.as_str(), "mixamorig" | "bip01" | "bip" | "def" | "b" | "j" | "jnt" | "bn" | "bone" | "org" | "c")
    }) {
        words.remove(0);
    }
    let mut side = Side::Centre;
    let mut rest = Vec::new();
    for (i, w) in words.iter().enumerate() {
        let first_or_last = i == 0 || i == words.len() - 1;
        match w.as_str() {
            "left" => side = Side::Left,
            "right" => side = Side::Right,
            "l" if first_or_last => side = Side::Left,
            "r" if first_or_last => side = Side::Right,
            _ => rest.push(w.as_str()),
        }
    }
    let joined: String = rest.concat();
    // Trailing numbering like Fox's `b_LeftLeg01_015` or `Spine_02` when not in the table.
    let candidates = [joined.clone(), joined.trim_end_matches(|c: char| c.is_ascii_digit()).to_string()];
    for cand in candidates.iter() {
        for (part, aliases) in PARTS {
            if aliases.contains(&cand.as_str()) {
                let centre = matches!(*part, "hips" | "spine" | "chest" | "upperchest" | "neck" | "head");
                if centre != (side == Side::Centre) {
                    return None;
                }
                return Some((side, part));
            }
        }
    }
    None
}

#[cfg(test)]
mod tests;
