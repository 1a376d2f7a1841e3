//! A USD file's SkelAnimation as motion for another rig: the file's skeleton and the
//! animation sampled at a fixed rate, the input [`crate::retarget::RetargetedClip`] takes
//! (the same path as BVH motion).
//!
//! The clip is sampled every [`FRAME_TIME`] seconds from its first to its last time sample;
//! joint scales are held at their rest values (retargeting carries rotations and the root's
//! translation, and motion capture clips do not scale joints), a scale that changes is
//! reported in the warnings.

use std::path::Path;

use crate::error::{Error, Result};
use crate::import::Sandbox;
use crate::mocap::MocapClip;
use crate::pose::Pose;
use crate::skeleton::Skeleton;

/// Sampling interval of a USD animation used as motion: 1/120 s.
pub const FRAME_TIME: f64 = 1.0 / 120.0;

/// The most frames one motion may have (ten hours at 120 Hz).
const MAX_FRAMES: f64 = 4_320_000.0;

/// A USD animation sampled as motion capture on its own skeleton.
pub struct UsdMotion {
    /// The USD file's skeleton.
    pub skeleton: Skeleton,
    /// The animation, sampled.
    pub clip: MocapClip,
    /// The animation's name in the file.
    pub name: String,
    /// What was not carried over.
    pub warnings: Vec<String>,
}

/// Loads the animation `animation` (by name or index; the default clip when `None`) of the
/// USD file at `path`, which must be inside `sandbox`.
pub fn load_usd_motion(path: &Path, sandbox: &Sandbox, animation: Option<&str>) -> Result<UsdMotion> {
    let rig = super::load_usd_rig_in(path, sandbox)?;
    let named = match animation {
        Some(a) => rig.animation(a).map_err(|e| e.in_file(path))?,
        None => {
            rig.animations.first().ok_or_else(|| Error::new("has no SkelAnimation to use as a clip").in_file(path))?
        }
    };
    let (start, end) = named.clip.time_range();
    let frames = ((end - start) / FRAME_TIME).round();
    if !(0.0..=MAX_FRAMES).contains(&frames) {
        return Err(Error::new(format!("animation '{}' spans {start} to {end} s", named.name)).in_file(path));
    }
    let frames = frames as usize + 1;
    let n = rig.skeleton.len();
    let rest = rig.skeleton.rest_pose();
    let mut out = Vec::with_capacity(frames * n);
    let mut pose = Pose::rest(&rig.skeleton);
    let mut scaled = false;
    for f in 0..frames {
        pose.reset(&rig.skeleton);
        named.clip.sample(&rig.skeleton, start + f as f64 * FRAME_TIME, &mut pose);
        for (j, t) in pose.local.iter().enumerate() {
            let mut t = *t;
            scaled |= (t.scale - rest[j].scale).abs().max_element() > 1e-6;
            t.scale = rest[j].scale;
            out.push(t);
        }
    }
    let mut warnings = Vec::new();
    if scaled {
        warnings.push(format!(
            "animation '{}' of {} scales joints; the scales are not retargeted",
            named.name,
            path.display()
        ));
    }
    let clip = MocapClip::new(n, FRAME_TIME, out).map_err(|e| e.in_file(path))?;
    let name = named.name.clone();
    Ok(UsdMotion { skeleton: rig.skeleton, clip, name, warnings })
}
