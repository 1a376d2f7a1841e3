//! An FBX animation stack as motion for another rig: the FBX's node tree as the source
//! skeleton and the stack sampled at the file's frame rate as a [`MocapClip`], which
//! `retarget` maps onto the rig like BVH motion (structure-mapped, rest-pose aligned; the
//! joint names of Mixamo's `mixamorig:` and other rigs are understood by `retarget::names`).
//!
//! Motion capture does not scale joints: an animated scale is dropped (each joint keeps its
//! rest scale) and said in the warnings.

use std::path::Path;

use crate::clip::Clip;
use crate::error::{Error, Result};
use crate::import::Sandbox;
use crate::mocap::MocapClip;
use crate::pose::Pose;
use crate::skeleton::Skeleton;

/// An FBX stack as motion capture.
#[derive(Debug, Clone)]
pub struct FbxMotion {
    /// The FBX's node tree.
    pub skeleton: Skeleton,
    /// The stack's frames, from its first frame at time 0.
    pub clip: MocapClip,
    /// The stack's name.
    pub animation: String,
    /// Seconds per frame (the file's frame rate).
    pub frame_time: f64,
    /// What was dropped or converted (animated scales, the axes and unit).
    pub warnings: Vec<String>,
}

/// Loads stack `animation` (a name or an index; the first when `None`) of the FBX at `path`,
/// which is inside `sandbox`.
pub fn load_fbx_motion(path: &Path, sandbox: &Sandbox, animation: Option<&str>) -> Result<FbxMotion> {
    let bytes = sandbox.read(path).map_err(|e| e.in_file(path))?;
    let folder = path.parent().unwrap_or(Path::new("."));
    let (rig, fps) = super::read_rig(&bytes, Some((sandbox, folder)), path).map_err(|e| e.in_file(path))?;
    let named = match animation {
        Some(a) => rig.animation(a).map_err(|e| e.in_file(path))?,
        None => rig.animations.first().ok_or_else(|| {
            Error::new("has no animation stack to use as a clip").kind(crate::ErrorKind::NotFound).in_file(path)
        })?,
    };
    let (start, end) = named.clip.time_range();
    let frame_time = 1.0 / fps;
    let frames = ((end - start) * fps).round().max(0.0) as usize + 1;
    let mut pose = Pose::rest(&rig.skeleton);
    let mut out = Vec::with_capacity(frames * rig.skeleton.len());
    let mut scaled = false;
    for f in 0..frames {
        let t = (start + f as f64 * frame_time).min(end);
        named.clip.sample(&rig.skeleton, t, &mut pose);
        for (j, local) in pose.local.iter().enumerate() {
            let rest = rig.skeleton.joint(j).rest.scale;
            scaled |= (local.scale - rest).abs().max_element() > 1e-9;
            out.push(crate::transform::Transform { scale: rest, ..*local });
        }
    }
    let clip = MocapClip::new(rig.skeleton.len(), frame_time, out).map_err(|e| e.in_file(path))?;
    let mut warnings = rig.warnings.clone();
    if scaled {
        warnings.push(format!(
            "animation '{}' scales joints; as motion for another rig its scales are dropped",
            named.name
        ));
    }
    debug_assert!(matches!(named.clip, Clip::Gltf(_)));
    Ok(FbxMotion { skeleton: rig.skeleton.clone(), clip, animation: named.name.clone(), frame_time, warnings })
}
