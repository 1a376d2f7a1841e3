//! How the service is started: address, data folder, workers, limits and the access token.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};

use anyhow::Result;

/// Limits that keep one request or one job from taking the machine down; beyond them a
/// request gets a 4xx that names the limit and the flag that sets it.
#[derive(Debug, Clone)]
pub(crate) struct Limits {
    /// Largest request body (a whole multipart upload), in bytes (`--max-upload-mb`).
    pub(crate) max_body_bytes: usize,
    /// Largest `width x height x spp x frames` of one job (`--max-job-samples`).
    pub(crate) max_job_samples: u64,
    /// Most jobs queued or running at once (`--max-queued`).
    pub(crate) max_queued_jobs: i64,
    /// Requests per second one client (peer address) may make, with bursts of twice that
    /// (`--rate-limit`; 0: no limit).
    pub(crate) rate_per_client: u32,
    /// Connections, and the time a request head may take (`--max-connections`, `--header-timeout`).
    pub(crate) connections: super::listener::ConnectionLimits,
    /// Largest memory estimate of one job, in bytes (`--max-job-memory`; default half the
    /// machine's memory, `None` where that is unknown).
    pub(crate) max_job_memory: Option<u64>,
}

/// How long finished jobs and their files are kept, and how much disk the service may use.
#[derive(Debug, Clone)]
pub(crate) struct Lifecycle {
    /// Finished jobs older than this are deleted (`--retention DAYS`).
    pub(crate) retention: Option<std::time::Duration>,
    /// Past this many bytes in the data folder, finished jobs are deleted oldest first
    /// (`--max-disk GB`).
    pub(crate) max_disk_bytes: Option<u64>,
    /// Below this many free bytes on the data folder's file system, submissions are refused
    /// (507) and workers take no job (`--min-free-mb`).
    pub(crate) min_free_bytes: u64,
    /// How often the collector runs.
    pub(crate) gc_interval: std::time::Duration,
}

#[derive(Debug, Clone)]
pub(crate) struct Config {
    pub(crate) addr: SocketAddr,
    pub(crate) data: PathBuf,
    pub(crate) workers: usize,
    /// Render threads of each worker.
    pub(crate) threads_per_job: usize,
    /// The nice value of the render threads (the HTTP side keeps the default, 0).
    pub(crate) render_nice: i32,
    pub(crate) token: Option<String>,
    pub(crate) limits: Limits,
    /// Where jobs render: the local worker pool (default) or Slurm.
    pub(crate) executor: super::executor::ExecutorConfig,
    /// Host names the server answers to besides the loopback names (`--allowed-host`).
    pub(crate) allowed_hosts: Vec<String>,
    /// Threads answering HTTP (`--http-threads`); the rest of the machine renders.
    pub(crate) http_threads: usize,
    pub(crate) lifecycle: Lifecycle,
    /// Read-only folders jobs may name files in by absolute path (`--asset-root`).
    pub(crate) asset_roots: Vec<PathBuf>,
}

/// The bearer token: `--token-file` (its first line), else `KINETRACE_TOKEN`, else none.
pub(crate) fn load_token(token_file: Option<&Path>) -> Result<Option<String>> {
    let token = match token_file {
        Some(f) => {
            let text = std::fs::read_to_string(f)
                .map_err(|e| jobs::JobError::field("token_file", format!("cannot read {}: {e}", f.display())))?;
            Some(text.lines().next().unwrap_or("").trim().to_string())
        }
        None => std::env::var("KINETRACE_TOKEN").ok().map(|t| t.trim().to_string()),
    };
    match token {
        Some(t) if t.is_empty() => {
            Err(jobs::JobError::input("the access token is empty (KINETRACE_TOKEN or --token-file)").into())
        }
        Some(t) if t.len() < 16 => {
            Err(jobs::JobError::input("the access token is shorter than 16 characters; use a longer random one").into())
        }
        t => Ok(t),
    }
}

impl Config {
    /// Refuses what is unsafe: listening beyond loopback without a token.
    pub(crate) fn check(&self) -> Result<()> {
        // Usage errors (exit 2, not worth retrying), worded as before.
        if self.token.is_none() && !self.addr.ip().is_loopback() {
            return Err(jobs::JobError::input(format!(
                "refusing to listen on {} without an access token: set KINETRACE_TOKEN or --token-file, or listen on 127.0.0.1",
                self.addr
            ))
            .into());
        }
        if self.workers == 0 || self.workers > 64 {
            return Err(
                jobs::JobError::field("workers", format!("must be between 1 and 64, got {}", self.workers)).into()
            );
        }
        jobs::check_threads(self.threads_per_job)?;
        if self.http_threads == 0 || self.http_threads > 64 {
            return Err(jobs::JobError::field(
                "http_threads",
                format!("must be between 1 and 64, got {}", self.http_threads),
            )
            .into());
        }
        if self.limits.connections.max_connections == 0 {
            return Err(jobs::JobError::field("max_connections", "must be at least 1").into());
        }
        for root in &self.asset_roots {
            if !root.is_absolute() || !root.is_dir() {
                return Err(jobs::JobError::field(
                    "asset_root",
                    format!("{}: must be an absolute path to a folder", root.display()),
                )
                .into());
            }
        }
        if let super::executor::ExecutorConfig::Slurm(s) = &self.executor
            && s.chunk == 0
        {
            return Err(jobs::JobError::field("slurm_chunk", "must be at least 1 frame").into());
        }
        Ok(())
    }
}
