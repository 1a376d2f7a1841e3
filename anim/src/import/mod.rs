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

/// Loads a rig from a glTF, FBX, USD, BVH or JSON rig file (see [`rig_format`]); a glTF's
/// buffers and images may come only from the file's own folder.
pub fn load_rig(path: &Path) -> Result<Rig> {
    let sandbox = Sandbox::of_file(path).map_err(|e| e.in_file(path))?;
    load_rig_in(path, &sandbox)
}

/// Loads a rig file that is inside `sandbox` (the caller resolved it there, see
/// [`Sandbox::check`]); a glTF's external buffers and images, a USD file's layers and
/// textures, an FBX's external textures are read through it. The format is
/// [`rig_format`]'s.
pub fn load_rig_in(path: &Path, sandbox: &Sandbox) -> Result<Rig> {
    let format = if sandbox.check(path).is_ok() { rig_format(path)? } else { RigSource::from_path(path)? };
    match format {
        RigSource::Gltf => gltf::load_gltf_rig_in(path, sandbox),
        RigSource::Fbx => fbx::load_fbx_rig_in(path, sandbox),
        RigSource::Json => json_rig::load_json_rig(path),
        RigSource::Bvh => bvh::load_bvh_rig(path, &BvhOptions::default()),
        // A .usd* name whose content is not USD: the USD loader says what it is not.
        RigSource::Usd => usd::load_usd_rig_in(path, sandbox),
    }
}

/// The format of the rig file at `path`: by its content where its first bytes say it
/// unambiguously (a GLB's `glTF`, FBX's binary magic or ASCII header, `#usda 1.0`,
/// `PXR-USDC`, a zip whose first entry is a USD layer, a BVH's `HIERARCHY`), whatever the
/// file is called; otherwise (JSON: a glTF or a JSON rig) by its extension. So `Fox.bin`
/// holding an FBX loads as FBX, and a file called `.fbx` that is really a GLB loads as glTF.
pub fn rig_format(path: &Path) -> Result<RigSource> {
    Ok(match head_of(path).as_deref().and_then(sniff) {
        Some(format) => format,
        None => RigSource::from_path(path)?,
    })
}

/// The format of a rig file by its first bytes, when they decide it.
fn sniff(head: &[u8]) -> Option<RigSource> {
    if uri::is_glb(head) {
        return Some(RigSource::Gltf);
    }
    if fbx::is_fbx(head) {
        return Some(RigSource::Fbx);
    }
    if usd::UsdEncoding::sniff(head).is_some() {
        return Some(RigSource::Usd);
    }
    let text = head.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(head);
    let first = text.iter().position(|b| !b.is_ascii_whitespace()).map_or(&[][..], |i| &text[i..]);
    first.starts_with(b"HIERARCHY").then_some(RigSource::Bvh)
}

/// The first 512 bytes of the file (fewer when it is shorter); `None` when it cannot be read
/// (the loader then says why).
fn head_of(path: &Path) -> Option<Vec<u8>> {
    use std::io::Read;
    let mut head = Vec::with_capacity(512);
    std::fs::File::open(path).ok()?.take(512).read_to_end(&mut head).ok()?;
    Some(head)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unambiguous_content_decides_the_format_whatever_the_name() {
        let dir = tempfile::tempdir().unwrap();
        let cases: [(&str, &[u8], RigSource); 7] = [
            ("fox.bin", b"Kaydara FBX Binary  \x00\x1a\x00", RigSource::Fbx),
            ("fox.glb", b"; FBX 7.4.0 project file\nFBXHeaderExtension:  {", RigSource::Fbx),
            ("fox.fbx", b"glTF\x02\x00\x00\x00", RigSource::Gltf),
            ("walk.txt", b"\xEF\xBB\xBF\r\n  HIERARCHY\nROOT Hips", RigSource::Bvh),
            ("stage.dat", b"#usda 1.0\n", RigSource::Usd),
            ("rig.json", b"{\"asset\": {}}", RigSource::Json),
            ("scene.gltf", b"{\"asset\": {}}", RigSource::Gltf),
        ];
        for (name, bytes, want) in cases {
            let path = dir.path().join(name);
            std::fs::write(&path, bytes).unwrap();
            assert_eq!(rig_format(&path).unwrap(), want, "{name}");
        }
        let path = dir.path().join("notes.txt");
        std::fs::write(&path, b"{}").unwrap();
        assert!(rig_format(&path).unwrap_err().to_string().contains("unknown rig format"));
    }
}
