//! The FBX loading path (ufbx and kinetrace's importer) on arbitrary bytes, binary or ASCII
//! (external textures cannot be resolved), then evaluating every animation stack it loads:
//! sample, forward kinematics, skin. Seeds: the Blender exports in
//! tests/peers/blender/.cache/ and the ASCII files of anim's `import::fbx` tests.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(rig) = kinetrace_anim::import::fbx::load_fbx_bytes(data, None, Path::new("fuzz.fbx")) {
        kinetrace_fuzz::evaluate_every_animation(&rig);
    }
});
