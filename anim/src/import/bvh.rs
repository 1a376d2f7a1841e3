//! A BVH file as a rig: its skeleton, a generated capsule skin, and its motion.

use std::path::Path;

use glam::DVec3;

use super::capsule::{Bone, CapsuleOptions, capsule_mesh};
use crate::clip::Clip;
use crate::error::Result;
use crate::mesh::SkinnedMesh;
use crate::mocap::{BvhOptions, load_bvh};
use crate::rig::{NamedClip, Rig, RigSource};
use crate::skeleton::Skeleton;

/// A BVH file as a rig: its skeleton, a generated capsule skin, and its motion as the
/// embedded clip.
pub fn load_bvh_rig(path: &Path, options: &BvhOptions) -> Result<Rig> {
    let bvh = load_bvh(path, options)?;
    let skeleton = bvh.skeleton;
    let mesh = auto_capsules(&skeleton);
    let name = path.file_stem().map_or("bvh".into(), |s| s.to_string_lossy().into_owned());
    Ok(Rig {
        name: name.clone(),
        source: RigSource::Bvh,
        meshes: vec![mesh],
        animations: vec![NamedClip { name, clip: Clip::Mocap(bvh.clip) }],
        skeleton,
        cameras: Vec::new(),
        materials: Default::default(),
        warnings: Vec::new(),
    })
}

/// Capsules from every joint to each of its children, with radii proportional to the bone
/// and bounded by the skeleton's size (so fingers stay thin and a long spine is not fat).
///
/// The capsules are rigid (`blend` 0): each follows its bone, and the two capsules meeting
/// at a joint overlap in their caps at any angle, the classic stick figure of mocap tools.
/// This skin exists to show and check the *motion*; a blended one would add LBS artifacts
/// of its own (on a CMU walk a collarbone cap blended 50/50 with the upper arm kept 50% of
/// its volume), which the checks would then report against the clip.
pub fn auto_capsules(skeleton: &Skeleton) -> SkinnedMesh {
    let longest = skeleton
        .joints()
        .iter()
        .filter(|j| j.parent.is_some())
        .map(|j| j.rest.translation.length())
        .fold(0.0, f64::max);
    let mut bones = Vec::new();
    for (i, joint) in skeleton.joints().iter().enumerate() {
        if let Some(p) = joint.parent {
            let end: DVec3 = joint.rest.translation;
            let len = end.length();
            if len > 1e-9 {
                bones.push(Bone {
                    joint: p,
                    end,
                    radius: (0.18 * len).min(0.12 * longest).max(1e-6),
                    end_joint: Some(i),
                });
            }
        }
    }
    capsule_mesh("capsules", skeleton, &bones, &CapsuleOptions { blend: 0.0, ..CapsuleOptions::default() })
}
