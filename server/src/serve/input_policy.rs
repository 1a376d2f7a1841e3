//! What the service lets a job read and use: only its own upload and the asset roots
//! (`--asset-root`), and no more memory than `--max-job-memory`. One check, used at
//! submission ([`super::upload`]) and again by whatever renders the job (the local worker,
//! the Slurm executor), so a job accepted under other settings is refused before it renders.
//!
//! The settings are the server's, fixed at start ([`install`]); the executors reach them
//! here rather than through their constructors.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use jobs::InputPolicy;
use jobs::{JobError, LoadedJob};

use super::Config;

/// The server's settings for the inputs of its jobs.
#[derive(Debug, Clone, Default)]
struct ServicePolicy {
    /// Canonical asset roots.
    roots: Vec<PathBuf>,
    max_job_memory: Option<u64>,
}

static POLICY: OnceLock<ServicePolicy> = OnceLock::new();

/// Fixes the server's settings (at start; later calls change nothing).
pub(crate) fn install(config: &Config) {
    let roots = config.asset_roots.iter().map(|r| std::fs::canonicalize(r).unwrap_or_else(|_| r.clone())).collect();
    let _ = POLICY.set(ServicePolicy { roots, max_job_memory: config.limits.max_job_memory });
}

fn policy() -> &'static ServicePolicy {
    POLICY.get_or_init(ServicePolicy::default)
}

/// The asset roots, canonical.
pub(crate) fn asset_roots() -> &'static [PathBuf] {
    &policy().roots
}

/// The memory limit of one job, in bytes.
pub(crate) fn max_job_memory() -> Option<u64> {
    policy().max_job_memory
}

/// Whether the absolute path `path` names a file under one of the asset roots (after `..`
/// and symlinks are resolved), and so is read in place rather than uploaded.
pub(crate) fn under_asset_root(path: &str) -> bool {
    let p = Path::new(path);
    p.is_absolute() && std::fs::canonicalize(p).is_ok_and(|c| asset_roots().iter().any(|r| c.starts_with(r)))
}

/// Loads the job document `spec_path` (in its job folder) as the CLI would, but confined to
/// the folder and the asset roots, and refuses it when its memory estimate is over the limit.
pub(crate) fn load_checked(spec_path: &Path) -> Result<LoadedJob, JobError> {
    let p = policy();
    let inputs = InputPolicy { asset_roots: p.roots.clone(), confined: true };
    let loaded = jobs::load_job_with(spec_path, &inputs)?;
    if let Some(limit) = p.max_job_memory {
        jobs::check_memory(&loaded, limit)?;
    }
    Ok(loaded)
}
