//! A rig: a skeleton, the meshes skinned to it, and the clips its file carries.

use std::path::Path;

use glam::DVec3;

use crate::capsule::{Bone, CapsuleOptions, capsule_mesh};
use crate::clip::Clip;
use crate::error::{Error, Result};
use crate::mesh::SkinnedMesh;
use crate::mocap::{BvhOptions, load_bvh};
use crate::skeleton::Skeleton;

/// Which kind of file a rig came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RigSource {
    Gltf,
    Bvh,
    Json,
}

impl RigSource {
    /// The kind of rig file, from its extension.
    pub fn from_path(path: &Path) -> Result<RigSource> {
        let ext = path.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase());
        match ext.as_deref() {
            Some("gltf" | "glb") => Ok(RigSource::Gltf),
            Some("bvh") => Ok(RigSource::Bvh),
            Some("json") => Ok(RigSource::Json),
            _ => Err(Error::new("unknown rig format: expected a .gltf, .glb, .bvh or .json file").in_file(path)),
        }
    }
}

/// A clip stored in the rig's own file (a glTF animation, a BVH's motion).
#[derive(Debug, Clone)]
pub struct NamedClip {
    pub name: String,
    pub clip: Clip,
}

/// A skeleton with skinned meshes.
#[derive(Debug, Clone)]
pub struct Rig {
    pub name: String,
    pub source: RigSource,
    pub skeleton: Skeleton,
    pub meshes: Vec<SkinnedMesh>,
    pub animations: Vec<NamedClip>,
    /// Cameras on nodes of the skeleton (glTF rigs; empty for the others).
    pub cameras: Vec<crate::gltf_camera::RigCamera>,
    /// Materials, textures and decoded images of glTF rigs (empty for the others); meshes
    /// refer to them by [`SkinnedMesh::material`](crate::SkinnedMesh::material).
    pub materials: crate::gltf_material::MaterialLibrary,
    /// Things that were wrong but recoverable (renormalised weights, ...), for the report.
    pub warnings: Vec<String>,
}

impl Rig {
    /// Loads a rig from a glTF, BVH or JSON rig file.
    pub fn load(path: &Path) -> Result<Rig> {
        match RigSource::from_path(path)? {
            RigSource::Gltf => crate::gltf_rig::load_gltf_rig(path),
            RigSource::Json => crate::rig_json::load_json_rig(path),
            RigSource::Bvh => load_bvh_rig(path, &BvhOptions::default()),
        }
    }

    /// Finds an embedded clip by name or by index (`"0"`, `"1"`, ...).
    pub fn animation(&self, selector: &str) -> Result<&NamedClip> {
        if let Some(c) = self.animations.iter().find(|c| c.name == selector) {
            return Ok(c);
        }
        if let Some(c) = selector.parse::<usize>().ok().and_then(|i| self.animations.get(i)) {
            return Ok(c);
        }
        let names: Vec<String> =
            self.animations.iter().enumerate().map(|(i, c)| format!("{i}: '{}'", c.name)).collect();
        Err(Error::new(format!(
            "rig '{}' has no animation '{selector}' (it has {})",
            self.name,
            if names.is_empty() { "none".to_string() } else { names.join(", ") }
        )))
    }

    /// The clip to use when none is named: the first embedded one, or the rest pose.
    pub fn default_clip(&self) -> Clip {
        self.animations.first().map_or(Clip::Rest, |c| c.clip.clone())
    }
}

/// A BVH file as a rig: its skeleton, a generated capsule skin, and its motion as the
/// embedded clip.
pub fn load_bvh_rig(path: &Path, options: &BvhOptions) -> Result<Rig> {
    let bvh = load_bvh(path, options)?;
    let skeleton = bvh.skeleton;
    let mesh = auto_capsules(&skeleton);
    let name = path.file_stem().map_or("bvh".into(), |s| s.to_string_lossy().into_owned());
    Ok(Rig {
        name: name.clone(),
        source: RigSource::Bvh,
        meshes: vec![mesh],
        animations: vec![NamedClip { name, clip: Clip::Mocap(bvh.clip) }],
        skeleton,
        cameras: Vec::new(),
        materials: Default::default(),
        warnings: Vec::new(),
    })
}

/// Capsules from every joint to each of its children, with radii proportional to the bone
/// and bounded by the skeleton's size (so fingers stay thin and a long spine is not fat).
///
/// The capsules are rigid (`blend` 0): each follows its bone, and the two capsules meeting
/// at a joint overlap in their caps at any angle, the classic stick figure of mocap tools.
/// This skin exists to show and check the *motion*; a blended one would add LBS artifacts
/// of its own (on a CMU walk a collarbone cap blended 50/50 with the upper arm kept 50% of
/// its volume), which the checks would then report against the clip.
pub fn auto_capsules(skeleton: &Skeleton) -> SkinnedMesh {
    let longest = skeleton
        .joints()
        .iter()
        .filter(|j| j.parent.is_some())
        .map(|j| j.rest.translation.length())
        .fold(0.0, f64::max);
    let mut bones = Vec::new();
    for (i, joint) in skeleton.joints().iter().enumerate() {
        if let Some(p) = joint.parent {
            let end: DVec3 = joint.rest.translation;
            let len = end.length();
            if len > 1e-9 {
                bones.push(Bone {
                    joint: p,
                    end,
                    radius: (0.18 * len).min(0.12 * longest).max(1e-6),
                    end_joint: Some(i),
                });
            }
        }
    }
    capsule_mesh("capsules", skeleton, &bones, &CapsuleOptions { blend: 0.0, ..CapsuleOptions::default() })
}
