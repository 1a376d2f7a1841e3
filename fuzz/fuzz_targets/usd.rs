//! The USD loading path on arbitrary bytes (written to a file, as the loader reads files):
//! content sniffing, the usdz and crate checks, openusd's layer readers and composition, and
//! the UsdSkel interpretation, then sampling every clip of the rig it returns. Any input must
//! give a rig or an error, never a panic, a hang or unbounded memory.
//!
//! The loader turns openusd's panics into errors (`catch_unwind`), but libfuzzer-sys's panic
//! hook aborts first, so a panic inside openusd still shows up here as a crash to harden.
#![no_main]

use kinetrace_anim::Pose;
use kinetrace_anim::import::usd::load_usd_rig;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let dir = std::env::temp_dir().join(format!("kinetrace-fuzz-usd-{}", std::process::id()));
    let _ = std::fs::create_dir_all(&dir);
    // The first byte picks the file name's extension; the loader judges by content anyway.
    let ext = ["usda", "usdc", "usdz", "usd"][usize::from(data.first().copied().unwrap_or(0) & 3)];
    let path = dir.join(format!("input.{ext}"));
    if std::fs::write(&path, data.get(1..).unwrap_or(&[])).is_err() {
        return;
    }
    if let Ok(rig) = load_usd_rig(&path) {
        let mut pose = Pose::rest(&rig.skeleton);
        for a in &rig.animations {
            let (s, e) = a.clip.time_range();
            for t in [s, 0.5 * (s + e), e, e + 1.0] {
                a.clip.sample(&rig.skeleton, t, &mut pose);
            }
        }
        let mut world = Vec::new();
        kinetrace_anim::forward_kinematics(&rig.skeleton, &pose.local, glam::DAffine3::IDENTITY, &mut world);
    }
});
