//! A rig: a skeleton, the meshes skinned to it, and the clips its file carries (loaded by
//! [`crate::import`]).

use std::path::Path;

use crate::camera::RigCamera;
use crate::clip::Clip;
use crate::error::{Error, Result};
use crate::material::MaterialLibrary;
use crate::mesh::SkinnedMesh;
use crate::skeleton::Skeleton;

/// Which kind of file a rig came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RigSource {
    /// A glTF 2.0 file (`.gltf` or `.glb`).
    Gltf,
    /// A BVH motion-capture file: its skeleton with a generated capsule skin.
    Bvh,
    /// A kinetrace JSON rig (see `import::json_rig`).
    Json,
    /// An FBX file, binary or ASCII (see `import::fbx`).
    Fbx,
    /// A USD stage (`.usd`, `.usda`, `.usdc`, `.usdz`; see `import::usd`).
    Usd,
}

impl RigSource {
    /// The kind of rig file, from its extension.
    pub fn from_path(path: &Path) -> Result<RigSource> {
        let ext = path.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase());
        match ext.as_deref() {
            Some("gltf" | "glb") => Ok(RigSource::Gltf),
            Some("bvh") => Ok(RigSource::Bvh),
            Some("json") => Ok(RigSource::Json),
            Some("fbx") => Ok(RigSource::Fbx),
            Some("usd" | "usda" | "usdc" | "usdz") => Ok(RigSource::Usd),
            _ => Err(Error::new(
                "unknown rig format: expected a .gltf, .glb, .fbx, .bvh, .json or .usd/.usda/.usdc/.usdz file",
            )
            .kind(crate::ErrorKind::Unsupported)
            .in_file(path)),
        }
    }
}

/// A clip stored in the rig's own file (a glTF animation, an FBX animation stack, a BVH's motion).
#[derive(Debug, Clone)]
pub struct NamedClip {
    /// The clip's name: a glTF animation's `name` (else `animation_<index>`), a BVH file's stem.
    pub name: String,
    /// The clip, bound to the rig's skeleton.
    pub clip: Clip,
}

/// A skeleton with skinned meshes.
#[derive(Debug, Clone)]
pub struct Rig {
    /// The rig's name (a glTF or BVH file's stem, a JSON rig's `name`), for messages and reports.
    pub name: String,
    /// Which kind of file it came from.
    pub source: RigSource,
    /// The joints and their rest pose.
    pub skeleton: Skeleton,
    /// Meshes skinned to the skeleton; a BVH or JSON rig has one generated capsule skin.
    pub meshes: Vec<SkinnedMesh>,
    /// Clips the rig's file carries, in file order (empty when it has none).
    pub animations: Vec<NamedClip>,
    /// Cameras on nodes of the skeleton (glTF rigs; empty for the others).
    pub cameras: Vec<RigCamera>,
    /// Materials, textures and decoded images of glTF rigs (empty for the others); meshes
    /// refer to them by [`SkinnedMesh::material`](crate::SkinnedMesh::material).
    pub materials: MaterialLibrary,
    /// Things that were wrong but recoverable (renormalised weights, ...), for the report.
    pub warnings: Vec<String>,
}

impl Rig {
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
        ))
        .kind(crate::ErrorKind::NotFound))
    }

    /// The clip to use when none is named: the first embedded one, or the rest pose.
    pub fn default_clip(&self) -> Clip {
        self.animations.first().map_or(Clip::Rest, |c| c.clip.clone())
    }

    /// The camera named `name`: a camera's own name or the name of its node (its own name
    /// first). The error lists the rig's cameras.
    pub fn camera(&self, name: &str) -> Result<&RigCamera> {
        if let Some(c) = self.cameras.iter().find(|c| c.name.as_deref() == Some(name)) {
            return Ok(c);
        }
        if let Some(c) = self.cameras.iter().find(|c| c.node == name) {
            return Ok(c);
        }
        let names: Vec<String> = self.cameras.iter().map(RigCamera::label).collect();
        Err(Error::new(format!(
            "rig '{}' has no camera '{name}' (it has {})",
            self.name,
            if names.is_empty() { "none".to_string() } else { names.join(", ") }
        ))
        .kind(crate::ErrorKind::NotFound))
    }
}
