//! The Slurm commands the service runs (`sbatch`, `squeue`, `scontrol`, `scancel`) and the
//! reading of their output. Slurm has no stable library API, only these commands; their
//! machine-readable forms are used (`sbatch --parsable`, `squeue -h -r -o`, `scontrol -o`).
//! Parsing is kept apart from running, so it is unit-tested without a cluster.

use std::path::Path;
use std::process::Command;

/// Why a Slurm command did not give what the service needs.
#[derive(Debug, thiserror::Error)]
pub(crate) enum SlurmError {
    /// The command could not be started.
    #[error("cannot run {command}: {source} (is Slurm installed, is it on PATH?)")]
    NotRunnable {
        /// `sbatch`, `squeue`, ...
        command: String,
        /// Why it could not start.
        source: std::io::Error,
    },
    /// The command ran and exited unsuccessfully.
    #[error("{command} failed ({status}): {stderr}")]
    Failed {
        /// `sbatch`, `squeue`, ...
        command: String,
        /// How it exited.
        status: std::process::ExitStatus,
        /// What it said on stderr, trimmed.
        stderr: String,
    },
    /// `sbatch --parsable` printed something that is not a job id.
    #[error("sbatch printed no job id: {stdout:?}")]
    NoJobId {
        /// What it printed, trimmed.
        stdout: String,
    },
}

/// What one array task is doing, as Slurm says it (`JobState`), reduced to what the
/// service acts on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Phase {
    /// Waiting, held, suspended or being requeued: it will still run.
    Waiting,
    Running,
    /// Ended with exit code 0.
    Completed,
    /// `scancel`ed (or preempted away).
    Cancelled,
    /// Any other end: a non-zero exit, a time limit, a node failure, out of memory.
    Failed,
}

/// Maps a Slurm `JobState` (squeue `%T`, scontrol `JobState=`) to a [`Phase`]. The names
/// are Slurm's job state codes (`man squeue`, JOB STATE CODES); an unknown one counts as
/// still waiting, so a newer Slurm's state never ends a job early.
pub(crate) fn phase(state: &str) -> Phase {
    match state.trim().trim_end_matches('+') {
        "RUNNING" | "COMPLETING" | "STAGE_OUT" | "SIGNALING" => Phase::Running,
        "COMPLETED" => Phase::Completed,
        "CANCELLED" | "PREEMPTED" | "REVOKED" => Phase::Cancelled,
        "FAILED" | "TIMEOUT" | "NODE_FAIL" | "OUT_OF_MEMORY" | "BOOT_FAIL" | "DEADLINE" | "SPECIAL_EXIT" => {
            Phase::Failed
        }
        _ => Phase::Waiting,
    }
}

/// One array task as `squeue` or `scontrol` shows it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct TaskState {
    /// The array index (the chunk); `None` for a line that names no single task.
    pub(crate) task: Option<usize>,
    pub(crate) phase: Phase,
    /// The Slurm state name as given (for messages).
    pub(crate) state: String,
    /// The exit code, once ended (`scontrol`'s `ExitCode=code:signal`).
    pub(crate) exit_code: Option<i32>,
    /// The signal that ended it, when one did.
    pub(crate) signal: Option<i32>,
}

/// The job id `sbatch --parsable` prints: `12345` or `12345;cluster`.
pub(crate) fn parse_sbatch(stdout: &str) -> Result<String, SlurmError> {
    let line = stdout.lines().map(str::trim).rfind(|l| !l.is_empty()).unwrap_or("");
    let id = line.split(';').next().unwrap_or("").trim();
    if !id.is_empty() && id.bytes().all(|b| b.is_ascii_digit()) {
        Ok(id.to_string())
    } else {
        Err(SlurmError::NoJobId { stdout: stdout.trim().to_string() })
    }
}

/// `squeue -h -r -j ARRAY -o '%i|%T'`: one line per task, `12345_3|RUNNING`; tasks still
/// pending as one range show as `12345_[4-7]|PENDING` (`-r` splits them, but some Slurm
/// versions keep the range while the array is being scheduled), which gives every index of
/// the range.
pub(crate) fn parse_squeue(stdout: &str) -> Vec<TaskState> {
    let mut out = Vec::new();
    for line in stdout.lines().map(str::trim).filter(|l| !l.is_empty()) {
        let Some((id, state)) = line.split_once('|') else { continue };
        let tasks = match id.split_once('_') {
            Some((_, idx)) => indices(idx),
            None => vec![None],
        };
        for task in tasks {
            out.push(TaskState {
                task,
                phase: phase(state),
                state: state.trim().to_string(),
                exit_code: None,
                signal: None,
            });
        }
    }
    out
}

/// `3` -> [3]; `[4-7]` -> [4, 5, 6, 7]; `[1,3-4%2]` -> [1, 3, 4] (the `%` limit dropped).
fn indices(s: &str) -> Vec<Option<usize>> {
    let s = s.trim().trim_start_matches('[').trim_end_matches(']');
    let s = s.split('%').next().unwrap_or("");
    let mut out = Vec::new();
    for part in s.split(',') {
        match part.split_once('-') {
            Some((a, b)) => {
                if let (Ok(a), Ok(b)) = (a.parse::<usize>(), b.parse::<usize>()) {
                    out.extend((a..=b.min(a + 100_000)).map(Some));
                }
            }
            None => out.push(part.parse().ok()),
        }
    }
    out
}

/// `scontrol -o show job ARRAY`: one line per task, `key=value` fields separated by spaces
/// (`JobId=12346 ArrayJobId=12345 ArrayTaskId=1 JobState=CANCELLED ... ExitCode=0:15`).
/// Slurm keeps ended jobs for `MinJobAge` (300 s by default), so this tells how each task
/// ended after `squeue` has forgotten it.
pub(crate) fn parse_scontrol(stdout: &str) -> Vec<TaskState> {
    let mut out = Vec::new();
    for line in stdout.lines().map(str::trim).filter(|l| l.contains("JobState=")) {
        let field =
            |key: &str| line.split_whitespace().find_map(|kv| kv.strip_prefix(key).and_then(|v| v.strip_prefix('=')));
        let state = field("JobState").unwrap_or("").to_string();
        let (exit_code, signal) = match field("ExitCode").and_then(|e| e.split_once(':')) {
            Some((c, s)) => (c.parse().ok(), s.parse().ok().filter(|&s: &i32| s != 0)),
            None => (None, None),
        };
        for task in field("ArrayTaskId").map_or(vec![None], indices) {
            out.push(TaskState { task, phase: phase(&state), state: state.clone(), exit_code, signal });
        }
    }
    out
}

/// Runs a Slurm command; its stdout, or an error with its stderr.
fn run(cmd: &mut Command) -> Result<String, SlurmError> {
    let command = cmd.get_program().to_string_lossy().into_owned();
    let out = match cmd.output() {
        Ok(out) => out,
        Err(source) => return Err(SlurmError::NotRunnable { command, source }),
    };
    if out.status.success() {
        Ok(String::from_utf8_lossy(&out.stdout).into_owned())
    } else {
        let stderr = String::from_utf8_lossy(&out.stderr).trim().to_string();
        Err(SlurmError::Failed { command, status: out.status, stderr })
    }
}

/// Submits an array script: `sbatch --parsable --output=LOG --comment=COMMENT [--array=..]
/// SCRIPT`. Returns the array's job id.
pub(crate) fn sbatch(
    script: &Path,
    log_pattern: &str,
    comment: &str,
    array: Option<&str>,
) -> Result<String, SlurmError> {
    let mut c = Command::new("sbatch");
    c.arg("--parsable").arg(format!("--output={log_pattern}")).arg(format!("--comment={comment}"));
    if let Some(a) = array {
        c.arg(format!("--array={a}"));
    }
    c.arg(script);
    parse_sbatch(&run(&mut c)?)
}

/// The array's tasks still queued or running (none: every task has ended).
pub(crate) fn squeue(array: &str) -> Result<Vec<TaskState>, SlurmError> {
    // squeue exits non-zero ("Invalid job id") for a job it has already forgotten.
    match run(Command::new("squeue").args(["-h", "-r", "-j", array, "-o", "%i|%T"])) {
        Ok(s) => Ok(parse_squeue(&s)),
        Err(SlurmError::Failed { stderr, .. }) if stderr.contains("Invalid job id") => Ok(Vec::new()),
        Err(e) => Err(e),
    }
}

/// How each task ended, while Slurm still remembers (empty when it has forgotten the job).
pub(crate) fn scontrol(array: &str) -> Vec<TaskState> {
    run(Command::new("scontrol").args(["-o", "show", "job", array])).map(|s| parse_scontrol(&s)).unwrap_or_default()
}

/// The arrays in the queue whose comment is `comment` (to find a submission the service
/// made but could not record before a crash): `squeue -h -o '%F|%k'`.
pub(crate) fn find_by_comment(comment: &str) -> Result<Option<String>, SlurmError> {
    let s = run(Command::new("squeue").args(["-h", "-o", "%F|%k"]))?;
    Ok(parse_comment_lines(&s, comment))
}

fn parse_comment_lines(stdout: &str, comment: &str) -> Option<String> {
    stdout
        .lines()
        .filter_map(|l| l.trim().split_once('|'))
        .find(|(_, c)| c.trim() == comment)
        .map(|(id, _)| id.to_string())
}

/// `scancel ARRAY`: Slurm sends the tasks SIGTERM (kinetrace stops at a tile boundary and
/// keeps its finished frames).
pub(crate) fn scancel(array: &str) -> Result<(), SlurmError> {
    run(Command::new("scancel").arg(array)).map(|_| ())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sbatch_parsable_gives_the_job_id() {
        assert_eq!(parse_sbatch("12345\n").unwrap(), "12345");
        assert_eq!(parse_sbatch("12345;cluster\n").unwrap(), "12345");
        assert!(parse_sbatch("sbatch: error: invalid partition\n").is_err());
        assert!(parse_sbatch("").is_err());
    }

    #[test]
    fn squeue_lines_and_pending_ranges_give_every_task() {
        let t = parse_squeue("12345_0|RUNNING\n12345_1|COMPLETING\n12345_[2-4%2]|PENDING\n\n");
        let got: Vec<(Option<usize>, Phase)> = t.iter().map(|t| (t.task, t.phase)).collect();
        assert_eq!(
            got,
            [
                (Some(0), Phase::Running),
                (Some(1), Phase::Running),
                (Some(2), Phase::Waiting),
                (Some(3), Phase::Waiting),
                (Some(4), Phase::Waiting)
            ]
        );
        assert_eq!(parse_squeue("777|PENDING\n")[0].task, None);
        assert!(parse_squeue("").is_empty());
        assert_eq!(indices("[1,3-4]"), [Some(1), Some(3), Some(4)]);
    }

    #[test]
    fn scontrol_one_liners_give_states_and_exit_codes() {
        let s = "JobId=101 ArrayJobId=100 ArrayTaskId=0 JobName=kinetrace-x UserId=root(0) JobState=COMPLETED Reason=None ExitCode=0:0 Command=/d/x.sbatch\n\
                 JobId=102 ArrayJobId=100 ArrayTaskId=1 JobName=kinetrace-x JobState=CANCELLED Reason=None ExitCode=0:15\n\
                 JobId=103 ArrayJobId=100 ArrayTaskId=2 JobName=kinetrace-x JobState=FAILED Reason=NonZeroExitCode ExitCode=2:0\n";
        let t = parse_scontrol(s);
        assert_eq!(t.len(), 3);
        assert_eq!((t[0].task, t[0].phase, t[0].exit_code, t[0].signal), (Some(0), Phase::Completed, Some(0), None));
        assert_eq!((t[1].task, t[1].phase, t[1].signal), (Some(1), Phase::Cancelled, Some(15)));
        assert_eq!(
            (t[2].task, t[2].phase, t[2].exit_code, t[2].state.as_str()),
            (Some(2), Phase::Failed, Some(2), "FAILED")
        );
        assert!(parse_scontrol("slurm_load_jobs error: Invalid job id specified\n").is_empty());
    }

    #[test]
    fn slurm_states_map_to_phases() {
        for (s, p) in [
            ("PENDING", Phase::Waiting),
            ("CONFIGURING", Phase::Waiting),
            ("REQUEUED", Phase::Waiting),
            ("SUSPENDED", Phase::Waiting),
            ("RUNNING", Phase::Running),
            ("COMPLETING", Phase::Running),
            ("COMPLETED", Phase::Completed),
            ("CANCELLED", Phase::Cancelled),
            ("CANCELLED+", Phase::Cancelled),
            ("FAILED", Phase::Failed),
            ("TIMEOUT", Phase::Failed),
            ("NODE_FAIL", Phase::Failed),
            ("OUT_OF_MEMORY", Phase::Failed),
            ("SOMETHING_NEW", Phase::Waiting),
        ] {
            assert_eq!(phase(s), p, "{s}");
        }
    }

    #[test]
    fn a_submission_is_found_by_its_comment() {
        let s = "200|kinetrace:job-a\n201|kinetrace:job-b\n";
        assert_eq!(parse_comment_lines(s, "kinetrace:job-b").as_deref(), Some("201"));
        assert_eq!(parse_comment_lines(s, "kinetrace:job-c"), None);
    }
}
