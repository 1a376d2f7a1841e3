//! The `kinetrace` command line: the arguments (`args`), the error words and exit codes
//! (`error_words`), and one file per command that does more than call a library: `render`,
//! `merge`, `pose`, `bench`, `serve_command`. `check`, `bless`, `diff` and `validate` are in
//! `crate::golden`, `farm export` in `crate::farm`, `inspect` in `crate::inspect`, `submit`
//! in `crate::submit`.

mod args;
mod bench;
mod error_words;
mod merge;
mod pose;
mod ray_bench;
mod render;
mod serve_command;

use std::process::ExitCode;

use anyhow::Result;

pub(crate) use args::Cli;
use args::{BenchCommand, Command, ServeAction, ServeArgs};
pub(crate) use error_words::{error_lines, exit_code_of};

/// Runs the command `cli` names.
pub(crate) fn run(cli: Cli) -> Result<ExitCode> {
    match cli.command {
        Command::Render(a) => render::run(a),
        Command::Merge(a) => merge::run(a),
        Command::Pose(a) => pose::run(a),
        Command::Bench { what: BenchCommand::Rays { mesh, rays, threads } } => bench::rays(&mesh, &rays, threads),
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
            let check = |loaded: &jobs::LoadedJob| render::check_job_memory(loaded, max_job_memory);
            crate::golden::validate(&job, frames.as_deref(), out, !no_masks, &check)
        }
        Command::Farm { what } => crate::farm::run(what),
        Command::Serve(ServeArgs { action: Some(ServeAction::Gc { data, lifecycle, dry_run }), .. }) => {
            crate::serve::gc_command(&data, lifecycle.retention()?, lifecycle.max_disk_bytes()?, dry_run)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Serve(a) => serve_command::run(a),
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
