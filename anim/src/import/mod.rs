//! Importers: rig files (glTF 2.0, FBX, USD, Biovision BVH, the JSON rig description) into the
//! format-neutral [`Rig`] of the core modules. Nothing below `import` knows a file format
//! except the clip readers of `mocap` (BVH motion) and `clip::keyframes` (JSON curves).

pub mod bvh;
pub mod capsule;
pub mod fbx;
pub mod gltf;
pub mod json_rig;
pub mod sandbox;
pub mod uri;
pub mod usd;

pub use sandbox::Sandbox;

use std::path::Path;

use crate::error::Result;
use crate::mocap::BvhOptions;
use crate::rig::{Rig, RigSource};

/// Loads a rig from a glTF, FBX, BVH or JSON rig file (chosen by its extension); a glTF's
/// buffers and images may come only from the file's own folder.
pub fn load_rig(path: &Path) -> Result<Rig> {
    let sandbox = Sandbox::of_file(path).map_err(|e| e.in_file(path))?;
    load_rig_in(path, &sandbox)
}

/// Loads a rig file that is inside `sandbox` (the caller resolved it there, see
/// [`Sandbox::check`]); a glTF's external buffers and images, a USD file's layers and
/// textures are read through it. A USD file is recognised by its content (`#usda 1.0`,
/// `PXR-USDC`, a zip whose first entry is a USD layer) whatever its extension; other files by
/// their extension.
pub fn load_rig_in(path: &Path, sandbox: &Sandbox) -> Result<Rig> {
    if sandbox.check(path).is_ok() && usd_content(path).is_some() {
        return usd::load_usd_rig_in(path, sandbox);
    }
    match RigSource::from_path(path)? {
        RigSource::Gltf => gltf::load_gltf_rig_in(path, sandbox),
        RigSource::Fbx => fbx::load_fbx_rig_in(path, sandbox),
        RigSource::Json => json_rig::load_json_rig(path),
        RigSource::Bvh => bvh::load_bvh_rig(path, &BvhOptions::default()),
        // A .usd* name whose content is not USD: the USD loader says what it is not.
        RigSource::Usd => usd::load_usd_rig_in(path, sandbox),
    }
}

/// The USD encoding of the file at `path` by its first bytes, if it is one.
pub fn usd_content(path: &Path) -> Option<usd::UsdEncoding> {
    use std::io::Read;
    let mut head = [0u8; 512];
    let mut f = std::fs::File::open(path).ok()?;
    let mut n = 0;
    while n < head.len() {
        match f.read(&mut head[n..]) {
            Ok(0) | Err(_) => break,
            Ok(k) => n += k,
        }
    }
    usd::UsdEncoding::sniff(&head[..n])
}
