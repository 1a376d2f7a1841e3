//! A glTF's buffers as bytes: the GLB's `BIN` chunk, `data:` URIs and files, every URI read
//! through the job's [`Sandbox`].
//!
//! This replaces `gltf::import_buffers`, which follows `file://` URIs, absolute paths and
//! `..` wherever they lead (and so let a job read any file the process can).

use std::path::Path;

use crate::error::{Error, ErrorKind, Result};
use crate::import::Sandbox;

/// The bytes of every buffer of `doc`, in order, each at least `byteLength` long (padded to a
/// multiple of 4 as the `gltf` readers expect). Errors name the buffer's field
/// (`buffers[0].uri`, `buffers[0].byteLength`).
pub(crate) fn load_buffers(
    doc: &gltf::Document,
    mut blob: Option<Vec<u8>>,
    resources: Option<(&Sandbox, &Path)>,
) -> Result<Vec<gltf::buffer::Data>> {
    let no_folder = Sandbox::empty();
    let (sandbox, folder) = resources.unwrap_or((&no_folder, Path::new("")));
    let mut out = Vec::with_capacity(doc.buffers().len());
    for buffer in doc.buffers() {
        let i = buffer.index();
        let mut data = match buffer.source() {
            gltf::buffer::Source::Bin => blob.take().ok_or_else(|| {
                Error::field(
                    format!("buffers[{i}]"),
                    "has no uri, but the file has no binary chunk (or it is used twice)",
                )
                .kind(ErrorKind::Shape)
            })?,
            gltf::buffer::Source::Uri(uri) => {
                sandbox.read_uri(folder, uri).map_err(|e| e.under(format!("buffers[{i}].uri").as_str()))?
            }
        };
        if data.len() < buffer.length() {
            return Err(Error::field(
                format!("buffers[{i}].byteLength"),
                format!("is {} but the buffer's data has {} bytes", buffer.length(), data.len()),
            )
            .kind(ErrorKind::Mismatch));
        }
        while !data.len().is_multiple_of(4) {
            data.push(0);
        }
        out.push(gltf::buffer::Data(data));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use std::path::PathBuf;

    /// A one-buffer glTF with the given URI, as text and as a GLB (its JSON chunk).
    fn docs(uri: &str) -> [Vec<u8>; 2] {
        let json = serde_json::json!({
            "asset": {"version": "2.0"},
            "buffers": [{"uri": uri, "byteLength": 1}],
            "nodes": [{"name": "root"}], "scenes": [{"nodes": [0]}], "scene": 0
        })
        .to_string()
        .into_bytes();
        let glb = crate::import::uri::glb_of(&json);
        [json, glb]
    }

    fn folder(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("kinetrace-anim-buffers-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn buffer_uris_leaving_the_folder_are_refused_before_anything_is_read() {
        let dir = folder("escape");
        let outside = folder("escape-outside");
        std::fs::write(outside.join("secret.bin"), [7u8; 64]).unwrap();
        std::os::unix::fs::symlink(outside.join("secret.bin"), dir.join("link.bin")).unwrap();
        for (uri, why) in [
            ("/etc/passwd", "is an absolute path"),
            ("/proc/self/environ", "is an absolute path"),
            ("../../x", "leaves its folder"),
            ("file:///etc/passwd", "is a URL"),
            ("link.bin", "is outside the job's folder"),
        ] {
            // A text glTF named `.glb` and a real GLB: the content decides, not the name.
            for (k, bytes) in docs(uri).iter().enumerate() {
                let path = dir.join(format!("rig{k}.glb"));
                std::fs::write(&path, bytes).unwrap();
                let err = crate::import::gltf::load_gltf_rig(&path).unwrap_err();
                let text = err.to_string();
                assert_eq!(err.field.to_string(), "buffers[0].uri", "{text}");
                assert!(text.contains(why) && text.contains(uri), "{uri}: {text}");
                // Nothing about the target leaks: no size, no "expected ... bytes".
                assert!(!text.contains("bytes"), "{text}");
            }
        }
        std::fs::write(dir.join("ok.bin"), [0u8; 4]).unwrap();
        for bytes in docs("ok.bin") {
            std::fs::write(dir.join("ok.gltf"), bytes).unwrap();
            crate::import::gltf::load_gltf_rig(&dir.join("ok.gltf")).unwrap();
        }
        let [short, _] = docs("data:application/octet-stream;base64,");
        let err = crate::import::gltf::load_gltf_bytes(&short, None, std::path::Path::new("m.gltf")).unwrap_err();
        assert_eq!(err.field.to_string(), "buffers[0].byteLength", "{err}");
        let _ = std::fs::remove_dir_all(&dir);
        let _ = std::fs::remove_dir_all(&outside);
    }
}
