//! What the loading targets share: a loaded rig's every animation evaluated as a frame is
//! (sample, forward kinematics, skin), at and beyond the ends of its time range, so a rig that
//! loads but cannot be evaluated is found too.

use kinetrace_anim::skinning::{SkinnedVertices, Skinning, skin};
use kinetrace_anim::{Pose, Rig, forward_kinematics};

/// Samples every animation of `rig` before, at and after its range, posing and skinning
/// every mesh each time.
pub fn evaluate_every_animation(rig: &Rig) {
    let mut pose = Pose::rest(&rig.skeleton);
    let mut world = Vec::new();
    let mut out = SkinnedVertices::default();
    for named in &rig.animations {
        let (start, end) = named.clip.time_range();
        for t in [start - 1.0, start, 0.5 * (start + end), end, end + 1.0] {
            named.clip.sample(&rig.skeleton, t, &mut pose);
            forward_kinematics(&rig.skeleton, &pose.local, glam::DAffine3::IDENTITY, &mut world);
            for (i, mesh) in rig.meshes.iter().enumerate() {
                let w = pose.morph_weights.get(i).filter(|w| !w.is_empty()).unwrap_or(&mesh.default_morph_weights);
                skin(mesh, &world, Skinning::Lbs, w, &mut out);
            }
        }
    }
}
