//! `kinetrace pose`: joint transforms (and skinned vertices) as JSON on stdout, binding the
//! clip exactly as `render` does.

use std::io::Write;
use std::process::ExitCode;

use anyhow::Result;
use jobs::{FrameSet, JobError};
use jobs::{PoseJobRequest, PoseRequest, PoseTimes, pose, pose_job};

use super::args::{PoseArgs, SkinningArg};

/// Runs `kinetrace pose`.
pub(crate) fn run(args: PoseArgs) -> Result<ExitCode> {
    let PoseArgs { job, rig, clip, animation, times, frames, fps, vertices, skinning } = args;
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
