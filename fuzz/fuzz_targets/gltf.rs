//! The glTF loading path on arbitrary bytes (.glb or .gltf JSON; external URIs cannot be
//! resolved), then evaluating every animation it loads: sample, forward kinematics, skin.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(rig) = kinetrace_anim::import::gltf::load_gltf_bytes(data, None, Path::new("fuzz.glb")) {
        kinetrace_fuzz::evaluate_every_animation(&rig);
    }
});
