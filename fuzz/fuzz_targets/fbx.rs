//! The FBX loading path (ufbx and kinetrace's importer) on arbitrary bytes, binary or ASCII
//! (external textures cannot be resolved), then evaluating every animation stack it loads:
//! sample, forward kinematics, skin. Seeds: the Blender exports in
//! tests/peers/blender/.cache/ and the ASCII files of anim's `import::fbx` tests.
#![no_main]

use std::path::Path;

use kinetrace_anim::skinning::{SkinnedVertices, Skinning, skin};
use kinetrace_anim::{Pose, forward_kinematics};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(rig) = kinetrace_anim::import::fbx::load_fbx_bytes(data, None, Path::new("fuzz.fbx")) else { return };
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
