//! Where a job's files live in the service's data folder: `DATA/jobs/<id>/input` (its
//! uploads, linked from the blob store, and its document) and `.../out` (its frames), and the
//! error words that name them as the job does. The local worker, the Slurm executor, the
//! routes and the collector all lay jobs out through it.

use std::path::{Path, PathBuf};

use super::blobs::Blobs;
use super::store::JobRow;

/// The name of the job document inside a job's input folder (refused as an upload name).
pub(crate) const JOB_FILE: &str = ".job.json";

/// Where a job's files live: `DATA/jobs/<id>/input` (its uploads) and `.../out` (frames).
pub(crate) fn job_dir(data: &Path, id: &str) -> PathBuf {
    data.join("jobs").join(id)
}

/// Puts a job's uploads (and its document) in its input folder, linked from the blob store.
pub(crate) fn materialize(blobs: &Blobs, data: &Path, job: &JobRow) -> std::io::Result<PathBuf> {
    let input = job_dir(data, &job.id).join("input");
    std::fs::create_dir_all(&input)?;
    for (rel, sha) in &job.files {
        blobs.materialize(sha, &input.join(rel))?;
    }
    let spec = input.join(JOB_FILE);
    if std::fs::read_to_string(&spec).ok().as_deref() != Some(job.spec.as_str()) {
        jobs::write_atomic(&spec, job.spec.as_bytes()).map_err(std::io::Error::other)?;
    }
    Ok(spec)
}

/// Error messages name files as the job does (`leg.rig.json`), not by the server's folders.
pub(crate) fn strip_dir(message: &str, spec_path: &Path) -> String {
    let input = spec_path.parent().unwrap_or(Path::new(""));
    message.replace(&spec_path.display().to_string(), "job").replace(&format!("{}/", input.display()), "")
}
