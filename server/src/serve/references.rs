//! The files a job refers to, and the rule that keeps a job inside its own upload: every
//! path is relative, with no `..`, no root, no drive and no backslash (or, for the job
//! document's own paths, absolute under one of the server's asset roots). `kinetrace submit`
//! uses the same list to know what to send, the service to check what it was sent.
//!
//! What a job names, what a glTF names and the containment rule are `jobs::inputs`'s (the
//! pipeline reads and hashes exactly those files); this module words them for uploads and
//! keeps every problem, so a refused submission lists all of them.

use std::path::Path;

use jobs::ErrorKind;
pub(crate) use jobs::escape_reason;
use jobs::{JobSpec, Problem};

/// A file named by the job: the document and field that name it and the path it gives.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct Reference {
    /// The document that names the file: `None` for the job document, else a .gltf's path.
    pub(crate) file: Option<String>,
    /// The field naming it in that document (`clip.path`, `buffers[0].uri`).
    pub(crate) field: String,
    pub(crate) path: String,
}

impl Reference {
    /// A problem with this reference, in the document that makes it (`job` standing for the
    /// job document).
    pub(crate) fn problem(&self, job: &Path, kind: ErrorKind, message: String) -> Problem {
        let file = self.file.as_deref().map_or(job, Path::new);
        Problem::field(self.field.as_str(), message).kind(kind).in_file(file)
    }
}

/// Every file the job document itself names (rig, clip files, environment map).
pub(crate) fn job_references(spec: &JobSpec) -> Vec<Reference> {
    jobs::spec_file_fields(spec).into_iter().map(|(field, path)| Reference { file: None, field, path }).collect()
}

/// `path` without `.` components and duplicate slashes (`./a//b` -> `a/b`), the key an upload
/// is stored under. Only for paths that [`escape_reason`] accepts.
pub(crate) fn normalize(path: &str) -> String {
    path.split('/').filter(|s| !s.is_empty() && *s != ".").collect::<Vec<_>>().join("/")
}

/// The external files a glTF document names (buffers and images), as paths relative to the
/// upload root, each with the JSON field that names it (`buffers[0].uri`); `None` when
/// `bytes` is no glTF. Whether it is one is judged by content (a GLB's magic, or JSON with an
/// `asset`), never by the part's name, so a GLB, or glTF text named `x.glb` or `x.bin`, is
/// checked like a `.gltf`. Data URIs are skipped. Errors name the field and what is wrong
/// (every one of them): a URI that leaves the glTF's folder, a URI with a scheme (the service
/// fetches nothing), a GLB whose chunks cannot be read, JSON that is not a glTF document.
pub(crate) fn gltf_references(gltf_path: &str, bytes: &[u8]) -> Result<Option<Vec<Reference>>, Vec<Problem>> {
    let file = Path::new(gltf_path);
    let named_gltf = gltf_path.to_ascii_lowercase().ends_with(".gltf");
    let found = jobs::document_uris(bytes).map_err(|e| vec![e.in_file(file)])?;
    let (uris, problems) = match found {
        Some(found) => found,
        // A part named .gltf that is no glTF by content: say so rather than skip it.
        None if named_gltf => {
            return Err(vec![
                Problem::new("not a valid glTF (JSON) document: no `asset` object")
                    .kind(ErrorKind::Syntax)
                    .in_file(file),
            ]);
        }
        None => return Ok(None),
    };
    if !problems.is_empty() {
        return Err(problems
            .into_iter()
            .map(|p| {
                Problem::field(p.field.as_str(), format!("'{}' {}; it must name a file of the upload", p.uri, p.reason))
                    .in_file(file)
            })
            .collect());
    }
    let folder = gltf_path.rfind('/').map_or("", |i| &gltf_path[..=i]);
    Ok(Some(
        uris.into_iter()
            .map(|(field, uri)| Reference {
                file: Some(gltf_path.to_string()),
                field,
                path: normalize(&format!("{folder}{uri}")),
            })
            .collect(),
    ))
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
        let doc = br#"{"asset": {"version": "2.0"}, "buffers": [{"uri": "mesh%20a.bin"}, {"uri": "data:application/octet-stream;base64,AAAA"}],
                       "images": [{"uri": "tex/skin.png"}]}"#;
        let refs = gltf_references("rigs/hero.gltf", doc).unwrap().unwrap();
        let paths: Vec<&str> = refs.iter().map(|r| r.path.as_str()).collect();
        assert_eq!(paths, ["rigs/mesh a.bin", "rigs/tex/skin.png"]);
        assert_eq!((refs[0].file.as_deref(), refs[0].field.as_str()), (Some("rigs/hero.gltf"), "buffers[0].uri"));
        // Every problem is listed. `..` is refused even when it stays inside the upload: the
        // pipeline reads a glTF's resources from its own folder or below (jobs::inputs).
        let bad = br#"{"asset": {"version": "2.0"}, "buffers": [{"uri": "../../etc/passwd"}, {"uri": "../x.bin"}],
                       "images": [{"uri": "/etc/shadow"}, {"uri": "https://x/y.png"}]}"#;
        let errors = gltf_references("rigs/hero.gltf", bad).unwrap_err();
        assert_eq!(errors.len(), 4, "{errors:?}");
        assert_eq!(errors[2].field.to_string(), "images[0].uri");
        let errors: Vec<String> = errors.iter().map(ToString::to_string).collect();
        assert!(
            errors[0].starts_with("rigs/hero.gltf: buffers[0].uri: '../../etc/passwd' leaves its folder"),
            "{}",
            errors[0]
        );
        assert!(errors[1].contains("buffers[1].uri: '../x.bin' leaves its folder"), "{}", errors[1]);
        assert!(errors[2].contains("images[0].uri: '/etc/shadow' is an absolute path"), "{}", errors[2]);
        assert!(errors[3].contains("is a URL"), "{}", errors[3]);
        assert!(gltf_references("x.gltf", b"not json").is_err());
        // By content, not by name: glTF text named .glb or .bin is checked; a clip is not.
        let hidden = br#"{"asset": {"version": "2.0"}, "buffers": [{"uri": "/etc/passwd"}]}"#;
        for name in ["x.glb", "x.bin"] {
            let errors = gltf_references(name, hidden).unwrap_err();
            assert!(
                errors[0].to_string().starts_with(&format!("{name}: buffers[0].uri: '/etc/passwd' is an absolute"))
            );
        }
        assert_eq!(gltf_references("walk.clip.json", br#"{"channels": []}"#).unwrap(), None);
    }
}
