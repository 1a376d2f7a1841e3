//! The files a job refers to, and the rule that keeps a job inside its own upload: every
//! path is relative, with no `..`, no root, no drive and no backslash. `kinetrace submit`
//! uses the same list to know what to send, the service to check what it was sent.

use std::path::{Component, Path};

use jobs::JobSpec;
use jobs::spec::{ClipSpec, EnvironmentSpec};

/// A file named by the job: the field that names it and the path it gives.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Reference {
    pub field: String,
    pub path: String,
}

/// Every file the job document itself names (rig, clip files, environment map).
pub fn job_references(spec: &JobSpec) -> Vec<Reference> {
    let mut out = vec![Reference { field: "rig.path".into(), path: spec.rig.path.clone() }];
    clip_references(&spec.clip, "clip", &mut out);
    if let EnvironmentSpec::Map(m) = &spec.render.environment {
        out.push(Reference { field: "render.environment.path".into(), path: m.path.clone() });
    }
    out
}

fn clip_references(clip: &ClipSpec, field: &str, out: &mut Vec<Reference>) {
    match clip {
        ClipSpec::Keyframes(k) => {
            if let Some(p) = &k.path {
                out.push(Reference { field: format!("{field}.path"), path: p.clone() });
            }
        }
        ClipSpec::Bvh(b) => out.push(Reference { field: format!("{field}.path"), path: b.path.clone() }),
        ClipSpec::Ik(ik) => {
            if let Some(base) = ik.base.as_deref() {
                clip_references(base, &format!("{field}.base"), out);
            }
        }
        ClipSpec::Embedded(_) | ClipSpec::Rest(_) => {}
    }
}

/// Why a path would leave the upload, or `None` when it stays inside. `path` is relative to
/// the upload's root.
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
            Component::ParentDir => return Some("leaves the upload ('..')"),
            Component::CurDir | Component::Normal(_) => {}
        }
    }
    None
}

/// `path` without `.` components and duplicate slashes (`./a//b` -> `a/b`), the key an upload
/// is stored under. Only for paths that [`escape_reason`] accepts.
pub fn normalize(path: &str) -> String {
    path.split('/').filter(|s| !s.is_empty() && *s != ".").collect::<Vec<_>>().join("/")
}

/// `rel` resolved against `folder` (both inside the upload) with `..` applied, or `None`
/// when the result would climb above the upload's root.
fn resolve_inside(folder: &str, rel: &str) -> Option<String> {
    let mut parts: Vec<&str> = Vec::new();
    for s in folder.split('/').chain(rel.split('/')) {
        match s {
            "" | "." => {}
            ".." => {
                parts.pop()?;
            }
            s => parts.push(s),
        }
    }
    Some(parts.join("/"))
}

/// Decodes `%XX` escapes of a URI reference (glTF URIs are URI references, RFC 3986 2.1).
fn percent_decode(s: &str) -> String {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        let hex = |c: u8| (c as char).to_digit(16);
        if b[i] == b'%'
            && i + 2 < b.len()
            && let (Some(hi), Some(lo)) = (hex(b[i + 1]), hex(b[i + 2]))
        {
            out.push((hi * 16 + lo) as u8);
            i += 3;
            continue;
        }
        out.push(b[i]);
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// The external files a `.gltf` document names (buffers and images), as paths relative to the
/// upload root, each with the JSON field that names it (`buffers[0].uri`). Data URIs are
/// skipped. Errors name the field and what is wrong: a URI that leaves the upload, a URI with
/// a scheme (the service fetches nothing), or a document that is not JSON.
pub fn gltf_references(gltf_path: &str, text: &[u8]) -> Result<Vec<Reference>, Vec<String>> {
    let doc: serde_json::Value = serde_json::from_slice(text)
        .map_err(|e| vec![format!("{gltf_path}: not a valid glTF (JSON) document: {e}")])?;
    let folder = gltf_path.rfind('/').map_or("", |i| &gltf_path[..=i]);
    let mut refs = Vec::new();
    let mut errors = Vec::new();
    for list in ["buffers", "images"] {
        let Some(items) = doc.get(list).and_then(|v| v.as_array()) else { continue };
        for (i, item) in items.iter().enumerate() {
            let Some(uri) = item.get("uri").and_then(|u| u.as_str()) else { continue };
            let field = format!("{list}[{i}].uri");
            if uri.starts_with("data:") {
                continue;
            }
            if let Some(colon) = uri.find(':')
                && !uri[..colon].contains('/')
                && colon > 1
            {
                errors.push(format!(
                    "{gltf_path}: {field}: '{uri}' is a URL; only files uploaded with the job can be used"
                ));
                continue;
            }
            let decoded = percent_decode(uri);
            let resolved = match escape_reason(&decoded) {
                Some(why) if !why.starts_with("leaves") => Err(why),
                _ => resolve_inside(folder, &decoded).ok_or("leaves the upload ('..')"),
            };
            match resolved {
                Err(why) => {
                    errors.push(format!("{gltf_path}: {field}: '{uri}' {why}; it must name a file of the upload"))
                }
                Ok(path) => refs.push(Reference { field: format!("{gltf_path}: {field}"), path }),
            }
        }
    }
    if errors.is_empty() { Ok(refs) } else { Err(errors) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_that_leave_the_upload_are_named() {
        for bad in ["../x", "a/../../x", "/etc/passwd", "C:/x", "a\\b", ""] {
            assert!(escape_reason(bad).is_some(), "{bad}");
        }
        for good in ["a.json", "rigs/a.gltf", "./a//b.bin"] {
            assert_eq!(escape_reason(good), None, "{good}");
        }
        assert_eq!(normalize("./a//b.bin"), "a/b.bin");
    }

    #[test]
    fn gltf_uris_resolve_against_the_gltf_folder_and_may_not_escape() {
        let doc = br#"{"buffers": [{"uri": "mesh%20a.bin"}, {"uri": "data:application/octet-stream;base64,AAAA"}],
                       "images": [{"uri": "../tex/skin.png"}]}"#;
        let refs = gltf_references("rigs/hero.gltf", doc).unwrap();
        let paths: Vec<&str> = refs.iter().map(|r| r.path.as_str()).collect();
        assert_eq!(paths, ["rigs/mesh a.bin", "tex/skin.png"]);
        assert_eq!(refs[0].path, "rigs/mesh a.bin");
        assert_eq!(refs[1].path, "tex/skin.png");
        let bad = br#"{"buffers": [{"uri": "../../etc/passwd"}], "images": [{"uri": "/etc/shadow"}, {"uri": "https://x/y.png"}]}"#;
        let errors = gltf_references("hero.gltf", bad).unwrap_err();
        assert_eq!(errors.len(), 3, "{errors:?}");
        assert!(
            errors[0].starts_with("hero.gltf: buffers[0].uri: '../../etc/passwd' leaves the upload"),
            "{}",
            errors[0]
        );
        assert!(errors[1].contains("images[0].uri: '/etc/shadow' is an absolute path"), "{}", errors[1]);
        assert!(errors[2].contains("is a URL"), "{}", errors[2]);
        assert!(gltf_references("x.gltf", b"not json").is_err());
    }
}
