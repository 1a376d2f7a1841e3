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

use crate::error::JobError;

use super::{FarmJob, sh_join, sh_quote};

/// Settings only Slurm has.
#[derive(Debug, Clone, Default)]
pub struct SlurmOptions {
    /// `--partition` of the array and the merge (default: the cluster's default partition).
    pub partition: Option<String>,
}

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
    let log_dir = format!("{out}/logs");
    let render_log = format!("{log_dir}/{}.render.%A_%a.log", job.name);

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
# renders only what is missing. The merge runs once every task has ended and writes the
# job's report; it exits 1 naming the frames that are missing. Task exit codes: 0 ok,
# 2 bad input, 3 a check failed (neither is worth retrying), 1 worth retrying,
# 143 cancelled (finished frames are kept). Logs: OUT/logs/.
",
    );
    s.push_str(&format!("#SBATCH --job-name={name}\n"));
    s.push_str(&format!("#SBATCH --array=0-{}\n", chunks.len() - 1));
    if plain_for_sbatch_line(&render_log.replace('%', "")) {
        s.push_str(&format!("#SBATCH --output={render_log}\n"));
    }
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

    // Submission: the array, then the merge after it. `sbatch --wrap` runs its command
    // with /bin/sh, so the merge line is quoted for a POSIX shell here, once.
    let mut merge_cmd = vec![job.kinetrace.clone()];
    merge_cmd.extend(job.merge_args());
    let partition = opts.partition.as_ref().map(|p| format!(" --partition={p}")).unwrap_or_default();
    s.push_str("if [ -z \"${SLURM_ARRAY_TASK_ID:-}\" ]; then\n");
    s.push_str("    command -v sbatch >/dev/null || { echo \"kinetrace: sbatch not found; run this on a Slurm submit host\" >&2; exit 2; }\n");
    s.push_str("    mkdir -p \"$OUT/logs\"\n");
    // The job name holds only letters, digits and `_ - .` (the spec validates it), so it
    // needs no quoting inside the double quotes.
    s.push_str(&format!(
        "    array=$(sbatch --parsable --output=\"$OUT/logs/{}.render.%A_%a.log\" \"$@\" \"$0\")\n",
        job.name
    ));
    s.push_str("    array=${array%%;*}\n");
    s.push_str(&format!(
        "    merge=$(sbatch --parsable --dependency=\"afterany:$array\" --job-name={name}-merge{partition} \\\n        --output=\"$OUT/logs/{}.merge.%j.log\" \\\n        --wrap={})\n",
        job.name,
        sh_quote(&format!("exec {}", sh_join(&merge_cmd)?))?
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
    s.push_str("echo \"kinetrace: array task ${SLURM_ARRAY_JOB_ID:-?}_$SLURM_ARRAY_TASK_ID renders frames $FRAMES on $(hostname)\"\n");
    let threads = job.threads.map(|t| format!(" --threads {t}")).unwrap_or_default();
    s.push_str(&format!("exec \"$KINETRACE\" render \"$JOB\" --frames \"$FRAMES\" --out \"$OUT\"{threads}\n"));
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
        assert!(s.contains("#SBATCH --output=/farm/out/leg_walk/logs/leg_walk.render.%A_%a.log\n"));
        assert!(s.contains("JOB='/farm/jobs/leg walk/leg_walk.job.json'\n"));
        assert!(s.contains("--dependency=\"afterany:$array\""));
        assert!(s.contains("exec \"$KINETRACE\" render \"$JOB\" --frames \"$FRAMES\" --out \"$OUT\"\n"));
        assert!(!s.contains("--cpus-per-task"));
    }

    #[test]
    fn threads_and_partition_become_sbatch_options() {
        let mut j = job("1-48:2", 5);
        j.threads = Some(4);
        let s = export(&j, &SlurmOptions { partition: Some("render".into()) }).unwrap();
        assert!(s.contains("#SBATCH --cpus-per-task=4\n#SBATCH --partition=render\n"), "{s}");
        assert!(s.contains("--frames \"$FRAMES\" --out \"$OUT\" --threads 4\n"));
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
