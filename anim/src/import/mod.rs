//! Importers: rig files (glTF 2.0, Biovision BVH, the JSON rig description) into the
//! format-neutral [`Rig`] of the core modules. Nothing below `import` knows a file format
//! except the clip readers of `mocap` (BVH motion) and `clip::keyframes` (JSON curves).

pub mod bvh;
pub mod capsule;
pub mod gltf;
pub mod json_rig;
pub mod sandbox;
pub mod uri;

pub use sandbox::Sandbox;

use std::path::Path;

use crate::error::Result;
use crate::mocap::BvhOptions;
use crate::rig::{Rig, RigSource};

/// Loads a rig from a glTF, BVH or JSON rig file (chosen by its extension); a glTF's
/// buffers and images may come only from the file's own folder.
pub fn load_rig(path: &Path) -> Result<Rig> {
    let sandbox = Sandbox::of_file(path).map_err(|e| e.in_file(path))?;
    load_rig_in(path, &sandbox)
}

/// Loads a rig file that is inside `sandbox` (the caller resolved it there, see
/// [`Sandbox::check`]); a glTF's external buffers and images are read through it.
pub fn load_rig_in(path: &Path, sandbox: &Sandbox) -> Result<Rig> {
    match RigSource::from_path(path)? {
        RigSource::Gltf => gltf::load_gltf_rig_in(path, sandbox),
        RigSource::Json => json_rig::load_json_rig(path),
        RigSource::Bvh => bvh::load_bvh_rig(path, &BvhOptions::default()),
    }
}
