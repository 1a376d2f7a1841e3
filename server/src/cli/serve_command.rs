//! `kinetrace serve`: the service's configuration from its flags, checked, then the service.

use std::process::ExitCode;

use anyhow::Result;

use super::args::{ServeArgs, ServeExecutor};
use super::error_words::seconds;

/// Runs `kinetrace serve` (without `gc`).
pub(crate) fn run(args: ServeArgs) -> Result<ExitCode> {
    let ServeArgs {
        action: _,
        addr,
        data,
        workers,
        threads,
        token_file,
        max_upload_mb,
        max_job_samples,
        max_queued,
        max_job_memory,
        asset_roots,
        render_nice,
        executor,
        slurm_chunk,
        slurm_partition,
        allowed_hosts,
        max_connections,
        header_timeout,
        rate_limit,
        http_threads,
        lifecycle,
        min_free_mb,
        gc_interval,
    } = args;
    let cores = jobs::all_cores();
    let config = crate::serve::Config {
        addr,
        data,
        workers,
        threads_per_job: threads.unwrap_or_else(|| (cores / workers.max(1)).max(1)),
        render_nice,
        token: crate::serve::config::load_token(token_file.as_deref())?,
        limits: crate::serve::Limits {
            max_body_bytes: max_upload_mb.saturating_mul(1 << 20),
            max_job_samples,
            max_queued_jobs: max_queued,
            rate_per_client: rate_limit,
            connections: crate::serve::listener::ConnectionLimits {
                max_connections,
                header_read_timeout: seconds("--header-timeout", header_timeout)?,
            },
            max_job_memory: max_job_memory.or_else(jobs::default_limit),
        },
        asset_roots,
        executor: match executor {
            ServeExecutor::Local => crate::serve::executor::ExecutorConfig::Local,
            ServeExecutor::Slurm => crate::serve::executor::ExecutorConfig::Slurm(crate::serve::slurm::SlurmSettings {
                chunk: slurm_chunk,
                partition: slurm_partition,
                threads,
                poll: std::time::Duration::from_millis(500),
            }),
        },
        allowed_hosts,
        http_threads: http_threads.unwrap_or_else(|| (cores / 4).max(1)),
        lifecycle: crate::serve::Lifecycle {
            retention: lifecycle.retention()?,
            max_disk_bytes: lifecycle.max_disk_bytes()?,
            min_free_bytes: min_free_mb.saturating_mul(1 << 20),
            gc_interval: seconds("--gc-interval", gc_interval)?,
        },
    };
    crate::serve::serve(config)?;
    Ok(ExitCode::SUCCESS)
}
