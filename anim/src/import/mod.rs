//! Importers: rig files (glTF 2.0, Biovision BVH, the JSON rig description) into the
//! format-neutral [`Rig`] of the core modules. Nothing below `import` knows a file format
//! except the clip readers of `mocap` (BVH motion) and `clip::keyframes` (JSON curves).

pub mod bvh;
pub mod capsule;
pub mod gltf;
pub mod json_rig;

use std::path::Path;

use crate::error::Result;
use crate::mocap::BvhOptions;
use crate::rig::{Rig, RigSource};

/// Loads a rig from a glTF, BVH or JSON rig file (chosen by its extension).
pub fn load_rig(path: &Path) -> Result<Rig> {
    match RigSource::from_path(path)? {
        RigSource::Gltf => gltf::load_gltf_rig(path),
        RigSource::Json => json_rig::load_json_rig(path),
        RigSource::Bvh => bvh::load_bvh_rig(path, &BvhOptions::default()),
    }
}
