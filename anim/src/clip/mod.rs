//! Clips: what drives a skeleton over time.
//!
//! Every clip kind is *bound* to one skeleton when it is loaded (joint names resolved to
//! indices, values checked against joint kinds), so sampling is plain indexing and cannot
//! fail. Sampling writes into a [`Pose`] that starts from the rest pose.

pub mod gltf_clip;
pub mod keyframes;
pub mod track;

use crate::joint::JointValue;
use crate::mocap::MocapClip;
use crate::skeleton::Skeleton;
use crate::transform::Transform;

pub use gltf_clip::GltfClip;
pub use keyframes::{KeyframeClip, KeyframeClipDesc};

/// A skeleton's state at one time: local transforms plus what the clip said.
#[derive(Debug, Clone, PartialEq)]
pub struct Pose {
    pub local: Vec<Transform>,
    /// Joint values set by the clip (for the joint-limit check), by joint index.
    pub joint_values: Vec<(usize, JointValue)>,
    /// Morph-target weights per rig mesh, indexed like `Rig::meshes` (empty: no morphing).
    pub morph_weights: Vec<Vec<f32>>,
}

impl Pose {
    pub fn rest(skeleton: &Skeleton) -> Pose {
        Pose { local: skeleton.rest_pose(), joint_values: Vec::new(), morph_weights: Vec::new() }
    }

    /// Resets to the rest pose, keeping allocations.
    pub fn reset(&mut self, skeleton: &Skeleton) {
        self.local.clear();
        self.local.extend(skeleton.joints().iter().map(|j| j.rest));
        self.joint_values.clear();
        self.morph_weights.clear();
    }
}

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
    /// IK goals layered on a base clip (see [`crate::ik::clip`]).
    Ik(Box<crate::ik::IkClip>),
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
