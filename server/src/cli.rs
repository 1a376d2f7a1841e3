//! Command-line arguments and what each command does.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use clap::{Parser, Subcommand, ValueEnum};
use jobs::error::{FieldPath, Segment};
use jobs::pose_query::{PoseJobRequest, PoseRequest, PoseTimes, pose, pose_job};
use jobs::{FrameSet, JobError, RunOptions, load_job, run_job};

use crate::progress::CliProgress;

#[derive(Debug, Parser)]
#[command(name = "kinetrace", version, about = "Render and validate skeletal animation clips")]
pub(crate) struct Cli {
    /// More log output (repeat for more).
    #[arg(short, long, global = true, action = clap::ArgAction::Count)]
    pub(crate) verbose: u8,
    #[command(subcommand)]
    pub(crate) command: Command,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
pub(crate) enum SkinningArg {
    Rigid,
    Lbs,
    Dqs,
}

impl From<SkinningArg> for jobs::spec::SkinningSpec {
    fn from(s: SkinningArg) -> Self {
        match s {
            SkinningArg::Rigid => Self::Rigid,
            SkinningArg::Lbs => Self::Lbs,
            SkinningArg::Dqs => Self::Dqs,
        }
    }
}

/// What a run whose checks failed exits with (`render --checks`, `merge --checks`).
#[derive(Debug, Clone, Copy, Default, ValueEnum)]
pub(crate) enum ChecksExit {
    /// Exit 3, naming the frames whose checks failed.
    #[default]
    Fail,
    /// Exit 0: the frames rendered; the verdict is in the report (and on stderr).
    Report,
}

impl ChecksExit {
    /// The exit code of a run whose frames all rendered, `failed` the frames whose checks
    /// failed (`jobs::outcome`, the one exit-code model).
    fn exit_code(self, failed: &[i64]) -> ExitCode {
        let checks = match self {
            Self::Fail => jobs::outcome::ChecksExit::Fail,
            Self::Report => jobs::outcome::ChecksExit::Report,
        };
        ExitCode::from(jobs::outcome::Outcome::of_checks(failed).exit_code(checks))
    }
}

#[derive(Debug, Subcommand)]
pub(crate) enum Command {
    /// Render a job: an EXR and a PNG preview per frame, and report.json.
    Render {
        /// The job file (JSON; see `kinetrace schema`).
        job: PathBuf,
        /// Frames to render instead of the job's (e.g. 1-48:2).
        #[arg(long)]
        frames: Option<String>,
        /// Output folder instead of the job's output.dir.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Render frames again even when their outputs are already there and verify.
        #[arg(long)]
        force: bool,
        /// Refuse the job when its memory estimate is over this (e.g. 6G, 512M; default:
        /// half the machine's memory).
        #[arg(long, value_parser = jobs::memory::parse_size)]
        max_job_memory: Option<u64>,
        /// When checks fail: `fail` exits 3, `report` exits 0 (the verdict stays in the
        /// report; farm tasks use it so that the merge step decides).
        #[arg(long, value_enum, default_value = "fail")]
        checks: ChecksExit,
    },
    /// Join the reports of a job rendered in chunks (and its frame records) into
    /// `<name>.report.json`; exit 1 naming the frames that are missing, 3 naming the frames
    /// whose checks failed.
    Merge {
        /// The output folder the chunks rendered into.
        out_dir: PathBuf,
        /// The job's name (needed when the folder holds reports of several jobs).
        #[arg(long)]
        job: Option<String>,
        /// The frames to merge, those the farm job was given (default: the job's).
        #[arg(long)]
        frames: Option<String>,
        /// When checks fail: `fail` exits 3, `report` exits 0 (the verdict is in the report).
        #[arg(long, value_enum, default_value = "fail")]
        checks: ChecksExit,
    },
    /// Print world-space joint transforms (and skinned vertices) of a rig as JSON.
    Pose {
        /// A job file: its rig and clip (any kind: keyframes, embedded, BVH retargeted, IK,
        /// layered), fps and skinning; default frames: the job's.
        #[arg(long, conflicts_with_all = ["rig", "clip", "animation", "fps", "skinning"], required_unless_present = "rig")]
        job: Option<PathBuf>,
        /// A .gltf/.glb, a JSON rig, or a .bvh file.
        #[arg(long)]
        rig: Option<PathBuf>,
        /// A clip to drive the rig: a keyframe clip (.json) or motion capture (.bvh, retargeted by joint name).
        #[arg(long, conflicts_with = "animation")]
        clip: Option<PathBuf>,
        /// The rig file's own animation, by name or index.
        #[arg(long)]
        animation: Option<String>,
        /// Comma-separated times in seconds.
        #[arg(
            long,
            value_delimiter = ',',
            allow_hyphen_values = true,
            conflicts_with = "frames",
            required_unless_present_any = ["frames", "job"]
        )]
        times: Option<Vec<f64>>,
        /// Frames (a frame range); a BVH's frame 0 is its first motion line.
        #[arg(long)]
        frames: Option<String>,
        /// Frames per second for --frames (default: the BVH's rate, else 24).
        #[arg(long, requires = "frames")]
        fps: Option<f64>,
        /// Also print the skinned vertices of every primitive.
        #[arg(long)]
        vertices: bool,
        #[arg(long, value_enum)]
        skinning: Option<SkinningArg>,
    },
    /// Print the JSON Schema of job files.
    Schema,
    /// Show what a rig or clip file holds: animations (durations, keys, interpolations), the
    /// joint tree with types and limits, skins, meshes, morph targets, materials, cameras,
    /// and a BVH's frames, frame time and channels.
    Inspect {
        /// A .gltf/.glb, .bvh, JSON rig or JSON keyframe clip.
        file: PathBuf,
        /// Print the inspection as JSON (its shape is documented in the README).
        #[arg(long)]
        json: bool,
    },
    /// Render golden cases (or take frames already rendered) and compare them with their
    /// approved frames and metrics; writes report.json, junit.xml and index.html.
    Check {
        /// Case folders (holding case.json), or folders of them.
        #[arg(required = true)]
        cases: Vec<PathBuf>,
        /// Only these frames of each case.
        #[arg(long)]
        frames: Option<String>,
        /// Report folder.
        #[arg(long, default_value = "kinetrace-report")]
        report: PathBuf,
        /// Take `<job>.<frame:04>.exr` from this folder instead of rendering.
        #[arg(long)]
        rendered: Option<PathBuf>,
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
    },
    /// Render golden cases and approve the result as their golden frames and metrics.
    Bless {
        #[arg(required = true)]
        cases: Vec<PathBuf>,
        #[arg(long)]
        frames: Option<String>,
        /// Overwrite golden files tracked by git that would change from their committed version.
        #[arg(long)]
        yes: bool,
        /// Bless frames whose checks fail where the case does not expect it, and record
        /// exactly those checks and frames in case.json's `expect_failing`.
        #[arg(long)]
        accept_failing: bool,
        #[arg(long)]
        threads: Option<usize>,
    },
    /// Compare two EXR frames the way `check` does; prints the comparison as JSON.
    Diff {
        a: PathBuf,
        b: PathBuf,
        /// Write a.png, b.png, diff.png, flip.png and diff.json here.
        #[arg(long)]
        out: Option<PathBuf>,
        /// idiff-style thresholds and FLIP instead of exact equality.
        #[arg(long)]
        tolerant: bool,
        #[arg(long, requires = "tolerant")]
        fail: Option<f64>,
        #[arg(long, requires = "tolerant")]
        fail_percent: Option<f64>,
        #[arg(long, requires = "tolerant")]
        hard_fail: Option<f64>,
        #[arg(long, requires = "tolerant")]
        flip_mean: Option<f64>,
    },
    /// Pose, skin and check every frame of a job without path tracing.
    Validate {
        job: PathBuf,
        #[arg(long)]
        frames: Option<String>,
        /// Output folder instead of the job's output.dir.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Do not write the mask images.
        #[arg(long)]
        no_masks: bool,
        /// Refuse the job when its memory estimate is over this (e.g. 6G, 512M; default:
        /// half the machine's memory).
        #[arg(long, value_parser = jobs::memory::parse_size)]
        max_job_memory: Option<u64>,
    },
    /// Run jobs on a render farm: write the job for Slurm, Open Job Description, Flamenco or Kubernetes.
    Farm {
        #[command(subcommand)]
        what: crate::farm::FarmCommand,
    },
    /// Run the REST job service (see README "Running the service").
    Serve {
        /// `gc`: collect finished jobs by hand (what the running service does every
        /// --gc-interval), or with --dry-run list what would go.
        #[command(subcommand)]
        action: Option<ServeAction>,
        /// Address to listen on (port 0: any free port; the line `listening on` says which).
        #[arg(long, default_value = "127.0.0.1:8080")]
        addr: std::net::SocketAddr,
        /// Folder for all state: the database, uploads and outputs.
        #[arg(long, default_value = "kinetrace-data")]
        data: PathBuf,
        /// Jobs rendered at once.
        #[arg(long, default_value_t = 1)]
        workers: usize,
        /// Render threads per job (default: all cores shared among the workers).
        #[arg(long)]
        threads: Option<usize>,
        /// A file whose first line is the access token (else KINETRACE_TOKEN).
        #[arg(long)]
        token_file: Option<PathBuf>,
        /// Largest upload (one job with its files), in MiB.
        #[arg(long, default_value_t = 1024)]
        max_upload_mb: usize,
        /// Largest width x height x spp x frames of one job.
        #[arg(long, default_value_t = 1_000_000_000_000)]
        max_job_samples: u64,
        /// Most jobs queued or running at once.
        #[arg(long, default_value_t = 1000)]
        max_queued: i64,
        /// Refuse a job whose memory estimate is over this (e.g. 6G; default: half the
        /// machine's memory), at submission and before it renders.
        #[arg(long, value_parser = jobs::memory::parse_size)]
        max_job_memory: Option<u64>,
        /// A read-only folder (absolute path) jobs may name files in by absolute path, read
        /// in place instead of uploaded; repeat for several.
        #[arg(long = "asset-root")]
        asset_roots: Vec<PathBuf>,
        /// Nice value of the render threads (0: the same priority as the HTTP side, which
        /// --http-threads already bounds; higher keeps HTTP latency lower under load but lets
        /// busy clients starve the renderer).
        #[arg(long, default_value_t = 0)]
        render_nice: i32,
        /// Where jobs render: `local` (the worker pool) or `slurm` (an sbatch array per job;
        /// needs sbatch, squeue, scontrol and scancel, and a data folder the nodes share).
        #[arg(long, value_enum, default_value = "local")]
        executor: ServeExecutor,
        /// slurm: frames per array task.
        #[arg(long, default_value_t = 4)]
        slurm_chunk: usize,
        /// slurm: the partition to submit to (default: the cluster's default).
        #[arg(long)]
        slurm_partition: Option<String>,
        /// A host name the service answers to besides localhost, 127.0.0.1 and [::1] (and the
        /// --addr IP); repeatable; '*' for any (behind a proxy that checks it).
        #[arg(long = "allowed-host")]
        allowed_hosts: Vec<String>,
        /// Most connections open at once; beyond it new ones get 503.
        #[arg(long, default_value_t = 512)]
        max_connections: usize,
        /// Seconds a client may take to send a request's head (and may stay idle between
        /// requests); then the connection is closed.
        #[arg(long, default_value_t = 30.0)]
        header_timeout: f64,
        /// Requests per second one client address may make (bursts of twice that); beyond it
        /// 429 with Retry-After. 0: no limit.
        #[arg(long, default_value_t = 100)]
        rate_limit: u32,
        /// Threads answering HTTP; the other cores render (default: a quarter of the cores,
        /// at least 1).
        #[arg(long)]
        http_threads: Option<usize>,
        #[command(flatten)]
        lifecycle: LifecycleArgs,
        /// Below this many MiB free on the data folder's file system, submissions get 507 and
        /// no new job starts.
        #[arg(long, default_value_t = 512)]
        min_free_mb: u64,
        /// Seconds between two runs of the collector (retention, --max-disk, unreferenced files).
        #[arg(long, default_value_t = 60.0)]
        gc_interval: f64,
    },
    /// Submit a job with its files to a `kinetrace serve` and print the job id.
    Submit {
        /// The job file.
        job: PathBuf,
        /// The service, e.g. http://127.0.0.1:8080.
        #[arg(long)]
        server: String,
        /// Follow the job, then exit with its exit code (0, 2, 3 or 1, as `render`).
        #[arg(long)]
        wait: bool,
        /// When the job has finished, download its frames (EXR, preview, check overlay) and report
        /// here (implies --wait).
        #[arg(long)]
        download: Option<PathBuf>,
        /// 0 to 100 (default 50); higher runs first.
        #[arg(long, value_parser = clap::value_parser!(u8).range(0..=100))]
        priority: Option<u8>,
        /// A retried submission with the same key returns the same job instead of a new one.
        #[arg(long)]
        idempotency_key: Option<String>,
        /// A file whose first line is the access token (else KINETRACE_TOKEN).
        #[arg(long)]
        token_file: Option<PathBuf>,
        /// Once the job has finished (and, with --download, was downloaded), delete it from
        /// the server (implies --wait).
        #[arg(long)]
        delete: bool,
    },
    /// Measure the renderer's speed.
    Bench {
        #[command(subcommand)]
        what: BenchCommand,
    },
}

#[derive(Debug, Subcommand)]
pub(crate) enum BenchCommand {
    /// Trace a ray file against a mesh file's triangles (closest hits) and print one JSON
    /// line with the rate.
    Rays {
        /// A .gltf/.glb (or any rig file): its triangles in bind pose, world space.
        #[arg(long)]
        mesh: PathBuf,
        /// Raw little-endian f32, 6 per ray: origin xyz, unit direction xyz.
        #[arg(long)]
        rays: PathBuf,
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
    },
}

/// Maps an error to the documented exit code: bad input 2, any other failure 1 (a run whose
/// checks failed is not an error; it exits 3 from [`run`]).
pub(crate) fn exit_code_of(e: &anyhow::Error) -> u8 {
    use jobs::outcome::{ChecksExit, Outcome};
    let bad_address = e.downcast_ref::<crate::serve::BindError>().is_some();
    if input_problems(e).is_some() || bad_address { Outcome::BadInput } else { Outcome::Failed }
        .exit_code(ChecksExit::Fail)
}

/// The problems of bad input, when `e` is bad input (a `JobError::Input`, an `InputError` or
/// one `Problem`, however it reached anyhow), not under an anyhow context.
fn input_problems(e: &anyhow::Error) -> Option<Vec<jobs::Problem>> {
    if let Some(j) = e.downcast_ref::<JobError>() {
        return j.is_input().then(|| j.problems().to_vec());
    }
    if let Some(i) = e.downcast_ref::<jobs::InputError>() {
        return Some(i.problems().to_vec());
    }
    e.downcast_ref::<jobs::Problem>().map(|p| vec![p.clone()])
}

/// The error in words, one line per problem: this is where the CLI turns the libraries'
/// errors into sentences. A problem with an option (a one-key field and no file, such as
/// `threads` or `rig`) is named by its flag: `--threads: must be between 1 and 1024, got 0`.
/// Anything else is one sentence (anyhow's context first).
pub(crate) fn error_lines(e: &anyhow::Error) -> Vec<String> {
    match input_problems(e) {
        // Only when the problems are the error itself, not under an anyhow context.
        Some(problems) if e.to_string() == problems.iter().map(ToString::to_string).collect::<Vec<_>>().join("\n") => {
            problems.iter().map(|p| as_flag(p).to_string()).collect()
        }
        _ => vec![e.to_string()],
    }
}

/// `p` with an option's field written as the option's flag (`volume_claim` -> `--volume-claim`).
fn as_flag(p: &jobs::Problem) -> jobs::Problem {
    let mut p = p.clone();
    if p.file.is_none()
        && let [Segment::Key(k)] = p.field.segments()
    {
        p.field = FieldPath::root().key(format!("--{}", k.replace('_', "-")));
    }
    p
}

pub(crate) fn run(cli: Cli) -> Result<ExitCode> {
    match cli.command {
        Command::Render { job, frames, out, threads, force, max_job_memory, checks } => {
            let loaded = load_job(&job)?;
            check_job_memory(&loaded, max_job_memory)?;
            let frames = frames
                .map(|f| FrameSet::parse(&f).map_err(|e| JobError::input(format!("--frames: {e}"))))
                .transpose()?;
            if let Some(t) = threads {
                jobs::threads::check_threads(t)?;
            }
            let signals = crate::signals::StopSignals::install()?;
            let opts = RunOptions { frames, out_dir: out, threads, force, cancel: Some(signals.token()) };
            let frames = jobs::pipeline::frames_to_run(&loaded, &opts)?;
            let report_path = jobs::pipeline::report_path(&loaded, &opts, &frames);
            let progress = CliProgress::new();
            let result = run_job(&loaded, &opts, &progress);
            progress.finish();
            let report = match result {
                Ok(r) => r,
                Err(JobError::Cancelled { done }) => {
                    let signal = signals.received().unwrap_or("a stop request");
                    eprintln!(
                        "stopped by {signal} after {done} finished frame(s); they are kept, see {}",
                        crate::paths::shown(&report_path)
                    );
                    return Ok(ExitCode::from(signals.exit_code()));
                }
                Err(e) => return Err(e.into()),
            };
            for w in &report.warnings {
                eprintln!("warning: {w}");
            }
            let failed = &report.summary.frames_failed;
            tracing::info!(
                "{} frame(s) done ({} already finished) in {} in {:.1} s",
                report.summary.frames_rendered,
                report.summary.frames_skipped.len(),
                crate::paths::shown(report_path.parent().unwrap_or(&report_path)),
                report.summary.total_seconds
            );
            if !report.summary.passed {
                for f in report.frames.iter().filter(|f| !f.passed) {
                    for c in f.checks.iter().filter(|c| !c.passed) {
                        eprintln!("frame {}: check {} failed: {}", f.frame, c.check, c.message);
                    }
                }
                eprintln!(
                    "{} of {} frame(s) failed their checks ({}); see {}{}",
                    failed.len(),
                    report.frames.len(),
                    FrameSet::describe(failed),
                    crate::paths::shown(&report_path),
                    if matches!(checks, ChecksExit::Report) { " (--checks report: exit 0)" } else { "" }
                );
            }
            Ok(checks.exit_code(&report.summary.frames_failed))
        }
        Command::Merge { out_dir, job, frames, checks } => {
            let frames = frames
                .map(|f| FrameSet::parse(&f).map_err(|e| JobError::input(format!("--frames: {e}"))))
                .transpose()?;
            let report = jobs::merge_reports(&out_dir, job.as_deref(), frames.as_ref())?;
            let s = &report.summary;
            let path = out_dir.join(jobs::report::report_file_name(&report.job, None));
            if !s.frames_missing.is_empty() {
                let missing = FrameSet::describe(&s.frames_missing);
                eprintln!(
                    "{}: {} of the job's frames are missing: {missing} ({} merged)",
                    crate::paths::shown(&path),
                    s.frames_missing.len(),
                    s.frames_rendered
                );
                return Ok(ExitCode::from(1));
            }
            println!("{}: {} frame(s) merged", crate::paths::shown(&path), s.frames_rendered);
            if !s.passed {
                eprintln!(
                    "{}: checks failed on {} of {} frame(s): {}{}",
                    crate::paths::shown(&path),
                    s.frames_failed.len(),
                    s.frames_rendered,
                    FrameSet::describe(&s.frames_failed),
                    if matches!(checks, ChecksExit::Report) { " (--checks report: exit 0)" } else { "" }
                );
            }
            Ok(checks.exit_code(&s.frames_failed))
        }
        Command::Pose { job, rig, clip, animation, times, frames, fps, vertices, skinning } => {
            let times = match (times, frames) {
                (Some(t), _) => Some(PoseTimes::Times(t)),
                (None, Some(f)) => Some(PoseTimes::Frames {
                    frames: FrameSet::parse(&f).map_err(|e| JobError::input(format!("--frames: {e}")))?,
                    fps,
                }),
                (None, None) => None,
            };
            let out = match (job, rig) {
                (Some(job), _) => pose_job(&PoseJobRequest { job, times, vertices })?,
                (None, Some(rig)) => {
                    let times = times.ok_or_else(|| JobError::input("give --times or --frames"))?;
                    let skinning = jobs::spec::SkinningSpec::from(skinning.unwrap_or(SkinningArg::Lbs)).into();
                    pose(&PoseRequest { rig, clip, animation, times, vertices, skinning })?
                }
                (None, None) => return Err(JobError::input("give --job or --rig").into()),
            };
            // A reader that stops early (`kinetrace pose ... | head`) is not an error.
            let write = || -> std::io::Result<()> {
                let mut stdout = std::io::stdout().lock();
                serde_json::to_writer(&mut stdout, &out)?;
                writeln!(stdout)?;
                stdout.flush()
            };
            match write() {
                Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(ExitCode::SUCCESS),
                r => r.map(|_| ExitCode::SUCCESS).map_err(Into::into),
            }
        }
        Command::Bench { what: BenchCommand::Rays { mesh, rays, threads } } => {
            let threads = threads.unwrap_or_else(jobs::threads::all_cores);
            let result = jobs::ray_bench::bench_rays(&mesh, &rays, threads)?;
            println!("{}", result.json_line());
            Ok(ExitCode::SUCCESS)
        }
        Command::Check { cases, frames, report, rendered, threads } => {
            crate::golden::check(&cases, frames.as_deref(), &report, rendered, threads)
        }
        Command::Bless { cases, frames, yes, accept_failing, threads } => {
            crate::golden::bless(&cases, frames.as_deref(), yes, accept_failing, threads)
        }
        Command::Diff { a, b, out, tolerant, fail, fail_percent, hard_fail, flip_mean } => {
            let args = crate::golden::DiffArgs { tolerant, fail, fail_percent, hard_fail, flip_mean };
            crate::golden::diff(&a, &b, out.as_deref(), &args)
        }
        Command::Validate { job, frames, out, no_masks, max_job_memory } => {
            let check = |loaded: &jobs::LoadedJob| check_job_memory(loaded, max_job_memory);
            crate::golden::validate(&job, frames.as_deref(), out, !no_masks, &check)
        }
        Command::Farm { what } => crate::farm::run(what),
        Command::Serve { action: Some(ServeAction::Gc { data, lifecycle, dry_run }), .. } => {
            crate::serve::gc_command(&data, lifecycle.retention()?, lifecycle.max_disk_bytes()?, dry_run)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Serve {
            action: None,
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
        } => {
            let cores = jobs::threads::all_cores();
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
                    max_job_memory: max_job_memory.or_else(jobs::memory::default_limit),
                },
                asset_roots,
                executor: match executor {
                    ServeExecutor::Local => crate::serve::executor::ExecutorConfig::Local,
                    ServeExecutor::Slurm => {
                        crate::serve::executor::ExecutorConfig::Slurm(crate::serve::slurm::SlurmSettings {
                            chunk: slurm_chunk,
                            partition: slurm_partition,
                            threads,
                            poll: std::time::Duration::from_millis(500),
                        })
                    }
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
        Command::Submit { job, server, wait, download, priority, idempotency_key, token_file, delete } => {
            crate::submit::submit(crate::submit::SubmitArgs {
                job,
                server,
                wait,
                download,
                priority,
                idempotency_key,
                token: crate::serve::config::load_token(token_file.as_deref())?,
                delete,
            })
        }
        Command::Inspect { file, json } => crate::inspect::run(&file, json),
        Command::Schema => {
            println!("{}", jobs::json_schema());
            Ok(ExitCode::SUCCESS)
        }
    }
}

/// What `kinetrace serve` may do besides serving.
#[derive(Debug, clap::Subcommand)]
pub(crate) enum ServeAction {
    /// Delete finished jobs past --retention, then the oldest finished ones while the data
    /// folder is over --max-disk, and files no job references. Queued and running jobs stay.
    Gc {
        /// The service's data folder.
        #[arg(long, default_value = "kinetrace-data")]
        data: PathBuf,
        #[command(flatten)]
        lifecycle: LifecycleArgs,
        /// Print what would be deleted, delete nothing.
        #[arg(long)]
        dry_run: bool,
    },
}

/// How long the service keeps finished jobs, and how much disk it may use.
#[derive(Debug, Clone, clap::Args)]
pub(crate) struct LifecycleArgs {
    /// Delete finished jobs (completed, failed, canceled) this many days after they finished.
    #[arg(long)]
    pub(crate) retention: Option<f64>,
    /// Keep the data folder under this many GB (10^9 bytes), deleting the oldest finished jobs.
    #[arg(long)]
    pub(crate) max_disk: Option<f64>,
}

impl LifecycleArgs {
    fn retention(&self) -> Result<Option<std::time::Duration>> {
        self.retention
            .map(|d| {
                if d.is_finite() && d >= 0.0 {
                    Ok(std::time::Duration::from_secs_f64(d * 86_400.0))
                } else {
                    Err(usage("--retention", format!("must be a number of days, 0 or more, got {d}")))
                }
            })
            .transpose()
    }

    fn max_disk_bytes(&self) -> Result<Option<u64>> {
        self.max_disk
            .map(|g| {
                if g.is_finite() && g > 0.0 {
                    Ok((g * 1e9) as u64)
                } else {
                    Err(usage("--max-disk", format!("must be a positive number of GB, got {g}")))
                }
            })
            .transpose()
    }
}

/// A bad flag value: a problem naming the flag (exit code 2).
fn usage(flag: &str, message: String) -> anyhow::Error {
    jobs::Problem::field(flag.trim_start_matches("--").replace('-', "_"), message).into()
}

/// Seconds from a flag, checked.
fn seconds(flag: &str, s: f64) -> Result<std::time::Duration> {
    if s.is_finite() && s > 0.0 && s < 1e9 {
        Ok(std::time::Duration::from_secs_f64(s))
    } else {
        Err(usage(flag, format!("must be a positive number of seconds, got {s}")))
    }
}

/// `--max-job-memory` (default: half the machine's memory) against the job's estimate.
fn check_job_memory(loaded: &jobs::LoadedJob, limit: Option<u64>) -> Result<(), JobError> {
    match limit.or_else(jobs::memory::default_limit) {
        Some(limit) => jobs::memory::check_memory(loaded, limit).map(|_| ()),
        None => Ok(()),
    }
}

/// Where `kinetrace serve` renders jobs.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub(crate) enum ServeExecutor {
    /// The local worker pool.
    Local,
    /// A Slurm cluster: one sbatch array per job.
    Slurm,
}
