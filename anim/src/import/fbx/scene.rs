//! Loading an FBX file with ufbx: the load options (kinetrace's axes and unit, memory limits
//! tied to the sandbox's byte budget, no file access of ufbx's own) and what the loaded scene
//! says about the conversion.
//!
//! Axes and units are converted once, by ufbx, while loading: `target_axes` right-handed Y up
//! (kinetrace's convention, glTF's), `target_unit_meters` 1 and
//! [`SpaceConversion::ModifyGeometry`](ufbx::SpaceConversion), which scales and rotates
//! vertices, node translations and animation into the target space instead of putting a
//! conversion transform on the root node, so the joint tree is the file's own. Geometric
//! transforms (3ds Max's pivot offsets of the mesh below its node) are baked into the
//! vertices ([`GeometryTransformHandling::ModifyGeometry`](ufbx::GeometryTransformHandling)),
//! and the inherit modes that a translation-rotation-scale joint cannot express (Maya's
//! segment scale compensation, componentwise scale) are compensated by ufbx
//! ([`InheritModeHandling::Compensate`](ufbx::InheritModeHandling)), which adds helper nodes
//! only where compensation is impossible.

use ufbx::{
    AllocatorOpts, CoordinateAxes, GeometryTransformHandling, InheritModeHandling, LoadOpts, SceneRoot, SpaceConversion,
};

use crate::error::{Error, ErrorKind, Result};

/// The FBX binary signature: "Kaydara FBX Binary" padded with two spaces, then NUL.
pub const BINARY_MAGIC: &[u8] = b"Kaydara FBX Binary  \0";

/// Most memory ufbx may allocate for one scene, on top of the file itself: a declared count
/// the data cannot back fails at this limit instead of exhausting memory.
pub const MAX_SCENE_BYTES: u64 = 1 << 30;

/// Whether `bytes` look like an FBX file: the binary signature, or an ASCII FBX, whose
/// first non-blank line is a `; FBX` comment (every exporter writes one) or which starts
/// with the `FBXHeaderExtension:` node.
pub fn is_fbx(bytes: &[u8]) -> bool {
    if bytes.starts_with(BINARY_MAGIC) {
        return true;
    }
    let start = bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes);
    let text = &start[..start.len().min(256)];
    let first = text.iter().position(|b| !b.is_ascii_whitespace()).map_or(&[][..], |i| &text[i..]);
    first.starts_with(b"; FBX") || first.starts_with(b"FBXHeaderExtension:")
}

/// Loads FBX bytes. `budget` is the most memory ufbx may allocate for the scene (each of its
/// temporary and result allocators); the caller ties it to the sandbox's budget.
pub fn load_scene(bytes: &[u8], budget: u64) -> Result<SceneRoot> {
    if bytes.len() < BINARY_MAGIC.len() && !is_fbx(bytes) {
        return Err(Error::new(format!("not an FBX file: only {} bytes", bytes.len())).kind(ErrorKind::Syntax));
    }
    if !is_fbx(bytes) {
        return Err(Error::new(
            "not an FBX file: it starts with neither the binary signature \"Kaydara FBX Binary\" nor an ASCII \"; FBX\" header",
        )
        .kind(ErrorKind::Syntax));
    }
    let limit = usize::try_from(budget.min(MAX_SCENE_BYTES)).unwrap_or(usize::MAX);
    let allocator = || AllocatorOpts { memory_limit: limit, ..Default::default() };
    let opts = LoadOpts {
        temp_allocator: allocator(),
        result_allocator: allocator(),
        // External files (textures, caches) are read through the sandbox by the importer, not
        // by ufbx.
        load_external_files: false,
        ignore_missing_external_files: true,
        generate_missing_normals: true,
        // Deep node chains are recursion in some tools; ufbx itself is iterative, but a joint
        // tree deeper than this is not a character.
        node_depth_limit: 4096,
        target_axes: CoordinateAxes::right_handed_y_up(),
        target_unit_meters: 1.0,
        target_camera_axes: CoordinateAxes::right_handed_y_up(),
        space_conversion: SpaceConversion::ModifyGeometry,
        geometry_transform_handling: GeometryTransformHandling::ModifyGeometry,
        inherit_mode_handling: InheritModeHandling::Compensate,
        ..Default::default()
    };
    ufbx::load_memory(bytes, opts).map_err(|e| {
        let info = e.info();
        let what = if info.is_empty() { e.description.to_string() } else { format!("{} ({info})", e.description) };
        let kind = match e.type_ {
            ufbx::ErrorType::MemoryLimit | ufbx::ErrorType::AllocationLimit => ErrorKind::InvalidValue,
            _ => ErrorKind::Syntax,
        };
        Error::new(format!("not a readable FBX file: {what}")).kind(kind)
    })
}

/// What ufbx converted, in words, for reports and `inspect`: the file's up axis and unit
/// and that they became kinetrace's Y up, metres.
pub fn conversion(scene: &ufbx::Scene) -> String {
    let s = &scene.settings;
    let axis = |a: ufbx::CoordinateAxis| format!("{a:?}").replace("Positive", "+").replace("Negative", "-");
    format!(
        "FBX {} ({}{}): axes right {} up {} front {}, 1 unit = {} m; converted to Y up, metres (right-handed)",
        scene.metadata.version,
        if scene.metadata.ascii { "ASCII" } else { "binary" },
        if scene.metadata.creator.is_empty() { String::new() } else { format!(", by {}", scene.metadata.creator) },
        axis(s.axes.right),
        axis(s.axes.up),
        axis(s.axes.front),
        s.original_unit_meters,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn binary_and_ascii_fbx_are_told_by_content() {
        assert!(is_fbx(b"Kaydara FBX Binary  \0\x1a\0\xe8\x1c\0\0"));
        assert!(is_fbx(b"; FBX 7.4.0 project file\n; ----\n"));
        assert!(is_fbx(b"\xEF\xBB\xBF\n  ; FBX 6.1.0 project file\n"));
        assert!(!is_fbx(b"glTF\x02\0\0\0"));
        assert!(!is_fbx(b"Kaydara FBX Binary"));
        assert!(!is_fbx(b"HIERARCHY\nROOT Hips\n"));
    }

    #[test]
    fn wrong_magic_and_truncated_files_are_errors() {
        let e = load_scene(b"PK\x03\x04 not an fbx at all, a zip", 1 << 20).err().expect("an error");
        assert!(e.message.contains("not an FBX file"), "{e}");
        let e = load_scene(b"Kaydara", 1 << 20).err().expect("an error");
        assert!(e.message.contains("only 7 bytes"), "{e}");
        let mut truncated = BINARY_MAGIC.to_vec();
        truncated.extend_from_slice(&[0x1a, 0, 0xe8, 0x1c, 0, 0, 0xff, 0xff, 0xff, 0x7f, 4, 0]);
        let e = load_scene(&truncated, 1 << 20).err().expect("an error");
        assert!(e.message.contains("not a readable FBX file"), "{e}");
    }
}
