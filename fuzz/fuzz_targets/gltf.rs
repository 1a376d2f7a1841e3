//! The glTF loading path on arbitrary bytes (.glb or .gltf JSON; external URIs cannot be
//! resolved), then evaluating every animation it loads: sample, forward kinematics, skin.
#![no_main]

use std::path::Path;

use kinetrace_anim::skinning::{SkinnedVertices, Skinning, skin};
use kinetrace_anim::{Pose, forward_kinematics};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(rig) = kinetrace_anim::import::gltf::load_gltf_bytes(data, None, Path::new("fuzz.glb")) else { return };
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
});
