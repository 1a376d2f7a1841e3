//! The files a job reads, and the job's content hash.
//!
//! A job is its spec plus the files the spec names: the rig, a keyframe or BVH clip (also as
//! the base of an IK clip), an environment map, and for a glTF rig (text or binary, known by
//! its content) the external buffers and images its JSON points at. [`referenced_files`]
//! lists them, each resolved through the job's [`Sandbox`] (what `kinetrace submit` uploads;
//! a file outside the sandbox is refused with the field that names it); [`content_hash`]
//! digests the spec and their bytes, so a frame rendered for one version of a job is never
//! mistaken for a frame of another (frame records, EXR headers and the plan cache carry it).

use std::path::{Path, PathBuf};

pub use anim::import::Sandbox;
pub use anim::import::fbx::{external_texture_files as fbx_texture_files, is_fbx};
#[cfg(test)]
use anim::import::uri::gltf_uri_list;
pub use anim::import::uri::{document_uris, escape_reason, is_glb};
pub use anim::import::usd::layer_dependencies as usd_layer_files;
use sha2::{Digest, Sha256};

use crate::error::{ErrorKind, JobError, Problem};
use crate::spec::{ClipSpec, EnvironmentSpec, JobSpec, KeyframesClipSpec};

/// Resolves `p` (a path a job file names) against `base` (the job file's folder) unless it
/// is absolute. Lexical only: what is read goes through a [`Sandbox`].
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
    /// Where it is on disk: `name` resolved in the job's sandbox
    /// ([`Sandbox::resolve_named`]).
    pub path: PathBuf,
}

/// Every file `spec` reads, in a fixed order (rig, its glTF resources, clip, environment),
/// each resolved in `sandbox`. Files that do not exist are listed too (loading the job
/// reports them); files that exist outside the sandbox, and glTF URIs that are absolute,
/// URLs, `..` or lead out through a symlink, are refused, every one of them, each naming its
/// field (`rig.path`, or the glTF file and `buffers[0].uri`).
pub fn referenced_files(spec: &JobSpec, sandbox: &Sandbox) -> Result<Vec<ReferencedFile>, JobError> {
    let mut out = Vec::new();
    let mut problems = Vec::new();
    let mut add = |name: &str, field: String| match sandbox.resolve_named(name) {
        Ok(path) => out.push(ReferencedFile { name: name.to_string(), field, path }),
        Err(e) => problems.push(e.under(field.as_str())),
    };
    add(&spec.rig.path, "rig.path".into());
    clip_files(&spec.clip, "clip", &mut add);
    if let EnvironmentSpec::Map(m) = &spec.render.environment {
        add(&m.path, "render.environment.path".into());
    }
    // The rig's own resources come right after it.
    if let Some(rig) = out.first().filter(|r| r.field == "rig.path").cloned() {
        match gltf_resources(&rig, sandbox) {
            Ok(files) => {
                out.splice(1..1, files);
            }
            Err(mut p) => problems.append(&mut p),
        }
    }
    match crate::error::InputError::new(problems) {
        None => Ok(out),
        Some(e) => Err(JobError::Input(e)),
    }
}

/// The buffers and images a glTF rig (text or GLB, judged by content) reads, resolved in the
/// sandbox its file is read through ([`Sandbox::scope_for`]).
fn gltf_resources(rig: &ReferencedFile, sandbox: &Sandbox) -> Result<Vec<ReferencedFile>, Vec<Problem>> {
    if !rig.path.is_file() {
        return Ok(Vec::new());
    }
    let in_rig = |e: Problem| vec![e.in_file(&rig.path)];
    let bytes = std::fs::read(&rig.path).map_err(|e| vec![Problem::io(&rig.path, e)])?;
    let Some((uris, bad)) = anim::import::uri::document_uris(&bytes).map_err(in_rig)? else { return Ok(Vec::new()) };
    let mut problems: Vec<Problem> = bad
        .into_iter()
        .map(|p| {
            Problem::field(
                p.field.as_str(),
                format!("'{}' {}; a glTF may read only data URIs and files in its own folder", p.uri, p.reason),
            )
            .in_file(&rig.path)
        })
        .collect();
    let scope = sandbox.scope_for(&rig.path).map_err(in_rig)?;
    let rig_dir = Path::new(&rig.name).parent().unwrap_or(Path::new(""));
    let disk_dir = rig.path.parent().unwrap_or(Path::new(""));
    let mut out = Vec::new();
    for (field, uri) in uris {
        let path = disk_dir.join(&uri);
        if path.exists()
            && let Err(e) = scope.check(&path)
        {
            problems.push(Problem::field(field.as_str(), e.message).in_file(&rig.path));
            continue;
        }
        let name = rig_dir.join(&uri).to_string_lossy().into_owned();
        out.push(ReferencedFile { name, field: format!("{} -> {field}", rig.field), path });
    }
    if problems.is_empty() { Ok(out) } else { Err(problems) }
}

fn clip_files(clip: &ClipSpec, field: &str, add: &mut impl FnMut(&str, String)) {
    match clip {
        ClipSpec::Keyframes(KeyframesClipSpec { path: Some(p), .. }) => add(p, format!("{field}.path")),
        ClipSpec::Bvh(b) => add(&b.path, format!("{field}.path")),
        ClipSpec::Fbx(f) => add(&f.path, format!("{field}.path")),
        ClipSpec::Usd(u) => add(&u.path, format!("{field}.path")),
        ClipSpec::Ik(ik) => {
            if let Some(b) = ik.base.as_deref() {
                clip_files(b, &format!("{field}.base"), add);
            }
        }
        ClipSpec::Keyframes(_) | ClipSpec::Embedded(_) | ClipSpec::Rest(_) => {}
    }
}

/// The external URIs of a glTF document's buffers and images, percent-decoded, with the
/// field naming each. A URI that is absolute or climbs out of the glTF's folder is refused
/// here: a job must be a self-contained folder (the service relies on it). Stops at the
/// first problem; [`gltf_uri_list`] gives them all.
#[cfg(test)]
pub(crate) fn gltf_uris(json: &str) -> Result<Vec<(String, String)>, Problem> {
    let (uris, problems) = gltf_uri_list(json.as_bytes())?;
    match problems.first() {
        Some(p) => Err(Problem::field(
            &p.field,
            format!("'{}' {}; a glTF may read only data URIs and files in its own folder", p.uri, p.reason),
        )),
        None => Ok(uris),
    }
}

/// The files the job document itself names (the rig, clip files, an environment map), each
/// as (field, path as written), in the order the document lists them; a glTF rig's buffers
/// and images come from its own document ([`gltf_uri_list`]).
pub fn spec_file_fields(spec: &JobSpec) -> Vec<(String, String)> {
    let mut out = vec![("rig.path".to_string(), spec.rig.path.clone())];
    clip_files(&spec.clip, "clip", &mut |p: &str, field: String| out.push((field, p.to_string())));
    if let EnvironmentSpec::Map(m) = &spec.render.environment {
        out.push(("render.environment.path".into(), m.path.clone()));
    }
    out
}

/// sha256 (lower-case hex) over the spec, as parsed and re-serialised (so formatting and key
/// order of the file do not matter), and the bytes of every referenced file, each preceded
/// by its name and length so that moving bytes between files changes the hash.
pub fn content_hash(spec: &JobSpec, sandbox: &Sandbox) -> Result<String, JobError> {
    let mut h = Sha256::new();
    h.update(b"kinetrace job v1\0");
    let spec_json = serde_json::to_vec(spec).expect("job specs always serialise");
    h.update((spec_json.len() as u64).to_le_bytes());
    h.update(&spec_json);
    for f in referenced_files(spec, sandbox)? {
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
            assert!(
                err.field.to_string() == "buffers[0].uri"
                    && err.message.contains("only data URIs and files in its own"),
                "{bad}: {err}"
            );
        }
        let err = gltf_uris("{").unwrap_err();
        assert!(err.kind == ErrorKind::Syntax && err.message.contains("not valid glTF JSON"), "{err}");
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
        let dir = tempfile::tempdir().unwrap();
        let listed = referenced_files(&spec, &Sandbox::new(dir.path(), &[]).unwrap()).unwrap();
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
        let sandbox = Sandbox::new(dir.path(), &[]).unwrap();
        let files = referenced_files(&spec, &sandbox).unwrap();
        assert_eq!(files.iter().map(|f| f.field.as_str()).collect::<Vec<_>>(), ["rig.path", "clip.path"]);
        let a = content_hash(&spec, &sandbox).unwrap();
        assert_eq!(a.len(), 64);
        assert_eq!(a, content_hash(&spec, &sandbox).unwrap(), "deterministic");
        // Reformatting the job file changes nothing; a setting or a referenced file does.
        let pretty: serde_json::Value = serde_json::from_str(&text).unwrap();
        let (spec2, _) = crate::spec::parse_spec(&serde_json::to_string(&pretty).unwrap(), "job").unwrap();
        assert_eq!(content_hash(&spec2, &sandbox).unwrap(), a);
        let mut spec3 = spec.clone();
        spec3.render.spp += 1;
        assert_ne!(content_hash(&spec3, &sandbox).unwrap(), a);
        let clip = dir.path().join("walk.clip.json");
        let mut bytes = std::fs::read(&clip).unwrap();
        bytes.push(b'\n');
        std::fs::write(&clip, bytes).unwrap();
        assert_ne!(content_hash(&spec, &sandbox).unwrap(), a);
        std::fs::remove_file(&clip).unwrap();
        let err = content_hash(&spec, &sandbox).unwrap_err().to_string();
        assert!(err.contains("clip.path") && err.contains("walk.clip.json"), "{err}");
    }

    #[test]
    fn files_outside_the_sandbox_are_refused_each_with_its_field() {
        let dir = tempfile::tempdir().unwrap();
        let outside = tempfile::tempdir().unwrap();
        std::fs::write(outside.path().join("walk.clip.json"), "{}").unwrap();
        std::fs::write(outside.path().join("secret.bin"), "s").unwrap();
        std::os::unix::fs::symlink(outside.path().join("walk.clip.json"), dir.path().join("walk.clip.json")).unwrap();
        // A glTF text named .glb, and a GLB would be read the same way (by content).
        let gltf = r#"{"asset": {"version": "2.0"}, "buffers": [{"uri": "/etc/passwd", "byteLength": 1},
                       {"uri": "fox.bin", "byteLength": 1}, {"uri": "link.bin", "byteLength": 1}]}"#;
        std::fs::write(dir.path().join("fox.glb"), gltf).unwrap();
        std::fs::write(dir.path().join("fox.bin"), "b").unwrap();
        std::os::unix::fs::symlink(outside.path().join("secret.bin"), dir.path().join("link.bin")).unwrap();
        let text = r#"{"version": 1, "name": "x", "rig": {"path": "fox.glb"},
                       "clip": {"kind": "keyframes", "path": "walk.clip.json"}, "frames": "1-2",
                       "render": {"width": 8, "height": 8, "spp": 1}, "output": {"dir": "out"}}"#;
        let (spec, _) = crate::spec::parse_spec(text, "job").unwrap();
        let sandbox = Sandbox::new(dir.path(), &[]).unwrap();
        let err = referenced_files(&spec, &sandbox).unwrap_err();
        let got: Vec<String> = err.problems().iter().map(|p| p.field.to_string()).collect();
        assert_eq!(got, ["clip.path", "buffers[0].uri", "buffers[2].uri"], "{err}");
        let text = err.to_string();
        assert!(text.contains("'/etc/passwd' is an absolute path"), "{text}");
        assert!(text.contains("fox.glb: buffers[2].uri") && text.contains("outside the job's folder"), "{text}");
        assert!(text.contains("'walk.clip.json' leads outside the job's folder"), "{text}");
        // The clip's folder as an asset root: the clip is in; the glTF's URIs stay refused.
        let with_root = Sandbox::new(dir.path(), &[outside.path().to_path_buf()]).unwrap();
        let err = referenced_files(&spec, &with_root).unwrap_err();
        assert_eq!(err.problems().len(), 1, "{err}");
        // An absolute path outside: refused, unless the sandbox allows named absolute paths.
        let mut spec2 = spec.clone();
        spec2.rig.path = outside.path().join("secret.bin").display().to_string();
        spec2.clip = ClipSpec::Rest(Default::default());
        let err = referenced_files(&spec2, &sandbox).unwrap_err().to_string();
        assert!(err.contains("rig.path") && err.contains("is an absolute path outside the job's folder"), "{err}");
        let open = sandbox.clone().allowing_absolute_paths();
        assert_eq!(referenced_files(&spec2, &open).unwrap().len(), 1);
        // Under an asset root, by absolute path: in, and its bytes are part of the hash.
        let root_only = Sandbox::new(dir.path(), &[outside.path().to_path_buf()]).unwrap();
        let before = content_hash(&spec2, &root_only).unwrap();
        std::fs::write(outside.path().join("secret.bin"), "changed").unwrap();
        assert_ne!(content_hash(&spec2, &root_only).unwrap(), before, "a changed library file is a changed job");
    }
}
