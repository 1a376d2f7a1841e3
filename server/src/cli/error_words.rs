//! The error words: where the CLI turns the libraries' errors into sentences and exit codes
//! (one outcome model, `jobs::outcome`).

use anyhow::Result;
use jobs::JobError;
use jobs::{FieldPath, Segment};

/// Maps an error to the documented exit code: bad input 2, any other failure 1 (a run whose
/// checks failed is not an error; it exits 3 from [`super::run`]).
pub(crate) fn exit_code_of(e: &anyhow::Error) -> u8 {
    use jobs::{ChecksExit, Outcome};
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

/// A bad flag value: a problem naming the flag (exit code 2).
pub(crate) fn usage(flag: &str, message: String) -> anyhow::Error {
    jobs::Problem::field(flag.trim_start_matches("--").replace('-', "_"), message).into()
}

/// Seconds from a flag, checked.
pub(crate) fn seconds(flag: &str, s: f64) -> Result<std::time::Duration> {
    if s.is_finite() && s > 0.0 && s < 1e9 {
        Ok(std::time::Duration::from_secs_f64(s))
    } else {
        Err(usage(flag, format!("must be a positive number of seconds, got {s}")))
    }
}
