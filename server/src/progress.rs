//! Progress for people and for farm logs: an indicatif bar when stderr is a terminal; off a
//! terminal, one line per frame on stdout in the forms farm managers parse:
//!
//! ```text
//! kinetrace: frame 12 done (3/10) in 240 ms
//! openjd_progress: 30
//! ```
//!
//! (`openjd_progress: <percent>` is Open Job Description's progress message; Deadline,
//! Flamenco and Slurm logs keep the lines as they are.) Logs carry no ANSI colour codes off
//! a terminal or when `NO_COLOR` is set.

use std::io::{IsTerminal, Write};
use std::sync::atomic::{AtomicUsize, Ordering};

use indicatif::{ProgressBar, ProgressStyle};
use jobs::FrameReport;
use jobs::Progress;

pub(crate) fn init_logging(verbose: u8) {
    let default = match verbose {
        0 => "info",
        1 => "debug",
        _ => "trace",
    };
    let filter = tracing_subscriber::EnvFilter::try_from_env("KINETRACE_LOG")
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(default));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_target(false)
        .with_ansi(colour_allowed())
        .init();
}

/// Colour only on a terminal and only without `NO_COLOR` (<https://no-color.org>: any
/// non-empty value).
fn colour_allowed() -> bool {
    std::io::stderr().is_terminal() && std::env::var_os("NO_COLOR").is_none_or(|v| v.is_empty())
}

pub(crate) struct CliProgress {
    bar: Option<ProgressBar>,
    total: AtomicUsize,
    done: AtomicUsize,
}

impl CliProgress {
    pub(crate) fn new() -> Self {
        CliProgress {
            bar: std::io::stderr().is_terminal().then(ProgressBar::hidden),
            total: AtomicUsize::new(0),
            done: AtomicUsize::new(0),
        }
    }

    pub(crate) fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }

    /// One frame more is done: the bar moves, or the farm lines are printed.
    fn advance(&self, f: &FrameReport, what: &str) {
        let done = self.done.fetch_add(1, Ordering::SeqCst) + 1;
        let total = self.total.load(Ordering::SeqCst).max(done);
        match &self.bar {
            Some(bar) => {
                bar.set_message(format!("frame {} {what}", f.frame));
                bar.inc(1);
            }
            None => {
                let line = farm_lines(f.frame, done, total, what, f.passed);
                // A closed stdout (piped into `head`) must not stop the render.
                let mut out = std::io::stdout().lock();
                let _ = out.write_all(line.as_bytes()).and_then(|()| out.flush());
            }
        }
    }
}

/// The two progress lines of a finished frame.
fn farm_lines(frame: i64, done: usize, total: usize, what: &str, passed: bool) -> String {
    let percent = (done * 100).checked_div(total).unwrap_or(100);
    let failed = if passed { "" } else { ", checks FAILED" };
    format!("kinetrace: frame {frame} done ({done}/{total}) {what}{failed}\nopenjd_progress: {percent}\n")
}

impl Progress for CliProgress {
    fn start(&self, total_frames: usize) {
        self.total.store(total_frames, Ordering::SeqCst);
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
        self.advance(f, &format!("in {:.0} ms", f.timings_ms.total));
    }

    fn frame_skipped(&self, f: &FrameReport) {
        self.advance(f, "(finished earlier, skipped)");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn farm_lines_have_the_parsed_forms() {
        assert_eq!(
            farm_lines(12, 3, 10, "in 240 ms", true),
            "kinetrace: frame 12 done (3/10) in 240 ms\nopenjd_progress: 30\n"
        );
        assert!(farm_lines(1, 1, 1, "in 1 ms", false).contains("checks FAILED\nopenjd_progress: 100\n"));
    }
}
