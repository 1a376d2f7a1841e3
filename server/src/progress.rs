//! Progress for people and for logs: an indicatif bar when stderr is a terminal, plain
//! tracing lines (one per frame) when it is not (CI, farm logs).

use std::io::IsTerminal;

use indicatif::{ProgressBar, ProgressStyle};
use jobs::Progress;
use jobs::report::FrameReport;

pub fn init_logging(verbose: u8) {
    let default = match verbose {
        0 => "info",
        1 => "debug",
        _ => "trace",
    };
    let filter = tracing_subscriber::EnvFilter::try_from_env("KINETRACE_LOG")
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(default));
    tracing_subscriber::fmt().with_env_filter(filter).with_writer(std::io::stderr).with_target(false).init();
}

pub struct CliProgress {
    bar: Option<ProgressBar>,
}

impl CliProgress {
    pub fn new() -> Self {
        CliProgress { bar: std::io::stderr().is_terminal().then(ProgressBar::hidden) }
    }

    pub fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}

impl Progress for CliProgress {
    fn start(&self, total_frames: usize) {
        if let Some(bar) = &self.bar {
            bar.set_length(total_frames as u64);
            bar.set_style(
                ProgressStyle::with_template("{bar:40} {pos}/{len} frames  {elapsed} (eta {eta}) {msg}")
                    .expect("valid template"),
            );
            bar.set_draw_target(indicatif::ProgressDrawTarget::stderr());
        } else {
            tracing::info!("rendering {total_frames} frame(s)");
        }
    }

    fn frame_done(&self, f: &FrameReport) {
        match &self.bar {
            Some(bar) => {
                bar.set_message(format!("frame {} {:.0} ms", f.frame, f.timings_ms.total));
                bar.inc(1);
            }
            None => tracing::info!(
                "frame {} done in {:.0} ms ({} triangles, render {:.0} ms){}",
                f.frame,
                f.timings_ms.total,
                f.triangles,
                f.timings_ms.render,
                if f.passed { "" } else { ", checks FAILED" }
            ),
        }
    }
}
