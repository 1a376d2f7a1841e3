//! Flamenco (Blender Studio's farm manager, v3): a custom job type, the JavaScript "job
//! compiler" script the Manager loads from its `scripts/` folder. The type's settings
//! default to the exported job; `compileJob` makes one task per chunk (Flamenco's own
//! `frameChunker`) running `kinetrace render` through the worker's `exec` command, and a
//! `merge` task that depends on all of them, merges the job's `frames` setting and decides
//! the verdict on failed checks (the `checks` setting, [`super::ChecksPolicy`]).
//!
//! Flamenco specifics (its `internal/manager/job_compilers`): the job type's name is the
//! file name without `.js`; scripts see the globals `author`, `frameChunker`,
//! `frameCount`, `print` and `path`; `exec` runs an executable without a shell and belongs
//! to the `misc` task type, which every worker runs by default. Flamenco's frame grammar
//! has no steps and no negative frames, so a stepped job is written out as its frames
//! (`1,3,5,...`) and a job with negative frames is refused.

use serde::Serialize;
use serde_json::{Value, json};

use jobs::JobError;

use super::{FarmJob, contiguous_spec};

#[derive(Debug, Serialize)]
struct JobType {
    label: String,
    description: String,
    settings: Vec<Setting>,
}

#[derive(Debug, Serialize)]
struct Setting {
    key: &'static str,
    #[serde(rename = "type")]
    kind: &'static str,
    #[serde(skip_serializing_if = "Option::is_none")]
    subtype: Option<&'static str>,
    required: bool,
    default: Value,
    #[serde(skip_serializing_if = "Option::is_none")]
    propargs: Option<Value>,
    #[serde(skip_serializing_if = "Option::is_none")]
    choices: Option<Vec<&'static str>>,
    visible: &'static str,
    description: &'static str,
}

/// The compiler function: plain JavaScript, the same for every job (the job's own values
/// are the settings' defaults above it).
const COMPILE_JOB: &str = r#"
function compileJob(job) {
    const settings = job.settings;
    if (!(settings.chunk_size >= 1)) {
        throw `chunk_size must be at least 1, got ${settings.chunk_size}`;
    }
    const renderTasks = [];
    for (const chunk of frameChunker(settings.frames, settings.chunk_size)) {
        const args = ["render", settings.job_file, "--frames", chunk, "--out", settings.output_dir];
        if (settings.threads > 0) {
            args.push("--threads", String(settings.threads));
        }
        if (settings.checks !== "fail-task") {
            args.push("--checks", "report");
        }
        const task = author.Task(`render-${chunk}`, "misc");
        task.addCommand(author.Command("exec", { exe: settings.kinetrace, args: args }, frameCount(chunk)));
        job.addTask(task);
        renderTasks.push(task);
    }
    // The job's report from the chunk reports of these frames; fails naming the frames that
    // are missing, and (unless checks is "report") exits 3 when checks failed.
    const mergeArgs = ["merge", settings.output_dir, "--job", settings.job_name, "--frames", settings.frames];
    if (settings.checks === "report") {
        mergeArgs.push("--checks", "report");
    }
    const merge = author.Task("merge", "misc");
    merge.addCommand(author.Command("exec", { exe: settings.kinetrace, args: mergeArgs }));
    for (const task of renderTasks) {
        merge.addDependency(task);
    }
    job.addTask(merge);
}
"#;

/// The job type script.
pub fn export(job: &FarmJob) -> Result<String, JobError> {
    if job.frames.frames().iter().any(|&f| f < 0) {
        return Err(JobError::input(format!(
            "the job's frames {} include negative frames, which Flamenco's frame ranges cannot express",
            job.frames.spec()
        )));
    }
    let job_type = JobType {
        label: format!("kinetrace {}", job.name),
        description: format!("Renders and checks the kinetrace {}.", job.summary_line()),
        settings: vec![
            Setting {
                key: "job_file",
                kind: "string",
                subtype: Some("file_path"),
                required: true,
                default: job.job_file_str().into(),
                propargs: None,
                choices: None,
                visible: "submission",
                description: "The kinetrace job file",
            },
            Setting {
                key: "output_dir",
                kind: "string",
                subtype: Some("dir_path"),
                required: true,
                default: job.out_dir_str().into(),
                propargs: None,
                choices: None,
                visible: "submission",
                description: "Where the frames, frame records and chunk reports go",
            },
            Setting {
                key: "frames",
                kind: "string",
                subtype: None,
                required: true,
                default: contiguous_spec(job.frames.frames()).into(),
                propargs: None,
                choices: None,
                visible: "visible",
                description: "Frames to render. Examples: '47', '1-30', '3, 5-10, 47-327'",
            },
            Setting {
                key: "chunk_size",
                kind: "int32",
                subtype: None,
                required: true,
                default: job.chunk_size.into(),
                propargs: Some(json!({"min": 1})),
                choices: None,
                visible: "submission",
                description: "Frames per render task",
            },
            Setting {
                key: "threads",
                kind: "int32",
                subtype: None,
                required: false,
                default: job.threads.unwrap_or(0).into(),
                propargs: Some(json!({"min": 0})),
                choices: None,
                visible: "submission",
                description: "Render threads per task (0: all cores)",
            },
            Setting {
                key: "checks",
                kind: "string",
                subtype: None,
                required: true,
                default: match job.checks {
                    super::ChecksPolicy::Merge => "merge",
                    super::ChecksPolicy::Report => "report",
                    super::ChecksPolicy::FailTask => "fail-task",
                }
                .into(),
                propargs: None,
                choices: Some(vec!["merge", "report", "fail-task"]),
                visible: "submission",
                description: "Failed checks: 'merge' (render tasks succeed, the merge task fails naming the frames), 'report' (nothing fails, the verdict is in the report), 'fail-task' (the render task fails)",
            },
            Setting {
                key: "job_name",
                kind: "string",
                subtype: None,
                required: true,
                default: job.name.clone().into(),
                propargs: None,
                choices: None,
                visible: "hidden",
                description: "The job's name (its output file prefix), for the merge",
            },
            Setting {
                key: "kinetrace",
                kind: "string",
                subtype: None,
                required: true,
                default: job.kinetrace.clone().into(),
                propargs: None,
                choices: None,
                visible: "submission",
                description: "The kinetrace executable on the workers (a Manager variable such as {kinetrace} works too)",
            },
        ],
    };
    let job_type = serde_json::to_string_pretty(&job_type)
        .map_err(|e| JobError::input(format!("cannot write the Flamenco job type: {e}")))?;
    Ok(format!(
        "// kinetrace farm export for Flamenco (kinetrace {})\n// {}.\n// Put this file in the Manager's scripts/ folder; the job type is named after the file.\n\nconst JOB_TYPE = {job_type};\n{COMPILE_JOB}",
        env!("CARGO_PKG_VERSION"),
        job.summary_line()
    ))
}

#[cfg(test)]
mod tests {
    use super::super::test_job::job;
    use super::*;

    /// The JOB_TYPE literal is JSON; read it back.
    fn job_type(script: &str) -> Value {
        let start = script.find("const JOB_TYPE = ").unwrap() + "const JOB_TYPE = ".len();
        let end = script[start..].find("};\n").unwrap() + start + 1;
        serde_json::from_str(&script[start..end]).unwrap()
    }

    #[test]
    fn settings_default_to_the_job() {
        let s = export(&job("1-9:2", 2)).unwrap();
        let t = job_type(&s);
        let setting = |k: &str| t["settings"].as_array().unwrap().iter().find(|s| s["key"] == k).unwrap().clone();
        assert_eq!(setting("frames")["default"], "1,3,5,7,9");
        assert_eq!(setting("chunk_size")["default"], 2);
        assert_eq!(setting("kinetrace")["default"], "/opt/kinetrace/bin/kinetrace");
        assert!(s.contains("function compileJob(job)"));
    }

    #[test]
    fn refuses_negative_frames() {
        let e = export(&job("-2-3", 2)).unwrap_err().to_string();
        assert!(e.contains("negative"), "{e}");
    }
}
