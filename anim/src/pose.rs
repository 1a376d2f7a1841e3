//! [`Pose`]: a skeleton's state at one time, what every clip kind writes when sampled.

use crate::joint::JointValue;
use crate::skeleton::Skeleton;
use crate::transform::Transform;

/// A skeleton's state at one time: local transforms plus what the clip said.
#[derive(Debug, Clone, PartialEq)]
pub struct Pose {
    /// Local transform of every joint relative to its parent, by joint index.
    pub local: Vec<Transform>,
    /// Joint values set by the clip (for the joint-limit check), by joint index.
    pub joint_values: Vec<(usize, JointValue)>,
    /// Morph-target weights per rig mesh, indexed like `Rig::meshes` (empty: no morphing).
    pub morph_weights: Vec<Vec<f32>>,
}

impl Pose {
    /// The skeleton's rest pose, with no joint values and no morph weights.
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
