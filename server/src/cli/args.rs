//! The command line's arguments: the clap types of every command and flag, and the small
//! conversions from a flag to what the libraries take.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use clap::{Parser, Subcommand, ValueEnum};

use super::error_words::usage;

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
    pub(crate) fn exit_code(self, failed: &[i64]) -> ExitCode {
        let checks = match self {
            Self::Fail => jobs::ChecksExit::Fail,
            Self::Report => jobs::ChecksExit::Report,
        };
        ExitCode::from(jobs::Outcome::of_checks(failed).exit_code(checks))
    }
}

#[derive(Debug, Subcommand)]
pub(crate) enum Command {
    /// Render a job: an EXR and a PNG preview per frame, and report.json.
    Render(RenderArgs),
    /// Join the reports of a job rendered in chunks (and its frame records) into
    /// `<name>.report.json`; exit 1 naming the frames that are missing, 3 naming the frames
    /// whose checks failed.
    Merge(MergeArgs),
    /// Print world-space joint transforms (and skinned vertices) of a rig as JSON.
    Pose(PoseArgs),
    /// Print the JSON Schema of job files.
    Schema,
    /// Show what a rig or clip file holds: animations (durations, keys, interpolations), the
    /// joint tree with types and limits, skins, meshes, morph targets, materials, cameras,
    /// and a BVH's frames, frame time and channels.
    Inspect {
        /// A .gltf/.glb, .fbx, .bvh, JSON rig or JSON keyframe clip.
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
        #[arg(long, value_parser = jobs::parse_size)]
        max_job_memory: Option<u64>,
    },
    /// Run jobs on a render farm: write the job for Slurm, Open Job Description, Flamenco or Kubernetes.
    Farm {
        #[command(subcommand)]
        what: crate::farm::FarmCommand,
    },
    /// Run the REST job service (see README "Running the service").
    Serve(ServeArgs),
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
    pub(crate) fn retention(&self) -> Result<Option<std::time::Duration>> {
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

    pub(crate) fn max_disk_bytes(&self) -> Result<Option<u64>> {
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

/// Where `kinetrace serve` renders jobs.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub(crate) enum ServeExecutor {
    /// The local worker pool.
    Local,
    /// A Slurm cluster: one sbatch array per job.
    Slurm,
}

/// The arguments of `kinetrace render`.
#[derive(Debug, clap::Args)]
pub(crate) struct RenderArgs {
    /// The job file (JSON; see `kinetrace schema`).
    pub(crate) job: PathBuf,
    /// Frames to render instead of the job's (e.g. 1-48:2).
    #[arg(long)]
    pub(crate) frames: Option<String>,
    /// Output folder instead of the job's output.dir.
    #[arg(long)]
    pub(crate) out: Option<PathBuf>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub(crate) threads: Option<usize>,
    /// Render frames again even when their outputs are already there and verify.
    #[arg(long)]
    pub(crate) force: bool,
    /// Refuse the job when its memory estimate is over this (e.g. 6G, 512M; default:
    /// half the machine's memory).
    #[arg(long, value_parser = jobs::parse_size)]
    pub(crate) max_job_memory: Option<u64>,
    /// When checks fail: `fail` exits 3, `report` exits 0 (the verdict stays in the
    /// report; farm tasks use it so that the merge step decides).
    #[arg(long, value_enum, default_value = "fail")]
    pub(crate) checks: ChecksExit,
}

/// The arguments of `kinetrace merge`.
#[derive(Debug, clap::Args)]
pub(crate) struct MergeArgs {
    /// The output folder the chunks rendered into.
    pub(crate) out_dir: PathBuf,
    /// The job's name (needed when the folder holds reports of several jobs).
    #[arg(long)]
    pub(crate) job: Option<String>,
    /// The frames to merge, those the farm job was given (default: the job's).
    #[arg(long)]
    pub(crate) frames: Option<String>,
    /// When checks fail: `fail` exits 3, `report` exits 0 (the verdict is in the report).
    #[arg(long, value_enum, default_value = "fail")]
    pub(crate) checks: ChecksExit,
}

/// The arguments of `kinetrace pose`.
#[derive(Debug, clap::Args)]
pub(crate) struct PoseArgs {
    /// A job file: its rig and clip (any kind: keyframes, embedded, BVH retargeted, IK,
    /// layered), fps and skinning; default frames: the job's.
    #[arg(long, conflicts_with_all = ["rig", "clip", "animation", "fps", "skinning"], required_unless_present = "rig")]
    pub(crate) job: Option<PathBuf>,
    /// A .gltf/.glb, .fbx, a JSON rig, or a .bvh file.
    #[arg(long)]
    pub(crate) rig: Option<PathBuf>,
    /// A clip to drive the rig: a keyframe clip (.json), motion capture (.bvh) or an FBX animation (.fbx, its first stack), retargeted by structure and joint name.
    #[arg(long, conflicts_with = "animation")]
    pub(crate) clip: Option<PathBuf>,
    /// The rig file's own animation, by name or index.
    #[arg(long)]
    pub(crate) animation: Option<String>,
    /// Comma-separated times in seconds.
    #[arg(
        long,
        value_delimiter = ',',
        allow_hyphen_values = true,
        conflicts_with = "frames",
        required_unless_present_any = ["frames", "job"]
    )]
    pub(crate) times: Option<Vec<f64>>,
    /// Frames (a frame range); a BVH's frame 0 is its first motion line.
    #[arg(long)]
    pub(crate) frames: Option<String>,
    /// Frames per second for --frames (default: the BVH's rate, else 24).
    #[arg(long, requires = "frames")]
    pub(crate) fps: Option<f64>,
    /// Also print the skinned vertices of every primitive.
    #[arg(long)]
    pub(crate) vertices: bool,
    #[arg(long, value_enum)]
    pub(crate) skinning: Option<SkinningArg>,
}

/// The arguments of `kinetrace serve`.
#[derive(Debug, clap::Args)]
pub(crate) struct ServeArgs {
    /// `gc`: collect finished jobs by hand (what the running service does every
    /// --gc-interval), or with --dry-run list what would go.
    #[command(subcommand)]
    pub(crate) action: Option<ServeAction>,
    /// Address to listen on (port 0: any free port; the line `listening on` says which).
    #[arg(long, default_value = "127.0.0.1:8080")]
    pub(crate) addr: std::net::SocketAddr,
    /// Folder for all state: the database, uploads and outputs.
    #[arg(long, default_value = "kinetrace-data")]
    pub(crate) data: PathBuf,
    /// Jobs rendered at once.
    #[arg(long, default_value_t = 1)]
    pub(crate) workers: usize,
    /// Render threads per job (default: all cores shared among the workers).
    #[arg(long)]
    pub(crate) threads: Option<usize>,
    /// A file whose first line is the access token (else KINETRACE_TOKEN).
    #[arg(long)]
    pub(crate) token_file: Option<PathBuf>,
    /// Largest upload (one job with its files), in MiB.
    #[arg(long, default_value_t = 1024)]
    pub(crate) max_upload_mb: usize,
    /// Largest width x height x spp x frames of one job.
    #[arg(long, default_value_t = 1_000_000_000_000)]
    pub(crate) max_job_samples: u64,
    /// Most jobs queued or running at once.
    #[arg(long, default_value_t = 1000)]
    pub(crate) max_queued: i64,
    /// Refuse a job whose memory estimate is over this (e.g. 6G; default: half the
    /// machine's memory), at submission and before it renders.
    #[arg(long, value_parser = jobs::parse_size)]
    pub(crate) max_job_memory: Option<u64>,
    /// A read-only folder (absolute path) jobs may name files in by absolute path, read
    /// in place instead of uploaded; repeat for several.
    #[arg(long = "asset-root")]
    pub(crate) asset_roots: Vec<PathBuf>,
    /// Nice value of the render threads (0: the same priority as the HTTP side, which
    /// --http-threads already bounds; higher keeps HTTP latency lower under load but lets
    /// busy clients starve the renderer).
    #[arg(long, default_value_t = 0)]
    pub(crate) render_nice: i32,
    /// Where jobs render: `local` (the worker pool) or `slurm` (an sbatch array per job;
    /// needs sbatch, squeue, scontrol and scancel, and a data folder the nodes share).
    #[arg(long, value_enum, default_value = "local")]
    pub(crate) executor: ServeExecutor,
    /// slurm: frames per array task.
    #[arg(long, default_value_t = 4)]
    pub(crate) slurm_chunk: usize,
    /// slurm: the partition to submit to (default: the cluster's default).
    #[arg(long)]
    pub(crate) slurm_partition: Option<String>,
    /// A host name the service answers to besides localhost, 127.0.0.1 and [::1] (and the
    /// --addr IP); repeatable; '*' for any (behind a proxy that checks it).
    #[arg(long = "allowed-host")]
    pub(crate) allowed_hosts: Vec<String>,
    /// Most connections open at once; beyond it new ones get 503.
    #[arg(long, default_value_t = 512)]
    pub(crate) max_connections: usize,
    /// Seconds a client may take to send a request's head (and may stay idle between
    /// requests); then the connection is closed.
    #[arg(long, default_value_t = 30.0)]
    pub(crate) header_timeout: f64,
    /// Requests per second one client address may make (bursts of twice that); beyond it
    /// 429 with Retry-After. 0: no limit.
    #[arg(long, default_value_t = 100)]
    pub(crate) rate_limit: u32,
    /// Threads answering HTTP; the other cores render (default: a quarter of the cores,
    /// at least 1).
    #[arg(long)]
    pub(crate) http_threads: Option<usize>,
    #[command(flatten)]
    pub(crate) lifecycle: LifecycleArgs,
    /// Below this many MiB free on the data folder's file system, submissions get 507 and
    /// no new job starts.
    #[arg(long, default_value_t = 512)]
    pub(crate) min_free_mb: u64,
    /// Seconds between two runs of the collector (retention, --max-disk, unreferenced files).
    #[arg(long, default_value_t = 60.0)]
    pub(crate) gc_interval: f64,
}
