//! `kinetrace farm export`: writes a job for a render farm manager (the exports live in
//! `farm`; this is the command line around them).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Args, Subcommand, ValueEnum};
use farm::{ChecksPolicy, FarmJob, FarmTarget, k8s::K8sOptions, slurm::SlurmOptions};
use jobs::{JobError, RunOptions, load_job};

#[derive(Debug, Subcommand)]
pub(crate) enum FarmCommand {
    /// Write a job for a farm manager: a Slurm array script, an Open Job Description
    /// template, a Flamenco job type or a Kubernetes Indexed Job.
    Export(ExportArgs),
}

#[derive(Debug, Clone, Copy, ValueEnum)]
pub(crate) enum Engine {
    /// An sbatch array script; `bash FILE` submits it and a dependent merge.
    Slurm,
    /// An Open Job Description template (AWS Deadline Cloud, `openjd run`).
    Openjd,
    /// A Flamenco custom job type (JavaScript, for the Manager's scripts/ folder).
    Flamenco,
    /// A Kubernetes Indexed Job (the completion index picks the chunk).
    K8s,
}

/// Which step of the farm job fails when checks fail (`--checks`).
#[derive(Debug, Clone, Copy, ValueEnum)]
pub(crate) enum FarmChecks {
    /// Render tasks succeed when their frames rendered; the merge exits 3 naming the frames
    /// whose checks failed (every frame is rendered, and the farm shows the job failed).
    Merge,
    /// Nothing fails on checks; the verdict is in the merged report.
    Report,
    /// A render task whose checks fail exits 3 (the farm fails it; most farms then stop the job).
    FailTask,
}

impl From<FarmChecks> for ChecksPolicy {
    fn from(c: FarmChecks) -> Self {
        match c {
            FarmChecks::Merge => Self::Merge,
            FarmChecks::Report => Self::Report,
            FarmChecks::FailTask => Self::FailTask,
        }
    }
}

#[derive(Debug, Args)]
pub(crate) struct ExportArgs {
    /// The farm manager to write the job for.
    #[arg(long, value_enum)]
    engine: Engine,
    /// The job file (JSON; see `kinetrace schema`).
    job: PathBuf,
    /// Frames per task.
    #[arg(long)]
    chunk: usize,
    /// Write the export here instead of to stdout.
    #[arg(long)]
    out: Option<PathBuf>,
    /// The kinetrace executable as the farm's workers run it (default: this one).
    #[arg(long)]
    kinetrace: Option<String>,
    /// The job file as the workers see it (default: JOB, made absolute).
    #[arg(long)]
    job_path: Option<PathBuf>,
    /// The render output folder as the workers see it (default: the job's output.dir, made absolute).
    #[arg(long)]
    output_dir: Option<PathBuf>,
    /// Render threads per task (default: all the cores a task gets).
    #[arg(long)]
    threads: Option<usize>,
    /// Which step fails when checks fail.
    #[arg(long, value_enum, default_value = "merge")]
    checks: FarmChecks,
    /// slurm: the partition to submit to.
    #[arg(long)]
    partition: Option<String>,
    /// k8s: the container image that holds kinetrace.
    #[arg(long)]
    image: Option<String>,
    /// k8s: a PersistentVolumeClaim holding the job and its outputs.
    #[arg(long)]
    volume_claim: Option<String>,
    /// k8s: where the claim is mounted in the pods.
    #[arg(long)]
    mount: Option<String>,
    /// k8s: pods at once (default: every chunk at once).
    #[arg(long)]
    parallelism: Option<usize>,
    /// k8s: retries of a chunk after a failure worth retrying (exit code 1).
    #[arg(long, default_value_t = 2)]
    retries: u32,
}

/// `p` made absolute and normalised (`.` and `..` folded), as the farm's workers will read it.
fn absolute(p: &Path, what: &str) -> Result<PathBuf> {
    let abs = std::path::absolute(p)
        .map_err(|e| JobError::input(format!("{what}: cannot make {} absolute: {e}", p.display())))?;
    Ok(crate::paths::normalised(&abs))
}

pub(crate) fn run(command: FarmCommand) -> Result<ExitCode> {
    let FarmCommand::Export(a) = command;
    // The whole job is loaded, so a broken job fails here, not on every farm task.
    let loaded = load_job(&a.job)?;
    let kinetrace = match a.kinetrace {
        Some(k) => k,
        None => std::env::current_exe()
            .context("cannot find this kinetrace executable; name it with --kinetrace")?
            .to_str()
            .ok_or_else(|| JobError::input("this executable's path is not UTF-8; name it with --kinetrace"))?
            .to_string(),
    };
    let out_dir = a.output_dir.unwrap_or_else(|| jobs::output_dir(&loaded, &RunOptions::default()));
    let job = FarmJob {
        name: loaded.spec().name.clone(),
        job_file: absolute(a.job_path.as_deref().unwrap_or(a.job.as_path()), "the job file")?,
        out_dir: absolute(&out_dir, "--output-dir")?,
        kinetrace,
        frames: loaded.frames().clone(),
        chunk_size: a.chunk,
        threads: a.threads,
        checks: a.checks.into(),
    };
    let only = |engine: &str, set: &[(&str, bool)]| -> Result<()> {
        match set.iter().find(|(_, given)| *given) {
            Some((flag, _)) => Err(JobError::input(format!("{flag} is only for the {engine} engine")).into()),
            None => Ok(()),
        }
    };
    let k8s_flags = [
        ("--image", a.image.is_some()),
        ("--volume-claim", a.volume_claim.is_some()),
        ("--mount", a.mount.is_some()),
        ("--parallelism", a.parallelism.is_some()),
    ];
    let target = match a.engine {
        Engine::Slurm => {
            only("k8s", &k8s_flags)?;
            FarmTarget::Slurm(SlurmOptions { partition: a.partition })
        }
        Engine::K8s => {
            only("slurm", &[("--partition", a.partition.is_some())])?;
            FarmTarget::K8s(K8sOptions {
                image: a.image.unwrap_or_default(),
                claim: a.volume_claim,
                mount: a.mount,
                parallelism: a.parallelism,
                retries_per_chunk: a.retries,
            })
        }
        Engine::Openjd | Engine::Flamenco => {
            only("slurm", &[("--partition", a.partition.is_some())])?;
            only("k8s", &k8s_flags)?;
            if matches!(a.engine, Engine::Openjd) { FarmTarget::Openjd } else { FarmTarget::Flamenco }
        }
    };
    let text = farm::export(&target, &job)?;
    match &a.out {
        None => print!("{text}"),
        Some(file) => {
            write_file(file, &text, matches!(a.engine, Engine::Slurm))?;
            eprintln!("kinetrace: wrote {} ({})", file.display(), job.summary_line());
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// Writes through a temporary file and a rename (jobs' one atomic writer), so a farm never
/// picks up half a job file; scripts are made executable.
fn write_file(file: &Path, text: &str, executable: bool) -> Result<()> {
    // A folder that is not there, or not writable, is the user's `--out` (exit 2), with the
    // operating system's reason.
    let folder = file.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    if let Err(e) = std::fs::metadata(folder) {
        return Err(
            JobError::field("out", format!("cannot write {}: {}: {e}", file.display(), folder.display())).into()
        );
    }
    if let Err(e) = jobs::write_atomic(file, text.as_bytes()) {
        let reason = match &e {
            JobError::Output { source, .. } => source.to_string(),
            other => other.to_string(),
        };
        return Err(JobError::field("out", format!("cannot write {}: {reason}", file.display())).into());
    }
    #[cfg(unix)]
    if executable {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(file, std::fs::Permissions::from_mode(0o755))
            .map_err(|e| JobError::output(file.to_path_buf(), e))?;
    }
    Ok(())
}
