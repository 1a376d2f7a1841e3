//! The `kinetrace` command line: a thin front over the `jobs` crate.
//!
//! Exit codes: 0 success; 2 bad input or usage; 3 the run finished but a check failed;
//! 1 any other failure. Errors go to stderr as one sentence each: every problem of bad input
//! on its own line (`cli::error_lines` words them).

mod cli;
mod farm;
mod golden;
mod inspect;
mod paths;
mod progress;
mod serve;
mod signals;
mod submit;

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    let cli = match cli::Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            // Help and version are not errors.
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    progress::init_logging(cli.verbose);
    match cli::run(cli) {
        Ok(code) => code,
        Err(e) => {
            for line in cli::error_lines(&e) {
                eprintln!("error: {line}");
            }
            ExitCode::from(cli::exit_code_of(&e))
        }
    }
}
