//! FBX rigs (binary and ASCII, FBX 6 and 7) through `ufbx`, the Rust bindings of the ufbx C
//! library: the node tree as the skeleton (`skeleton`), every mesh instance split by
//! material (`mesh`) with its skin clusters (`skin`) and blend shapes (`blend`), materials
//! and textures (`material`), cameras (`camera`) and the animation stacks as embedded clips
//! (`anim`). Axes and units become kinetrace's (Y up, metres) once, as ufbx loads the file
//! (`scene`); [`Rig::warnings`] says what the file had.
//!
//! ufbx reads from memory: the file is read through the sandbox (its size counts against the
//! budget), ufbx opens no file of its own, and its allocations are limited to what is left of
//! the budget (at most [`scene::MAX_SCENE_BYTES`]), so a declared count the data cannot back
//! fails with an error instead of exhausting memory. Every index ufbx hands over is checked
//! again where it is used.

pub mod anim;
mod blend;
mod camera;
mod material;
pub mod mesh;
pub mod motion;
pub mod scene;
mod skeleton;
pub mod skin;

use std::path::Path;

pub use motion::{FbxMotion, load_fbx_motion};
pub use scene::is_fbx;

use crate::error::{Error, Result};
use crate::import::Sandbox;
use crate::import::sandbox::DEFAULT_MAX_BYTES;
use crate::rig::{Rig, RigSource};

/// Loads an FBX file as a rig; textures may be read only from the file's own folder.
pub fn load_fbx_rig(path: &Path) -> Result<Rig> {
    let sandbox = Sandbox::of_file(path).map_err(|e| e.in_file(path))?;
    load_fbx_rig_in(path, &sandbox)
}

/// Loads an FBX file that is inside `sandbox`; external textures are read through it,
/// relative to the file's folder, and every byte (embedded textures too) counts against its
/// budget.
pub fn load_fbx_rig_in(path: &Path, sandbox: &Sandbox) -> Result<Rig> {
    let bytes = sandbox.read(path).map_err(|e| e.in_file(path))?;
    let folder = path.parent().unwrap_or(Path::new("."));
    load_fbx_bytes(&bytes, Some((sandbox, folder)), path).map_err(|e| e.in_file(path))
}

/// Loads an FBX from memory. `resources` is where external textures may be read (the
/// sandbox and the FBX's folder); with `None` only embedded ones are used. `name` names the
/// rig (its file stem).
pub fn load_fbx_bytes(bytes: &[u8], resources: Option<(&Sandbox, &Path)>, name: &Path) -> Result<Rig> {
    read_rig(bytes, resources, name).map(|(rig, _)| rig)
}

/// The external texture files an FBX would read, relative to its folder (what an upload of
/// the FBX may bring along; see `material`). Fails when the bytes are not a readable FBX.
pub fn external_texture_files(bytes: &[u8]) -> Result<Vec<String>> {
    let scene = scene::load_scene(bytes, DEFAULT_MAX_BYTES)?;
    Ok(material::external_texture_files(&scene))
}

/// The rig and the frame rate its stacks were sampled at.
fn read_rig(bytes: &[u8], resources: Option<(&Sandbox, &Path)>, name: &Path) -> Result<(Rig, f64)> {
    let budget = resources.map_or(DEFAULT_MAX_BYTES, |(s, _)| s.remaining_bytes());
    let scene = scene::load_scene(bytes, budget)?;
    let mut warnings = vec![scene::conversion(&scene)];
    for w in scene.metadata.warnings.iter() {
        warnings.push(format!("ufbx: {}", w.description));
    }
    let tree = skeleton::read_nodes(&scene)?;
    let (materials, material_of) = material::read_materials(&scene, resources, &mut warnings)?;
    let read = mesh::read_meshes(&scene, &tree, &material_of, &mut warnings)?;
    let animations = anim::read_stacks(&scene, &tree, &read)?;
    let cameras = camera::read_cameras(&scene, &tree);
    let meshes = read.into_iter().map(|m| m.mesh).collect::<Vec<_>>();
    if meshes.is_empty() && tree.skeleton.is_empty() {
        return Err(Error::new("has no nodes: nothing to pose or render"));
    }
    let rig_name = name.file_stem().map_or("fbx".into(), |s| s.to_string_lossy().into_owned());
    let rig = Rig {
        name: rig_name,
        source: RigSource::Fbx,
        skeleton: tree.skeleton,
        meshes,
        animations,
        cameras,
        materials,
        warnings,
    };
    Ok((rig, anim::frame_rate(&scene)))
}

#[cfg(test)]
mod tests;
