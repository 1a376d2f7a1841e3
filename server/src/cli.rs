//! Command-line arguments and what each command does.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use clap::{Parser, Subcommand, ValueEnum};
use jobs::pose::{PoseJobRequest, PoseRequest, PoseTimes, pose, pose_job};
use jobs::{FrameSet, JobError, RunOptions, load_job, run_job};

use crate::progress::CliProgress;

#[derive(Debug, Parser)]
#[command(name = "kinetrace", version, about = "Render and validate skeletal animation clips")]
pub struct Cli {
    /// More log output (repeat for more).
    #[arg(short, long, global = true, action = clap::ArgAction::Count)]
    pub verbose: u8,
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum SkinningArg {
    Rigid,
    Lbs,
    Dqs,
}

#[derive(Debug, Subcommand)]
pub enum Command {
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
    /// Measure the renderer's speed.
    Bench {
        #[command(subcommand)]
        what: BenchCommand,
    },
}

#[derive(Debug, Subcommand)]
pub enum BenchCommand {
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

/// Maps an error to the documented exit code.
pub fn exit_code_of(e: &anyhow::Error) -> u8 {
    match e.downcast_ref::<JobError>() {
        Some(j) if j.is_input() => 2,
        _ => 1,
    }
}

pub fn run(cli: Cli) -> Result<ExitCode> {
    match cli.command {
        Command::Render { job, frames, out, threads } => {
            let loaded = load_job(&job)?;
            let frames = frames
                .map(|f| FrameSet::parse(&f).map_err(|e| JobError::input(format!("--frames: {e}"))))
                .transpose()?;
            if threads == Some(0) {
                return Err(JobError::input("--threads must be at least 1").into());
            }
            let opts = RunOptions { frames, out_dir: out, threads };
            let out_dir = jobs::pipeline::output_dir(&loaded, &opts);
            let progress = CliProgress::new();
            let report = run_job(&loaded, &opts, &progress)?;
            progress.finish();
            let failed = &report.summary.frames_failed;
            tracing::info!(
                "rendered {} frame(s) to {} in {:.1} s",
                report.summary.frames_rendered,
                out_dir.display(),
                report.summary.total_seconds
            );
            if report.summary.passed {
                Ok(ExitCode::SUCCESS)
            } else {
                for f in report.frames.iter().filter(|f| !f.passed) {
                    for c in f.checks.iter().filter(|c| !c.passed) {
                        eprintln!("frame {}: check {} failed: {}", f.frame, c.check, c.message);
                    }
                }
                eprintln!(
                    "{} of {} frame(s) failed their checks; see {}",
                    failed.len(),
                    report.frames.len(),
                    out_dir.join("report.json").display()
                );
                Ok(ExitCode::from(3))
            }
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
                    let skinning = match skinning.unwrap_or(SkinningArg::Lbs) {
                        SkinningArg::Rigid => anim::Skinning::Rigid,
                        SkinningArg::Lbs => anim::Skinning::Lbs,
                        SkinningArg::Dqs => anim::Skinning::Dqs,
                    };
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
            let threads = threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
            let result = crate::bench::bench_rays(&mesh, &rays, threads)?;
            println!("{}", result.json_line());
            Ok(ExitCode::SUCCESS)
        }
        Command::Schema => {
            println!("{}", jobs::json_schema());
            Ok(ExitCode::SUCCESS)
        }
    }
}
