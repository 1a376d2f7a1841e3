//! Slurm: one sbatch array script per job. Run with `bash`, it submits itself as an array
//! (task `i` renders chunk `i`) and then `kinetrace merge` as a job that depends on the
//! whole array (`afterany`, so the merge also runs, and names the missing frames, when a
//! task failed or was cancelled). Under `sbatch` it is the array task. The script is the
//! only file: chunks, paths and the merge command line are written into it.
//!
//! Slurm specifics handled here (`../shared/notes/farm.md` 6.1): a task is addressed as
//! `${ARRAY}_N`; `scancel` sends SIGTERM to the task's processes, so the task `exec`s
//! kinetrace (which then stops at a tile boundary and exits 143) rather than waiting on it
//! from a shell; Slurm expands `%` in `--output`, so paths holding one are refused.

use jobs::JobError;

use super::{FarmJob, sh_join, sh_quote};

/// Settings only Slurm has.
#[derive(Debug, Clone, Default)]
pub struct SlurmOptions {
    /// `--partition` of the array and the merge (default: the cluster's default partition).
    pub partition: Option<String>,
}

/// The bash function that turns the submission's `--array` option (Slurm's syntax:
/// `0-3,5,8-12:2%4`; default: every chunk) into the frames of those chunks, which the merge
/// then merges: re-running one chunk merges that chunk, not the job's whole range.
const ARRAY_FRAMES: &str = r#"# The frames of the array tasks an `--array=SPEC` among the arguments submits (default: all).
array_frames() {
    local spec="0-$((${#CHUNKS[@]} - 1))" a part lo hi step i frames=()
    while [ $# -gt 0 ]; do
        case "$1" in
            --array=*) spec=${1#--array=} ;;
            --array|-a) spec=${2:-}; shift ;;
            -a*) spec=${1#-a} ;;
        esac
        shift
    done
    spec=${spec%%\%*}
    IFS=, read -ra a <<<"$spec"
    for part in "${a[@]}"; do
        step=1
        if [[ $part == *:* ]]; then step=${part#*:}; part=${part%%:*}; fi
        lo=${part%%-*}; hi=${part#*-}
        if ! [[ $lo =~ ^[0-9]+$ && $hi =~ ^[0-9]+$ && $step =~ ^[1-9][0-9]*$ ]]; then
            echo "kinetrace: --array: cannot read '$spec' (expected e.g. 0-3,5 or 0-9:2)" >&2
            return 2
        fi
        for ((i = lo; i <= hi; i += step)); do
            if [ "$i" -ge "${#CHUNKS[@]}" ]; then
                echo "kinetrace: --array: task $i has no chunk (this job has ${#CHUNKS[@]})" >&2
                return 2
            fi
            frames+=("${CHUNKS[$i]}")
        done
    done
    (IFS=,; echo "${frames[*]}")
}

"#;

/// Characters a path may hold on an `#SBATCH` line, which sbatch reads without a shell.
fn plain_for_sbatch_line(s: &str) -> bool {
    s.chars().all(|c| c.is_ascii_alphanumeric() || "/._-+@,=:".contains(c))
}

/// Slurm job names end up in `squeue` columns and log file names; keep them to one word.
fn slurm_job_name(name: &str) -> String {
    format!("kinetrace-{name}")
}

/// The `sbatch` script of `job`; refuses paths and names that Slurm would misread.
pub fn export(job: &FarmJob, opts: &SlurmOptions) -> Result<String, JobError> {
    let out = job.out_dir_str();
    if out.contains('%') {
        return Err(JobError::field(
            "output_dir",
            format!("Slurm expands '%' in log paths, so the output folder {out} cannot be used with the slurm engine"),
        ));
    }
    if let Some(p) = &opts.partition
        && !plain_for_sbatch_line(p)
    {
        return Err(JobError::field("partition", format!("{p:?} is not a Slurm partition name")));
    }
    let chunks = job.chunks();
    let name = slurm_job_name(&job.name);

    let mut s = String::new();
    s.push_str("#!/bin/bash\n");
    s.push_str(&format!("# kinetrace farm export for Slurm (kinetrace {})\n", env!("CARGO_PKG_VERSION")));
    s.push_str(&format!("# {}.\n", job.summary_line()));
    s.push_str(
        "#
#   bash THIS_FILE [SBATCH_OPTION...]  submits the render array, then the merge after it
#                                      (e.g. `bash THIS_FILE --array=3` renders chunk 3 again)
#   sbatch THIS_FILE                   submits the render array only
#
# Array task i renders chunk i with `kinetrace render --frames CHUNK`. Frames whose files
# already exist and verify are skipped, so submitting again after a cancel or a failure
# renders only what is missing. The merge runs once every task has ended, over the frames
# of the array tasks submitted (all chunks, or those of --array=...), and writes the job's
# report; it exits 1 naming the frames that are missing. Task exit codes: 0 ok, 2 bad
# input, 3 a check failed (neither is worth retrying), 1 worth retrying, 143 cancelled
# (finished frames are kept). Logs: OUT/logs/ (each task makes the folder and appends its
# output there, so a plain `sbatch THIS_FILE` logs there too).
",
    );
    s.push_str(&format!("# Failed checks: {}.\n", job.checks.describe()));
    s.push_str(&format!("#SBATCH --job-name={name}\n"));
    s.push_str(&format!("#SBATCH --array=0-{}\n", chunks.len() - 1));
    // No `#SBATCH --output` into OUT/logs: under a plain `sbatch FILE` that folder may not
    // exist yet, and Slurm fails a task whose output file it cannot open. The task makes
    // the folder and appends its own output to the log (below).
    s.push_str("#SBATCH --open-mode=append\n");
    if let Some(t) = job.threads {
        s.push_str(&format!("#SBATCH --cpus-per-task={t}\n"));
    }
    if let Some(p) = &opts.partition {
        s.push_str(&format!("#SBATCH --partition={p}\n"));
    }
    s.push_str("set -euo pipefail\n\n");
    s.push_str(&format!("KINETRACE={}\n", sh_quote(&job.kinetrace)?));
    s.push_str(&format!("JOB={}\n", sh_quote(job.job_file_str())?));
    s.push_str(&format!("OUT={}\n", sh_quote(out)?));
    s.push_str("# Chunk i of the job's frames, as `kinetrace render --frames` reads them.\n");
    s.push_str("CHUNKS=(");
    for (i, c) in chunks.iter().enumerate() {
        if i > 0 {
            s.push_str(if i % 8 == 0 { "\n        " } else { " " });
        }
        s.push_str(&sh_quote(&c.spec)?);
    }
    s.push_str(")\n\n");
    s.push_str(ARRAY_FRAMES);

    // Submission: the array, then the merge after it. `sbatch --wrap` runs its command
    // with /bin/sh, so the merge line is quoted for a POSIX shell here, once; the frames
    // (digits, '-', ':' and ',' only) follow it unquoted.
    let mut merge_cmd = vec![job.kinetrace.clone()];
    merge_cmd.extend(job.merge_args("FRAMES"));
    let frames_at = merge_cmd.iter().position(|w| w == "FRAMES").expect("merge_args names the frames");
    let merge_after: Vec<String> = merge_cmd.split_off(frames_at + 1);
    merge_cmd.pop();
    let partition = opts.partition.as_ref().map(|p| format!(" --partition={p}")).unwrap_or_default();
    s.push_str("if [ -z \"${SLURM_ARRAY_TASK_ID:-}\" ]; then\n");
    s.push_str("    command -v sbatch >/dev/null || { echo \"kinetrace: sbatch not found; run this on a Slurm submit host\" >&2; exit 2; }\n");
    s.push_str("    mkdir -p \"$OUT/logs\"\n");
    s.push_str("    merge_frames=$(array_frames \"$@\") || exit 2\n");
    // The job name holds only letters, digits and `_ - .` (the spec validates it), so it
    // needs no quoting inside the double quotes.
    s.push_str(&format!(
        "    array=$(sbatch --parsable --output=\"$OUT/logs/{}.render.%A_%a.log\" \"$@\" \"$0\")\n",
        job.name
    ));
    s.push_str("    array=${array%%;*}\n");
    s.push_str(&format!(
        "    merge=$(sbatch --parsable --dependency=\"afterany:$array\" --job-name={name}-merge{partition} \\\n        --output=\"$OUT/logs/{}.merge.%j.log\" \\\n        --wrap={}\"$merge_frames\"{})\n",
        job.name,
        sh_quote(&format!("exec {} ", sh_join(&merge_cmd)?))?,
        if merge_after.is_empty() { String::new() } else { sh_quote(&format!(" {}", sh_join(&merge_after)?))? }
    ));
    s.push_str(&format!(
        "    echo \"kinetrace: submitted render array $array ({} chunk(s)) and merge job ${{merge%%;*}}\"\n",
        chunks.len()
    ));
    s.push_str("    exit 0\nfi\n\n");

    // The array task.
    s.push_str("if [ \"$SLURM_ARRAY_TASK_ID\" -ge \"${#CHUNKS[@]}\" ]; then\n");
    s.push_str(
        "    echo \"kinetrace: array task $SLURM_ARRAY_TASK_ID has no chunk (this job has ${#CHUNKS[@]})\" >&2\n",
    );
    s.push_str("    exit 2\nfi\n");
    s.push_str("FRAMES=${CHUNKS[$SLURM_ARRAY_TASK_ID]}\n");
    s.push_str(&format!(
        "mkdir -p \"$OUT/logs\"\nexec >>\"$OUT/logs/{}.render.${{SLURM_ARRAY_JOB_ID:-local}}_$SLURM_ARRAY_TASK_ID.log\" 2>&1\n",
        job.name
    ));
    s.push_str("echo \"kinetrace: array task ${SLURM_ARRAY_JOB_ID:-?}_$SLURM_ARRAY_TASK_ID renders frames $FRAMES on $(hostname)\"\n");
    let threads = job.threads.map(|t| format!(" --threads {t}")).unwrap_or_default();
    let checks: String = job.checks.render_flags().iter().map(|w| format!(" {w}")).collect();
    s.push_str(&format!("exec \"$KINETRACE\" render \"$JOB\" --frames \"$FRAMES\" --out \"$OUT\"{threads}{checks}\n"));
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::super::test_job::job;
    use super::*;

    #[test]
    fn array_covers_the_chunks() {
        let s = export(&job("1-10", 4), &SlurmOptions::default()).unwrap();
        assert!(s.starts_with("#!/bin/bash\n"));
        assert!(s.contains("#SBATCH --array=0-2\n"), "{s}");
        assert!(s.contains("CHUNKS=(1-4 5-8 9-10)\n"), "{s}");
        assert!(s.contains("#SBATCH --job-name=kinetrace-leg_walk\n"));
        assert!(!s.contains("#SBATCH --output"), "the logs folder may not exist when sbatch reads the file");
        assert!(s.contains("mkdir -p \"$OUT/logs\"\nexec >>\"$OUT/logs/leg_walk.render."));
        assert!(s.contains("JOB='/farm/jobs/leg walk/leg_walk.job.json'\n"));
        assert!(s.contains("--dependency=\"afterany:$array\""));
        assert!(
            s.contains("exec \"$KINETRACE\" render \"$JOB\" --frames \"$FRAMES\" --out \"$OUT\" --checks report\n")
        );
        assert!(s.contains("merge /farm/out/leg_walk --job leg_walk --frames '\"$merge_frames\")"), "{s}");
        assert!(!s.contains("--cpus-per-task"));
    }

    #[test]
    fn threads_and_partition_become_sbatch_options() {
        let mut j = job("1-48:2", 5);
        j.threads = Some(4);
        let s = export(&j, &SlurmOptions { partition: Some("render".into()) }).unwrap();
        assert!(s.contains("#SBATCH --cpus-per-task=4\n#SBATCH --partition=render\n"), "{s}");
        assert!(s.contains("--frames \"$FRAMES\" --out \"$OUT\" --threads 4 --checks report\n"));
        assert!(s.contains("CHUNKS=(1-9:2 11-19:2 "));
        assert!(s.contains("#SBATCH --array=0-4\n"));
    }

    #[test]
    fn refuses_what_slurm_would_misread() {
        let mut j = job("1-4", 2);
        j.out_dir = "/farm/out/100%".into();
        assert!(export(&j, &SlurmOptions::default()).unwrap_err().to_string().contains("'%'"));
        let e = export(&job("1-4", 2), &SlurmOptions { partition: Some("a b".into()) }).unwrap_err();
        assert_eq!(e.problems()[0].field.to_string(), "partition");
    }

    #[test]
    fn paths_with_spaces_stay_off_sbatch_lines() {
        let mut j = job("1-4", 2);
        j.out_dir = "/farm/out dir".into();
        let s = export(&j, &SlurmOptions::default()).unwrap();
        assert!(!s.contains("#SBATCH --output"), "{s}");
        assert!(s.contains("--output=\"$OUT/logs/leg_walk.render.%A_%a.log\""), "{s}");
    }
}
