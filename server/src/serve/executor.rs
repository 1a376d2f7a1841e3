//! Where accepted jobs render: the local worker pool (the default) or a Slurm cluster
//! (`--executor slurm`). The handlers only queue, wake and cancel; both executors take jobs
//! from the store by priority and submission order and record frames and ends in it.

use std::path::PathBuf;
use std::sync::Arc;

use super::blobs::Blobs;
use super::metrics::Metrics;
use super::slurm::{SlurmExecutor, SlurmSettings};
use super::store::Store;
use super::worker::Pool;

/// Which executor a server runs, as configured.
#[derive(Debug, Clone)]
pub(crate) enum ExecutorConfig {
    /// `workers` jobs at once on this machine, `threads_per_job` render threads each.
    Local,
    Slurm(SlurmSettings),
}

impl ExecutorConfig {
    /// Whether running jobs live on a farm (and survive the server).
    pub(crate) fn is_farm(&self) -> bool {
        matches!(self, ExecutorConfig::Slurm(_))
    }
}

pub(crate) enum Executor {
    Local(Pool),
    Slurm(SlurmExecutor),
}

impl Executor {
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn start(
        config: &ExecutorConfig,
        store: Arc<Store>,
        blobs: Arc<Blobs>,
        metrics: Arc<Metrics>,
        disk: Arc<super::lifecycle::DiskGuard>,
        data: PathBuf,
        workers: usize,
        threads_per_job: usize,
        render_nice: i32,
    ) -> Executor {
        match config {
            ExecutorConfig::Local => {
                Executor::Local(Pool::start(store, blobs, metrics, disk, data, workers, threads_per_job, render_nice))
            }
            ExecutorConfig::Slurm(s) => Executor::Slurm(SlurmExecutor::start(store, blobs, metrics, data, s.clone())),
        }
    }

    /// A job was queued (or retried): take it.
    pub(crate) fn notify(&self) {
        match self {
            Executor::Local(p) => p.notify(),
            Executor::Slurm(s) => s.notify(),
        }
    }

    /// A cancel was recorded for a running job: stop it.
    pub(crate) fn cancel(&self, job_id: &str) -> bool {
        match self {
            Executor::Local(p) => p.cancel(job_id),
            Executor::Slurm(s) => s.cancel(job_id),
        }
    }

    /// At shutdown (blocking): the local pool gives its running jobs back; Slurm jobs keep
    /// running on the cluster.
    pub(crate) fn shutdown(&self) {
        match self {
            Executor::Local(p) => p.shutdown(),
            Executor::Slurm(s) => s.shutdown(),
        }
    }
}
