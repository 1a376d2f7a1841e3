//! Clips: what drives a skeleton over time.
//!
//! Every clip kind is *bound* to one skeleton when it is loaded (joint names resolved to
//! indices, values checked against joint kinds), so sampling is plain indexing and cannot
//! fail. Sampling writes into a [`Pose`] that starts from the rest pose.

pub mod gltf_clip;
pub mod ik;
pub mod keyframes;

use crate::mocap::MocapClip;
use crate::pose::Pose;
use crate::skeleton::Skeleton;

pub use gltf_clip::GltfClip;
pub use ik::IkClip;
pub use keyframes::{KeyframeClip, KeyframeClipDesc};

/// Any clip, bound to a skeleton.
#[derive(Debug, Clone)]
pub enum Clip {
    /// The rest pose at every time.
    Rest,
    /// A glTF animation of the rig's own nodes.
    Gltf(GltfClip),
    /// Joint-value curves from a JSON clip.
    Keyframes(KeyframeClip),
    /// Motion capture frames (Biovision BVH) on their own skeleton.
    Mocap(MocapClip),
    /// IK goals layered on a base clip (see [`ik`]).
    Ik(Box<IkClip>),
    /// Motion capture retargeted onto the rig's skeleton (see [`crate::retarget`]).
    Retargeted(Box<crate::retarget::RetargetedClip>),
}

impl Clip {
    /// The time span the clip has keys for, in seconds.
    pub fn time_range(&self) -> (f64, f64) {
        match self {
            Clip::Rest => (0.0, 0.0),
            Clip::Gltf(c) => c.time_range(),
            Clip::Keyframes(c) => c.time_range(),
            Clip::Mocap(c) => (0.0, c.duration()),
            Clip::Ik(c) => c.time_range(),
            Clip::Retargeted(c) => (0.0, c.duration()),
        }
    }

    /// Samples the clip at `time` (seconds) into `pose`, which is first reset to rest.
    pub fn sample(&self, skeleton: &Skeleton, time: f64, pose: &mut Pose) {
        pose.reset(skeleton);
        match self {
            Clip::Rest => {}
            Clip::Gltf(c) => c.sample(time, pose),
            Clip::Keyframes(c) => c.sample(skeleton, time, pose),
            Clip::Mocap(c) => c.sample(time, pose),
            Clip::Ik(c) => {
                c.sample(skeleton, time, pose);
            }
            Clip::Retargeted(c) => c.sample(skeleton, time, pose),
        }
    }
}
