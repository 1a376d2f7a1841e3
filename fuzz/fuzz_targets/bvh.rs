//! The BVH parser on arbitrary text, then sampling the clip it returns: any input must give
//! a clip or an error, never a panic, a hang or unbounded memory.
#![no_main]

use kinetrace_anim::Pose;
use kinetrace_anim::mocap::{BvhOptions, RootPosition, parse_bvh};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    // The first byte picks the root-position convention, so both code paths are fuzzed.
    let mut options = BvhOptions::default();
    if data.first().is_some_and(|b| b & 1 == 1) {
        options.root_position = RootPosition::AddToOffset;
    }
    if let Ok(bvh) = parse_bvh(text, &options) {
        let mut pose = Pose::rest(&bvh.skeleton);
        let d = bvh.clip.duration();
        for t in [0.0, 0.37 * d, d, d + 1.0, -1.0] {
            bvh.clip.sample(t, &mut pose);
        }
        let mut world = Vec::new();
        kinetrace_anim::forward_kinematics(&bvh.skeleton, &pose.local, glam::DAffine3::IDENTITY, &mut world);
    }
});
