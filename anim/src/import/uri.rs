//! The rule that keeps a file reference inside its folder, and the external URIs of a glTF
//! document (text or binary), found by content rather than by file name.
//!
//! A glTF names its buffers and images by URI reference (glTF 2.0 §3.3, RFC 3986): kinetrace
//! takes `data:` URIs and relative paths below the glTF's own folder, nothing else. The
//! service checks uploads with [`document_uris`], the pipeline lists and hashes a job's files
//! with it, and the loader reads through [`crate::import::Sandbox`], which applies
//! [`uri_path`]; so the three agree on every URI.

use std::borrow::Cow;
use std::path::{Component, Path};

use crate::error::{Error, ErrorKind, Result};

/// A glTF URI that cannot be used, and why.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UriProblem {
    /// The field naming it: `buffers[0].uri`.
    pub field: String,
    /// The URI as written.
    pub uri: String,
    /// Why it cannot be used, as the error message words it (`is an absolute path`).
    pub reason: &'static str,
}

/// A glTF's usable external URIs as (field, percent-decoded relative path), and its unusable
/// ones.
pub type GltfUris = (Vec<(String, String)>, Vec<UriProblem>);

/// The reason given for a URI whose percent-decoding is not UTF-8.
pub const NOT_UTF8: &str = "is not valid UTF-8 once decoded";

/// The reason given for a URI with a scheme (`file:`, `https:`).
pub const IS_URL: &str = "is a URL";

/// Whether `bytes` is a binary glTF (the `glTF` magic, glTF 2.0 §4.4.2).
pub fn is_glb(bytes: &[u8]) -> bool {
    bytes.starts_with(b"glTF")
}

/// The JSON of a glTF document judged by its content, whatever the file is called: a GLB's
/// JSON chunk, or a JSON object with an `asset` object (required by glTF 2.0 §5.1). `None`
/// for anything else (a clip, a JSON rig, an image). A GLB whose chunks cannot be read is an
/// error: it claims to be glTF.
pub fn gltf_json(bytes: &[u8]) -> Result<Option<Cow<'_, [u8]>>> {
    if is_glb(bytes) {
        return match gltf::Glb::from_slice(bytes) {
            Ok(glb) => Ok(Some(glb.json)),
            Err(e) => Err(Error::new(format!("not a valid binary glTF (GLB): {e}")).kind(ErrorKind::Syntax)),
        };
    }
    let first = bytes.iter().find(|b| !b.is_ascii_whitespace());
    if first != Some(&b'{') {
        return Ok(None);
    }
    // Only the top level's keys are needed; `IgnoredAny` skips the rest without building it.
    #[derive(serde::Deserialize)]
    struct Top {
        asset: Option<serde::de::IgnoredAny>,
    }
    match serde_json::from_slice::<Top>(bytes) {
        Ok(Top { asset: Some(_) }) => Ok(Some(Cow::Borrowed(bytes))),
        _ => Ok(None),
    }
}

/// The external URIs of `bytes` when it is a glTF document by content ([`gltf_json`]),
/// `None` when it is not one.
pub fn document_uris(bytes: &[u8]) -> Result<Option<GltfUris>> {
    match gltf_json(bytes)? {
        Some(json) => gltf_uri_list(&json).map(Some),
        None => Ok(None),
    }
}

/// Every external URI of a glTF JSON document's buffers and images, percent-decoded, with
/// the field naming each; and every URI that cannot be used, each with its reason, so a
/// caller can report all of them at once. `data:` URIs are skipped (they are no file).
/// `Err` only when the document is not JSON.
pub fn gltf_uri_list(json: &[u8]) -> Result<GltfUris> {
    let doc: serde_json::Value = serde_json::from_slice(json)
        .map_err(|e| Error::new(format!("not valid glTF JSON: {e}")).kind(ErrorKind::Syntax).with_source(e))?;
    let (mut out, mut problems) = (Vec::new(), Vec::new());
    for kind in ["buffers", "images"] {
        let Some(items) = doc.get(kind).and_then(|v| v.as_array()) else { continue };
        for (i, item) in items.iter().enumerate() {
            let Some(uri) = item.get("uri").and_then(|u| u.as_str()) else { continue };
            if uri.starts_with("data:") {
                continue;
            }
            let field = format!("{kind}[{i}].uri");
            match uri_path(uri) {
                Ok(path) => out.push((field, path)),
                Err(reason) => problems.push(UriProblem { field, uri: uri.to_string(), reason }),
            }
        }
    }
    Ok((out, problems))
}

/// The relative path a non-`data:` glTF URI names, percent-decoded (RFC 3986 §2.1), or why
/// it names none that may be read: a scheme (`file:`, `https:`), an absolute path, a drive
/// letter, a `..`, a backslash, a NUL.
pub fn uri_path(uri: &str) -> std::result::Result<String, &'static str> {
    // A scheme: letters, then ':' before any '/' (a one-letter "scheme" is a drive letter,
    // which `escape_reason` words).
    if let Some(colon) = uri.find(':')
        && colon > 1
        && !uri[..colon].contains('/')
    {
        return Err(IS_URL);
    }
    let decoded = percent_encoding::percent_decode_str(uri).decode_utf8().map_err(|_| NOT_UTF8)?.into_owned();
    match escape_reason(&decoded) {
        Some(why) => Err(why),
        None if !is_contained(Path::new(&decoded)) => Err("contains ':'"),
        None => Ok(decoded),
    }
}

/// Why a relative path would leave the folder it is relative to (or cannot be a file name
/// there), or `None` when it stays below it: empty, a backslash, a NUL, a drive letter, a
/// root, or a `..`. The rule that keeps a job inside its own folder (the service's uploads,
/// a glTF's resources).
pub fn escape_reason(path: &str) -> Option<&'static str> {
    if path.is_empty() {
        return Some("is empty");
    }
    if path.contains('\\') {
        return Some("contains a backslash (use '/')");
    }
    if path.contains('\0') {
        return Some("contains a NUL character");
    }
    let bytes = path.as_bytes();
    if bytes.len() >= 2 && bytes[1] == b':' && bytes[0].is_ascii_alphabetic() {
        return Some("is an absolute path (a drive letter)");
    }
    for c in Path::new(path).components() {
        match c {
            Component::RootDir | Component::Prefix(_) => return Some("is an absolute path"),
            Component::ParentDir => return Some("leaves its folder ('..')"),
            Component::CurDir | Component::Normal(_) => {}
        }
    }
    None
}

/// A relative path that stays below its folder: no root, no prefix, no `..`, no URI scheme.
pub fn is_contained(p: &Path) -> bool {
    let text = p.to_string_lossy();
    if text.contains(':') || text.starts_with('\\') {
        return false;
    }
    p.components().all(|c| matches!(c, Component::Normal(_) | Component::CurDir))
}

/// `json` as a GLB: the header, then one JSON chunk padded to 4 bytes (for tests).
#[cfg(test)]
pub(crate) fn glb_of(json: &[u8]) -> Vec<u8> {
    let mut chunk = json.to_vec();
    while !chunk.len().is_multiple_of(4) {
        chunk.push(b' ');
    }
    let mut glb = b"glTF".to_vec();
    glb.extend(2u32.to_le_bytes());
    glb.extend((12 + 8 + chunk.len() as u32).to_le_bytes());
    glb.extend((chunk.len() as u32).to_le_bytes());
    glb.extend(b"JSON");
    glb.extend(&chunk);
    glb
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uris_are_decoded_and_escapes_refused_with_their_reason() {
        let doc = br#"{"asset":{"version":"2.0"},
                      "buffers":[{"uri":"../../etc/passwd"},{"uri":"ok%20a.bin"},{"uri":"data:x;base64,AA"}],
                      "images":[{"uri":"/etc/shadow"},{"uri":"https://x/y.png"},{"uri":"C:/t.png"},{"uri":"%FF.png"},
                                {"uri":"file:///etc/passwd"},{"uri":"/proc/self/environ"}]}"#;
        let (ok, problems) = gltf_uri_list(doc).unwrap();
        assert_eq!(ok, [("buffers[1].uri".to_string(), "ok a.bin".to_string())]);
        let got: Vec<(&str, &str)> = problems.iter().map(|p| (p.field.as_str(), p.reason)).collect();
        assert_eq!(
            got,
            [
                ("buffers[0].uri", "leaves its folder ('..')"),
                ("images[0].uri", "is an absolute path"),
                ("images[1].uri", IS_URL),
                ("images[2].uri", "is an absolute path (a drive letter)"),
                ("images[3].uri", NOT_UTF8),
                ("images[4].uri", IS_URL),
                ("images[5].uri", "is an absolute path"),
            ]
        );
        for (bad, why) in
            [("", "is empty"), ("a\\b", "contains a backslash (use '/')"), ("a/../../b", "leaves its folder ('..')")]
        {
            assert_eq!(escape_reason(bad), Some(why), "{bad}");
        }
        for good in ["a.json", "rigs/a.gltf", "./a//b.bin"] {
            assert_eq!(escape_reason(good), None, "{good}");
        }
        assert!(gltf_uri_list(b"{").unwrap_err().message.contains("not valid glTF JSON"));
    }

    #[test]
    fn a_gltf_is_known_by_its_content_not_its_name() {
        let json = br#"{"asset":{"version":"2.0"},"buffers":[{"uri":"/etc/passwd","byteLength":1}]}"#;
        let glb = glb_of(json);
        for bytes in [&json[..], &glb[..]] {
            let (ok, problems) = document_uris(bytes).unwrap().expect("a glTF");
            assert!(ok.is_empty());
            assert_eq!((problems[0].field.as_str(), problems[0].reason), ("buffers[0].uri", "is an absolute path"));
        }
        // A clip, a JSON rig, an image: no glTF, nothing to list.
        for other in [&br#"{"channels": []}"#[..], &b"\x89PNG\r\n"[..], &b"HIERARCHY\nROOT x"[..]] {
            assert!(document_uris(other).unwrap().is_none());
        }
        let err = document_uris(b"glTF\x02\0\0\0\xff\xff\xff\xff").unwrap_err();
        assert!(err.message.contains("not a valid binary glTF"), "{err}");
    }
}
