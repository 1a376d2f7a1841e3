//! `POST /v1/jobs`: a multipart form with a part `job` (the job document) and one part per
//! file, named by the relative path the job uses. The whole submission is checked before
//! anything is accepted, and every problem is listed: the job's values (as the CLI words
//! them), files it names that were not sent, paths (and the URIs of every part that is a glTF
//! by content, whatever its name) that leave the upload, and the per-job work limit. Files
//! under the server's asset roots may be named by absolute path instead of sent. Then the
//! job is loaded as `kinetrace render` would, confined to its folder and the roots, and its
//! memory estimate checked (`super::input_policy`).

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

use axum::extract::multipart::{Field, Multipart, MultipartError};
use axum::http::StatusCode;
use jobs::ErrorKind;
use jobs::Problem;

use super::App;
use super::api_error::ApiError;
use super::blobs::Staged;
use super::job_files::{JOB_FILE, job_dir, materialize, strip_dir};
use super::references::{Reference, escape_reason, gltf_references, job_references, normalize};

/// How problems name the job document (its path on the server is the service's business),
/// as `jobs` names a job document without a file.
const JOB: &str = jobs::UNNAMED_JOB;

/// Largest job document (the JSON itself; files have the body limit).
const MAX_JOB_DOCUMENT: usize = 4 << 20;

/// A submission that passed every check, not yet stored.
pub(crate) struct Checked {
    pub(crate) spec_text: String,
    pub(crate) name: String,
    pub(crate) frames: Vec<i64>,
    pub(crate) files: Vec<(String, Staged)>,
}

fn multipart_error(e: MultipartError) -> ApiError {
    let status = e.status();
    if status == StatusCode::PAYLOAD_TOO_LARGE {
        ApiError::new(status, format!("the upload is larger than this server's limit ({e}); see --max-upload-mb"))
    } else {
        ApiError::new(StatusCode::BAD_REQUEST, format!("malformed multipart form: {}", e.body_text()))
    }
}

async fn read_text(mut field: Field<'_>) -> Result<String, ApiError> {
    let mut buf = Vec::new();
    while let Some(chunk) = field.chunk().await.map_err(multipart_error)? {
        buf.extend_from_slice(&chunk);
        if buf.len() > MAX_JOB_DOCUMENT {
            return Err(ApiError::new(StatusCode::PAYLOAD_TOO_LARGE, "the part 'job' is larger than 4 MiB"));
        }
    }
    String::from_utf8(buf).map_err(|e| {
        ApiError::invalid(vec![
            Problem::new("the job document is not UTF-8 text")
                .kind(ErrorKind::Syntax)
                .in_file(Path::new(JOB))
                .with_source(e),
        ])
    })
}

/// Reads the form: the job document and every file, each hashed into a staging file.
pub(crate) async fn read_form(
    app: &Arc<App>,
    mut form: Multipart,
) -> Result<(Option<String>, Vec<(String, Staged)>), ApiError> {
    let mut job = None;
    let mut files: Vec<(String, Staged)> = Vec::new();
    let mut problems = Vec::new();
    while let Some(mut field) = form.next_field().await.map_err(multipart_error)? {
        let name = field.name().unwrap_or("").to_string();
        if name == "job" {
            if job.is_some() {
                problems.push(Problem::new("the form has two parts named 'job'").kind(ErrorKind::Shape));
            }
            job = Some(read_text(field).await?);
            continue;
        }
        let mut w = app.blobs.writer().await.map_err(ApiError::internal)?;
        while let Some(chunk) = field.chunk().await.map_err(multipart_error)? {
            w.write(&chunk).await.map_err(ApiError::internal)?;
        }
        let staged = app.blobs.stage(w).await.map_err(ApiError::internal)?;
        if let Some(why) = escape_reason(&name) {
            problems.push(Problem::new(format!(
                "form part '{name}': the name {why}; name each file by the relative path the job uses"
            )));
            continue;
        }
        let key = normalize(&name);
        if key == JOB_FILE {
            problems.push(Problem::new(format!("form part '{name}': this name is reserved")));
        } else if files.iter().any(|(k, _)| *k == key) {
            problems.push(Problem::new(format!("form part '{name}': sent twice")));
        } else {
            files.push((key, staged));
        }
    }
    if !problems.is_empty() {
        return Err(ApiError::invalid(problems));
    }
    Ok((job, files))
}

/// Checks a submission as a whole and lists every problem.
pub(crate) fn check(app: &App, job: Option<String>, files: Vec<(String, Staged)>) -> Result<Checked, ApiError> {
    let Some(spec_text) = job else {
        return Err(ApiError::invalid(vec![
            Problem::new("the form has no part named 'job' (the job document, e.g. `-F job=@walk.job.json`)")
                .kind(ErrorKind::Shape),
        ]));
    };
    let mut problems = Vec::new();
    let parsed = jobs::spec::parse_spec(&spec_text, JOB);
    let uploaded: BTreeMap<&str, &Staged> = files.iter().map(|(k, s)| (k.as_str(), s)).collect();
    let mut wanted = Vec::new();
    match &parsed {
        Err(errors) => problems.extend(errors.problems().iter().cloned()),
        Ok((spec, frames)) => {
            wanted.extend(job_references(spec));
            let r = &spec.render;
            let steps = r.motion_blur.as_ref().map_or(1, |m| m.steps.max(1)) as u64;
            let samples = (r.width as u64) * (r.height as u64) * (r.spp as u64) * (frames.len() as u64) * steps;
            if samples > app.config.limits.max_job_samples {
                let message = format!(
                    "render.width x render.height x render.spp x frames{} is {samples} samples, over this server's \
                     limit of {} per job (--max-job-samples); lower the resolution, the samples or the frame count",
                    if steps > 1 { " x motion_blur.steps" } else { "" },
                    app.config.limits.max_job_samples
                );
                problems.push(Problem::new(message).in_file(Path::new(JOB)));
            }
        }
    }
    // Every part that is a glTF by its content (a GLB, glTF text under any name) is scanned
    // for the files it names: the loader would read them.
    for (path, staged) in &files {
        if !might_be_gltf(&staged.path).map_err(ApiError::internal)? && !path.to_ascii_lowercase().ends_with(".gltf") {
            continue;
        }
        let bytes = std::fs::read(&staged.path).map_err(ApiError::internal)?;
        match gltf_references(path, &bytes) {
            Ok(refs) => wanted.extend(refs.unwrap_or_default()),
            Err(errors) => problems.extend(errors),
        }
    }
    // An FBX part (by content) may bring its external textures: they are optional to the
    // loader (a missing one is a warning), so they are not required here, only allowed.
    let mut optional: Vec<String> = Vec::new();
    for (path, staged) in &files {
        if !might_be_fbx(&staged.path).map_err(ApiError::internal)? {
            continue;
        }
        let bytes = std::fs::read(&staged.path).map_err(ApiError::internal)?;
        let folder = path.rfind('/').map_or("", |i| &path[..=i]);
        match jobs::fbx_texture_files(&bytes) {
            Ok(names) => optional.extend(names.into_iter().map(|n| normalize(&format!("{folder}{n}")))),
            Err(e) => problems.push(Problem::new(e.message).kind(e.kind).in_file(Path::new(path))),
        }
    }
    // A USD part (by content) brings the layers it names (sublayers, references, payloads:
    // composition fails without them, so they are required like a glTF's buffers) and may
    // bring the textures it names (optional, like an FBX's: a missing one is a warning).
    for (path, staged) in &files {
        if !might_be_usd(&staged.path).map_err(ApiError::internal)? {
            continue;
        }
        let bytes = std::fs::read(&staged.path).map_err(ApiError::internal)?;
        let folder = path.rfind('/').map_or("", |i| &path[..=i]);
        match jobs::usd_layer_files(&bytes) {
            Ok(names) => {
                for name in names {
                    let ext = name.rsplit_once('.').map(|(_, e)| e.to_ascii_lowercase()).unwrap_or_default();
                    let joined = if escape_reason(&name).is_none() {
                        normalize(&format!("{folder}{name}"))
                    } else {
                        name.clone()
                    };
                    if matches!(ext.as_str(), "usd" | "usda" | "usdc" | "usdz") {
                        wanted.push(Reference { file: Some(path.clone()), field: "asset path".into(), path: joined });
                    } else if escape_reason(&joined).is_none() {
                        optional.push(joined);
                    }
                }
            }
            Err(e) => problems.push(Problem::new(e.message).kind(e.kind).in_file(Path::new(path))),
        }
    }
    let roots = super::input_policy::asset_roots();
    for r in &wanted {
        let path = &r.path;
        // The job document may name files under an asset root by absolute path; they are
        // read in place (the loader confines them to the roots again).
        if r.file.is_none() && super::input_policy::under_asset_root(path) {
            continue;
        }
        if let Some(why) = escape_reason(path) {
            let only = if roots.is_empty() || r.file.is_some() {
                "a job can only use files uploaded with it".to_string()
            } else {
                format!(
                    "a job can only use files uploaded with it or under the server's asset roots ({})",
                    shown(roots)
                )
            };
            let message = format!("'{path}' {why}; {only}");
            problems.push(r.problem(Path::new(JOB), ErrorKind::InvalidValue, message));
        } else if !uploaded.contains_key(normalize(path).as_str()) {
            let message = format!("'{path}' was not uploaded (add a form part named '{path}')");
            problems.push(r.problem(Path::new(JOB), ErrorKind::NotFound, message));
        }
    }
    // A part no file of the job names would be stored for good and never read: refused, so a
    // submission cannot park arbitrary data on the server's disk.
    if parsed.is_ok() {
        let used: std::collections::BTreeSet<String> =
            wanted.iter().map(|r| normalize(&r.path)).chain(optional.iter().cloned()).collect();
        for (path, _) in &files {
            if !used.contains(path) {
                problems.push(
                    Problem::new(format!(
                        "form part '{path}' is not a file the job uses (not named by the job document, its glTF, its FBX or its USD layers); \
                         send only the job's files"
                    ))
                    .kind(ErrorKind::InvalidValue),
                );
            }
        }
    }
    match parsed {
        Ok((spec, frames)) if problems.is_empty() => {
            Ok(Checked { spec_text, name: spec.name, frames: frames.frames().to_vec(), files })
        }
        _ => Err(ApiError::invalid(problems)),
    }
}

/// Whether the file at `path` starts like an FBX (binary signature or ASCII header).
fn might_be_fbx(path: &Path) -> std::io::Result<bool> {
    use std::io::Read;
    let mut head = [0u8; 256];
    let n = std::fs::File::open(path)?.read(&mut head)?;
    Ok(jobs::is_fbx(&head[..n]))
}

/// Whether the file at `path` is a USD text or crate layer by its first bytes.
fn might_be_usd(path: &Path) -> std::io::Result<bool> {
    use std::io::Read;
    let mut head = [0u8; 64];
    let n = std::fs::File::open(path)?.read(&mut head)?;
    Ok(head[..n].starts_with(b"#usda") || head[..n].starts_with(b"PXR-USDC"))
}

/// Whether the file at `path` starts like a glTF: the GLB magic, or `{` after white space.
fn might_be_gltf(path: &Path) -> std::io::Result<bool> {
    use std::io::Read;
    let mut head = [0u8; 64];
    let n = std::fs::File::open(path)?.read(&mut head)?;
    let head = &head[..n];
    Ok(jobs::is_glb(head) || head.iter().find(|b| !b.is_ascii_whitespace()) == Some(&b'{'))
}

/// The asset roots as a list for a message.
fn shown(roots: &[std::path::PathBuf]) -> String {
    roots.iter().map(|r| r.display().to_string()).collect::<Vec<_>>().join(", ")
}

/// `p` naming files as the upload does: the job document as `job`, the others by their
/// relative path (the service's folders are its own business).
fn as_uploaded(mut p: Problem, spec_path: &Path) -> Problem {
    let folder = spec_path.parent().unwrap_or(Path::new(""));
    p.file = p
        .file
        .map(|f| if f == spec_path { JOB.into() } else { f.strip_prefix(folder).map_or(f.clone(), Path::to_path_buf) });
    p.message = strip_dir(&p.message, spec_path);
    p
}

/// A stored submission: the job document, its uploads (relative path -> sha256), its frames.
/// A stored submission: the job document, its uploads (relative path -> sha256), its frames
/// and the warnings loading it gave (retargeting, frames past the clip's end, no skin).
pub(crate) type Stored = (String, BTreeMap<String, String>, Vec<i64>, Vec<String>);

/// Stores a checked submission's files, lays out its folder and loads it as the CLI would
/// (rig, clip, environment). Returns the uploads' hashes. Blocking.
pub(crate) fn store_and_load(app: &App, id: &str, checked: Checked) -> Result<Stored, ApiError> {
    let mut files = BTreeMap::new();
    for (path, staged) in checked.files {
        files.insert(path, app.blobs.commit(staged).map_err(ApiError::internal)?);
    }
    let row = super::store::JobRow {
        id: id.to_string(),
        name: checked.name.clone(),
        state: "queued".into(),
        priority: 50,
        created_at: 0.0,
        started_at: None,
        finished_at: None,
        exit_code: None,
        error: None,
        spec: checked.spec_text,
        files: files.clone(),
        attempts: 0,
        request_sha256: None,
        warnings: Vec::new(),
    };
    let spec_path = materialize(&app.blobs, &app.config.data, &row).map_err(ApiError::internal)?;
    let loaded = match super::input_policy::load_checked(&spec_path) {
        Ok(l) => l,
        Err(e) => {
            let _ = std::fs::remove_dir_all(job_dir(&app.config.data, id));
            let problems = match e.problems() {
                [] => vec![Problem::new(strip_dir(&e.to_string(), &spec_path))],
                all => all.iter().map(|p| as_uploaded(p.clone(), &spec_path)).collect(),
            };
            return Err(ApiError::invalid(problems));
        }
    };
    let mut warnings = loaded.rig().warnings.clone();
    warnings.extend(jobs::job_warnings(&loaded));
    let warnings = warnings.iter().map(|w| strip_dir(w, &spec_path)).collect();
    Ok((row.spec, files, checked.frames, warnings))
}
