//! The files a job reads, and the job's content hash.
//!
//! A job is its spec plus the files the spec names: the rig, a keyframe or BVH clip (also as
//! the base of an IK clip), an environment map, and for a `.gltf` rig the external buffers
//! and images its JSON points at. [`referenced_files`] lists them (what `kinetrace submit`
//! uploads); [`content_hash`] digests the spec and their bytes, so a frame rendered for one
//! version of a job is never mistaken for a frame of another (frame records, EXR headers and
//! the plan cache carry it).

use std::path::{Path, PathBuf};

use sha2::{Digest, Sha256};

use crate::error::{ErrorKind, JobError, Problem};
use crate::spec::{ClipSpec, EnvironmentSpec, JobSpec, KeyframesClipSpec};

/// Resolves `p` (a path a job file names) against `base` (the job file's folder) unless it
/// is absolute.
pub fn resolve(base: &Path, p: &str) -> PathBuf {
    let p = Path::new(p);
    if p.is_absolute() { p.to_path_buf() } else { base.join(p) }
}

/// One file a job reads: the path as the job (or its glTF) names it, relative to the job's
/// folder, and where it is on disk.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReferencedFile {
    /// `rig.path`, `clip.path`, ... as written, or for a glTF's buffer or image the glTF's
    /// folder joined with the decoded URI (`models/fox.bin`).
    pub name: String,
    /// The field that names it (`rig.path`, `rig.path -> buffers[0].uri`).
    pub field: String,
    /// Where it is on disk: `name` resolved against the job file's folder (see [`resolve`]).
    pub path: PathBuf,
}

/// Every file `spec` reads, in a fixed order (rig, its glTF resources, clip, environment).
/// Files that do not exist are listed too; loading the job reports them.
pub fn referenced_files(spec: &JobSpec, base_dir: &Path) -> Result<Vec<ReferencedFile>, JobError> {
    let mut out = Vec::new();
    let mut add = |name: &str, field: String| {
        out.push(ReferencedFile { name: name.to_string(), field, path: resolve(base_dir, name) });
    };
    add(&spec.rig.path, "rig.path".into());
    let rig_path = resolve(base_dir, &spec.rig.path);
    let is_gltf = rig_path.extension().is_some_and(|e| e.eq_ignore_ascii_case("gltf"));
    let mut gltf_files = Vec::new();
    if is_gltf && rig_path.is_file() {
        let text = std::fs::read_to_string(&rig_path).map_err(|e| JobError::unreadable(&rig_path, "the glTF", e))?;
        gltf_files = gltf_uris(&text).map_err(|e| e.in_file(&rig_path))?;
    }
    let rig_dir = Path::new(&spec.rig.path).parent().unwrap_or(Path::new(""));
    for (field, uri) in gltf_files {
        let name = rig_dir.join(&uri);
        add(&name.to_string_lossy(), format!("rig.path -> {field}"));
    }
    clip_files(&spec.clip, "clip", &mut add);
    if let EnvironmentSpec::Map(m) = &spec.render.environment {
        add(&m.path, "render.environment.path".into());
    }
    Ok(out)
}

fn clip_files(clip: &ClipSpec, field: &str, add: &mut impl FnMut(&str, String)) {
    match clip {
        ClipSpec::Keyframes(KeyframesClipSpec { path: Some(p), .. }) => add(p, format!("{field}.path")),
        ClipSpec::Bvh(b) => add(&b.path, format!("{field}.path")),
        ClipSpec::Ik(ik) => {
            if let Some(b) = ik.base.as_deref() {
                clip_files(b, &format!("{field}.base"), add);
            }
        }
        ClipSpec::Keyframes(_) | ClipSpec::Embedded(_) | ClipSpec::Rest(_) => {}
    }
}

/// The external (non-`data:`) URIs of a glTF document's buffers and images, percent-decoded,
/// with the field naming each. A URI that is absolute or climbs out of the glTF's folder is
/// refused here: a job must be a self-contained folder (the service relies on it). Stops at
/// the first problem; [`gltf_uri_list`] gives them all.
pub fn gltf_uris(json: &str) -> Result<Vec<(String, String)>, Problem> {
    let (uris, problems) = gltf_uri_list(json)?;
    match problems.first() {
        Some(p) if p.reason == NOT_UTF8 => Err(Problem::field(&p.field, format!("'{}' {}", p.uri, p.reason))),
        Some(p) => Err(Problem::field(
            &p.field,
            format!("'{}' leaves the glTF's folder (absolute paths, drive letters and '..' are refused)", p.uri),
        )),
        None => Ok(uris),
    }
}

/// A glTF URI that cannot be used, and why (`is a URL`, `leaves its folder ('..')`, ...).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UriProblem {
    /// `buffers[0].uri`
    pub field: String,
    /// The URI as written.
    pub uri: String,
    /// Why it cannot be used, as the error message says it (`is a URL`).
    pub reason: &'static str,
}

/// A glTF's usable URIs as (field, decoded path), and its unusable ones.
pub type GltfUris = (Vec<(String, String)>, Vec<UriProblem>);

const NOT_UTF8: &str = "is not valid UTF-8 once decoded";

/// Every external URI of a glTF document's buffers and images, percent-decoded (glTF URIs
/// are URI references, RFC 3986 2.1), with the field naming each; and every URI that
/// cannot be used, each with its reason, so a caller can report all of them at once.
/// `Err` only when the document is not JSON.
pub fn gltf_uri_list(json: &str) -> Result<GltfUris, Problem> {
    let doc: serde_json::Value = serde_json::from_str(json)
        .map_err(|e| Problem::new(format!("not valid glTF JSON: {e}")).kind(ErrorKind::Syntax).with_source(e))?;
    let (mut out, mut problems) = (Vec::new(), Vec::new());
    for kind in ["buffers", "images"] {
        let Some(items) = doc.get(kind).and_then(|v| v.as_array()) else { continue };
        for (i, item) in items.iter().enumerate() {
            let Some(uri) = item.get("uri").and_then(|u| u.as_str()) else { continue };
            if uri.starts_with("data:") {
                continue;
            }
            let field = format!("{kind}[{i}].uri");
            let problem = |reason| UriProblem { field: field.clone(), uri: uri.to_string(), reason };
            // A scheme (`file:`, `https:`): kinetrace reads files beside the glTF, nothing else.
            if let Some(colon) = uri.find(':')
                && colon > 1
                && !uri[..colon].contains('/')
            {
                problems.push(problem("is a URL; only files beside the glTF can be used"));
                continue;
            }
            let Ok(decoded) = percent_encoding::percent_decode_str(uri).decode_utf8() else {
                problems.push(problem(NOT_UTF8));
                continue;
            };
            let decoded = decoded.into_owned();
            match escape_reason(&decoded) {
                Some(why) => problems.push(problem(why)),
                None if !is_contained(Path::new(&decoded)) => problems.push(problem("contains ':'")),
                None => out.push((field, decoded)),
            }
        }
    }
    Ok((out, problems))
}

/// Why a relative path would leave the folder it is relative to (or cannot be a file name
/// there), or `None` when it stays below it: empty, a backslash, a NUL, a drive letter, a
/// root, or a `..`. The rule that keeps a job inside its own folder (the service's uploads,
/// a glTF's resources).
pub fn escape_reason(path: &str) -> Option<&'static str> {
    use std::path::Component;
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

/// The files the job document itself names (the rig, clip files, an environment map), each
/// as (field, path as written), in the order [`referenced_files`] lists them; a glTF rig's
/// buffers and images come from its own document ([`gltf_uri_list`]).
pub fn spec_file_fields(spec: &JobSpec) -> Vec<(String, String)> {
    let mut out = vec![("rig.path".to_string(), spec.rig.path.clone())];
    clip_files(&spec.clip, "clip", &mut |p: &str, field: String| out.push((field, p.to_string())));
    if let EnvironmentSpec::Map(m) = &spec.render.environment {
        out.push(("render.environment.path".into(), m.path.clone()));
    }
    out
}

/// A relative path that stays below its folder: no root, no prefix, no `..`, no URI scheme.
pub fn is_contained(p: &Path) -> bool {
    use std::path::Component;
    let text = p.to_string_lossy();
    if text.contains(':') || text.starts_with('\\') {
        return false;
    }
    p.components().all(|c| matches!(c, Component::Normal(_) | Component::CurDir))
}

/// sha256 (lower-case hex) over the spec, as parsed and re-serialised (so formatting and key
/// order of the file do not matter), and the bytes of every referenced file, each preceded
/// by its name and length so that moving bytes between files changes the hash.
pub fn content_hash(spec: &JobSpec, base_dir: &Path) -> Result<String, JobError> {
    let mut h = Sha256::new();
    h.update(b"kinetrace job v1\0");
    let spec_json = serde_json::to_vec(spec).expect("job specs always serialise");
    h.update((spec_json.len() as u64).to_le_bytes());
    h.update(&spec_json);
    for f in referenced_files(spec, base_dir)? {
        let bytes = std::fs::read(&f.path).map_err(|e| {
            Problem::field(&f.field, format!("cannot read {} ({}): {e}", f.name, f.path.display()))
                .kind(ErrorKind::Io)
                .with_source(e)
        })?;
        h.update(f.name.as_bytes());
        h.update([0]);
        h.update((bytes.len() as u64).to_le_bytes());
        h.update(&bytes);
    }
    Ok(hex(&h.finalize()))
}

/// sha256 of `bytes`, lower-case hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    hex(&Sha256::digest(bytes))
}

fn hex(bytes: &[u8]) -> String {
    use std::fmt::Write;
    bytes.iter().fold(String::with_capacity(bytes.len() * 2), |mut s, b| {
        let _ = write!(s, "{b:02x}");
        s
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gltf_uris_are_decoded_and_escapes_refused() {
        let ok = r#"{"buffers":[{"uri":"data:application/octet-stream;base64,AAAA"},{"uri":"fox%20body.bin"}],
                    "images":[{"uri":"tex/skin.png"},{"bufferView":0}]}"#;
        assert_eq!(
            gltf_uris(ok).unwrap(),
            vec![("buffers[1].uri".into(), "fox body.bin".into()), ("images[0].uri".into(), "tex/skin.png".into())]
        );
        for bad in ["../../etc/passwd", "/etc/passwd", "C:/x.bin", "a/../../b.bin", "file:///etc/passwd"] {
            let doc = format!(r#"{{"buffers":[{{"uri":"{bad}"}}]}}"#);
            let err = gltf_uris(&doc).unwrap_err();
            assert!(err.field.to_string() == "buffers[0].uri" && err.message.contains("leaves"), "{bad}: {err}");
        }
        let err = gltf_uris("{").unwrap_err();
        assert!(err.kind == ErrorKind::Syntax && err.message.contains("not valid glTF JSON"), "{err}");
    }

    #[test]
    fn every_unusable_gltf_uri_is_listed_with_its_reason() {
        let doc = r#"{"buffers":[{"uri":"../../etc/passwd"},{"uri":"ok.bin"}],
                      "images":[{"uri":"/etc/shadow"},{"uri":"https://x/y.png"},{"uri":"C:/t.png"},{"uri":"%FF.png"}]}"#;
        let (ok, problems) = gltf_uri_list(doc).unwrap();
        assert_eq!(ok, [("buffers[1].uri".to_string(), "ok.bin".to_string())]);
        let got: Vec<(&str, &str)> = problems.iter().map(|p| (p.field.as_str(), p.reason)).collect();
        assert_eq!(
            got,
            [
                ("buffers[0].uri", "leaves its folder ('..')"),
                ("images[0].uri", "is an absolute path"),
                ("images[1].uri", "is a URL; only files beside the glTF can be used"),
                ("images[2].uri", "is an absolute path (a drive letter)"),
                ("images[3].uri", NOT_UTF8),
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
    }

    #[test]
    fn the_spec_names_its_files_in_the_order_they_are_read() {
        let text = r#"{"version": 1, "name": "x", "rig": {"path": "r/leg.rig.json"},
                       "clip": {"kind": "keyframes", "path": "walk.clip.json"}, "frames": "1-2",
                       "render": {"width": 8, "height": 8, "spp": 1, "environment": {"type": "map", "path": "sky.exr"}},
                       "output": {"dir": "out"}}"#;
        let (spec, _) = crate::spec::parse_spec(text, "job").unwrap();
        let fields = spec_file_fields(&spec);
        let want =
            [("rig.path", "r/leg.rig.json"), ("clip.path", "walk.clip.json"), ("render.environment.path", "sky.exr")];
        assert_eq!(fields.iter().map(|(f, p)| (f.as_str(), p.as_str())).collect::<Vec<_>>(), want);
        let listed = referenced_files(&spec, Path::new("/nowhere")).unwrap();
        assert_eq!(
            listed.iter().map(|f| f.field.clone()).collect::<Vec<_>>(),
            fields.iter().map(|f| f.0.clone()).collect::<Vec<_>>()
        );
    }

    #[test]
    fn the_hash_follows_the_spec_and_the_files() {
        let dir = tempfile::tempdir().unwrap();
        let example = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/leg_walk");
        for f in ["leg_walk.job.json", "leg.rig.json", "walk.clip.json"] {
            std::fs::copy(example.join(f), dir.path().join(f)).unwrap();
        }
        let text = std::fs::read_to_string(dir.path().join("leg_walk.job.json")).unwrap();
        let (spec, _) = crate::spec::parse_spec(&text, "job").unwrap();
        let files = referenced_files(&spec, dir.path()).unwrap();
        assert_eq!(files.iter().map(|f| f.field.as_str()).collect::<Vec<_>>(), ["rig.path", "clip.path"]);
        let a = content_hash(&spec, dir.path()).unwrap();
        assert_eq!(a.len(), 64);
        assert_eq!(a, content_hash(&spec, dir.path()).unwrap(), "deterministic");
        // Reformatting the job file changes nothing; a setting or a referenced file does.
        let pretty: serde_json::Value = serde_json::from_str(&text).unwrap();
        let (spec2, _) = crate::spec::parse_spec(&serde_json::to_string(&pretty).unwrap(), "job").unwrap();
        assert_eq!(content_hash(&spec2, dir.path()).unwrap(), a);
        let mut spec3 = spec.clone();
        spec3.render.spp += 1;
        assert_ne!(content_hash(&spec3, dir.path()).unwrap(), a);
        let clip = dir.path().join("walk.clip.json");
        let mut bytes = std::fs::read(&clip).unwrap();
        bytes.push(b'\n');
        std::fs::write(&clip, bytes).unwrap();
        assert_ne!(content_hash(&spec, dir.path()).unwrap(), a);
        std::fs::remove_file(&clip).unwrap();
        let err = content_hash(&spec, dir.path()).unwrap_err().to_string();
        assert!(err.contains("clip.path") && err.contains("walk.clip.json"), "{err}");
    }
}
