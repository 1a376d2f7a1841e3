//! Open Job Description (the template format of AWS Deadline Cloud and the `openjd` CLI,
//! `specificationVersion: jobtemplate-2023-09`): one template per job with
//!
//! * job parameters `JobFile` and `OutputDir`, of type `PATH` so that Deadline Cloud's
//!   path mapping (and `openjd run --path-mapping-rules`) applies when the workers mount
//!   storage elsewhere; they have no default (`openjd run` refuses absolute `PATH`
//!   defaults) and are passed at submission (`-p JobFile=... -p OutputDir=...`, the
//!   exported job's values are in the file's header);
//! * job parameters `Frames`, `ChunkSize` and `Kinetrace`, defaulting to the exported job,
//!   so a submitter can change them without editing;
//! * a `Render` step whose task parameter `Frame` is a `CHUNK[INT]` over `{{Param.Frames}}`
//!   (the `TASK_CHUNKING` extension), `NONCONTIGUOUS` so stepped ranges stay one chunk
//!   (`1-7:2`; a contiguous constraint would cut them into single frames), each task
//!   running `kinetrace render JOB --frames {{Task.Param.Frame}}`;
//! * a `Merge` step after it running `kinetrace merge --frames {{Param.Frames}}`: it merges
//!   the frames this farm job was given, and decides the verdict on failed checks
//!   ([`super::ChecksPolicy`]; by default render tasks succeed and the merge exits 3).
//!
//! Cancelling notifies first (SIGTERM, then a grace period before SIGKILL), so a cancelled
//! task stops at a tile boundary and keeps its finished frames. kinetrace prints
//! `openjd_progress:` lines, which Deadline Cloud shows as the task's progress.

use serde::Serialize;

use jobs::JobError;

use super::{FarmJob, compact_spec};

/// Seconds between the SIGTERM of a cancel and the SIGKILL: enough for a render to reach
/// its next tile boundary and remove the partial frame.
pub const CANCEL_GRACE_SECONDS: u32 = 30;

#[derive(Debug, Serialize)]
#[serde(rename_all = "camelCase")]
struct JobTemplate {
    specification_version: &'static str,
    extensions: Vec<&'static str>,
    name: String,
    description: String,
    parameter_definitions: Vec<ParameterDefinition>,
    steps: Vec<Step>,
}

#[derive(Debug, Serialize)]
#[serde(rename_all = "camelCase")]
struct ParameterDefinition {
    name: &'static str,
    #[serde(rename = "type")]
    kind: &'static str,
    #[serde(skip_serializing_if = "Option::is_none")]
    object_type: Option<&'static str>,
    #[serde(skip_serializing_if = "Option::is_none")]
    data_flow: Option<&'static str>,
    #[serde(skip_serializing_if = "Option::is_none")]
    default: Option<serde_json::Value>,
    #[serde(skip_serializing_if = "Option::is_none")]
    min_value: Option<u64>,
    description: String,
}

#[derive(Debug, Serialize)]
#[serde(rename_all = "camelCase")]
struct Step {
    name: &'static str,
    description: &'static str,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    dependencies: Vec<Dependency>,
    #[serde(skip_serializing_if = "Option::is_none")]
    parameter_space: Option<ParameterSpace>,
    script: StepScript,
}

#[derive(Debug, Serialize)]
#[serde(rename_all = "camelCase")]
struct Dependency {
    depends_on: &'static str,
}

#[derive(Debug, Serialize)]
#[serde(rename_all = "camelCase")]
struct ParameterSpace {
    task_parameter_definitions: Vec<TaskParameter>,
}

#[derive(Debug, Serialize)]
#[serde(rename_all = "camelCase")]
struct TaskParameter {
    name: &'static str,
    #[serde(rename = "type")]
    kind: &'static str,
    range: &'static str,
    chunks: Chunks,
}

#[derive(Debug, Serialize)]
#[serde(rename_all = "camelCase")]
struct Chunks {
    default_task_count: &'static str,
    range_constraint: &'static str,
}

#[derive(Debug, Serialize)]
struct StepScript {
    actions: Actions,
}

#[derive(Debug, Serialize)]
#[serde(rename_all = "camelCase")]
struct Actions {
    on_run: Action,
}

#[derive(Debug, Serialize)]
struct Action {
    command: &'static str,
    args: Vec<String>,
    cancelation: Cancelation,
}

#[derive(Debug, Serialize)]
#[serde(rename_all = "camelCase")]
struct Cancelation {
    mode: &'static str,
    notify_period_in_seconds: u32,
}

fn cancelation() -> Cancelation {
    Cancelation { mode: "NOTIFY_THEN_TERMINATE", notify_period_in_seconds: CANCEL_GRACE_SECONDS }
}

/// The template as YAML.
pub fn export(job: &FarmJob) -> Result<String, JobError> {
    let frames = compact_spec(job.frames.frames());
    let mut render_args: Vec<String> = vec![
        "render".into(),
        "{{Param.JobFile}}".into(),
        "--frames".into(),
        "{{Task.Param.Frame}}".into(),
        "--out".into(),
        "{{Param.OutputDir}}".into(),
    ];
    if let Some(t) = job.threads {
        render_args.extend(["--threads".into(), t.to_string()]);
    }
    render_args.extend(job.checks.render_flags().iter().map(|w| w.to_string()));
    let mut merge_args: Vec<String> =
        vec!["merge".into(), "{{Param.OutputDir}}".into(), "--job".into(), job.name.clone()];
    merge_args.extend(["--frames".into(), "{{Param.Frames}}".into()]);
    merge_args.extend(job.checks.merge_flags().iter().map(|w| w.to_string()));
    let template = JobTemplate {
        specification_version: "jobtemplate-2023-09",
        extensions: vec!["TASK_CHUNKING"],
        name: format!("kinetrace {}", job.name),
        description: format!("Renders and checks the kinetrace {}.", job.summary_line()),
        parameter_definitions: vec![
            ParameterDefinition {
                // PATH without a default: a PATH default must be relative to the template's
                // folder (`openjd run` refuses absolute ones), and the workers need the
                // absolute path, so it is passed at submission.
                name: "JobFile",
                kind: "PATH",
                object_type: Some("FILE"),
                data_flow: Some("IN"),
                default: None,
                min_value: None,
                description: format!("The kinetrace job file (exported for {}).", job.job_file_str()),
            },
            ParameterDefinition {
                name: "OutputDir",
                kind: "PATH",
                object_type: Some("DIRECTORY"),
                data_flow: Some("OUT"),
                default: None,
                min_value: None,
                description: format!(
                    "Where the frames, frame records and chunk reports go (exported for {}).",
                    job.out_dir_str()
                ),
            },
            ParameterDefinition {
                name: "Frames",
                kind: "STRING",
                object_type: None,
                data_flow: None,
                default: Some(frames.clone().into()),
                min_value: None,
                description: format!("Frames to render (an Open Job Description range; the job's own: {frames})."),
            },
            ParameterDefinition {
                name: "ChunkSize",
                kind: "INT",
                object_type: None,
                data_flow: None,
                default: Some(job.chunk_size.into()),
                min_value: Some(1),
                description: "Frames per task.".into(),
            },
            ParameterDefinition {
                name: "Kinetrace",
                kind: "STRING",
                object_type: None,
                data_flow: None,
                default: Some(job.kinetrace.clone().into()),
                min_value: None,
                description: "The kinetrace executable on the workers.".into(),
            },
        ],
        steps: vec![
            Step {
                name: "Render",
                description: "One task per chunk of frames; frames that already exist and verify are skipped.",
                dependencies: vec![],
                parameter_space: Some(ParameterSpace {
                    task_parameter_definitions: vec![TaskParameter {
                        name: "Frame",
                        kind: "CHUNK[INT]",
                        range: "{{Param.Frames}}",
                        chunks: Chunks { default_task_count: "{{Param.ChunkSize}}", range_constraint: "NONCONTIGUOUS" },
                    }],
                }),
                script: StepScript {
                    actions: Actions {
                        on_run: Action {
                            command: "{{Param.Kinetrace}}",
                            args: render_args,
                            cancelation: cancelation(),
                        },
                    },
                },
            },
            Step {
                name: "Merge",
                description: "Joins the chunk reports of the job's Frames into the job's report; fails naming any missing frame, and decides the verdict on failed checks.",
                dependencies: vec![Dependency { depends_on: "Render" }],
                parameter_space: None,
                script: StepScript {
                    actions: Actions {
                        on_run: Action { command: "{{Param.Kinetrace}}", args: merge_args, cancelation: cancelation() },
                    },
                },
            },
        ],
    };
    let yaml = serde_yaml::to_string(&template)
        .map_err(|e| JobError::input(format!("cannot write the Open Job Description template: {e}")))?;
    let params = format!(
        "-p JobFile={} -p OutputDir={}",
        super::sh_quote(job.job_file_str())?,
        super::sh_quote(job.out_dir_str())?
    );
    Ok(format!(
        "# kinetrace farm export for Open Job Description (kinetrace {})\n# {}.\n# Failed checks: {}.\n# Check: openjd check FILE\n# Run locally: openjd run FILE {params}\n# Deadline Cloud: deadline bundle submit, with the same JobFile and OutputDir parameters\n{yaml}",
        env!("CARGO_PKG_VERSION"),
        job.summary_line(),
        job.checks.describe()
    ))
}

#[cfg(test)]
mod tests {
    use super::super::test_job::job;
    use super::*;

    #[test]
    fn template_has_the_chunked_render_and_the_merge() {
        let y = export(&job("1-48:2", 4)).unwrap();
        let doc: serde_yaml::Value = serde_yaml::from_str(&y).unwrap();
        assert_eq!(doc["specificationVersion"], "jobtemplate-2023-09");
        assert_eq!(doc["extensions"][0], "TASK_CHUNKING");
        let params = doc["parameterDefinitions"].as_sequence().unwrap();
        let param = |n: &str| params.iter().find(|p| p["name"] == n).unwrap().clone();
        assert_eq!(param("Frames")["default"], "1-47:2");
        assert_eq!(param("ChunkSize")["default"], 4);
        for (name, object, flow) in [("JobFile", "FILE", "IN"), ("OutputDir", "DIRECTORY", "OUT")] {
            let p = param(name);
            assert_eq!((p["type"].as_str(), p["objectType"].as_str()), (Some("PATH"), Some(object)), "{name}");
            assert_eq!(p["dataFlow"], flow);
            assert!(p.get("default").is_none(), "{name}: openjd run refuses absolute PATH defaults");
        }
        assert!(y.contains("# Run locally: openjd run FILE -p JobFile='/farm/jobs/leg walk/leg_walk.job.json' -p OutputDir=/farm/out/leg_walk\n"), "{y}");
        let render = &doc["steps"][0];
        let frame = &render["parameterSpace"]["taskParameterDefinitions"][0];
        assert_eq!(frame["type"], "CHUNK[INT]");
        assert_eq!(frame["chunks"]["rangeConstraint"], "NONCONTIGUOUS");
        assert_eq!(render["script"]["actions"]["onRun"]["args"][3], "{{Task.Param.Frame}}");
        assert_eq!(doc["steps"][1]["dependencies"][0]["dependsOn"], "Render");
        let merge: Vec<&str> = doc["steps"][1]["script"]["actions"]["onRun"]["args"]
            .as_sequence()
            .unwrap()
            .iter()
            .map(|a| a.as_str().unwrap())
            .collect();
        assert_eq!(merge, ["merge", "{{Param.OutputDir}}", "--job", "leg_walk", "--frames", "{{Param.Frames}}"]);
        let args = &render["script"]["actions"]["onRun"]["args"];
        assert_eq!((&args[6], &args[7]), (&"--checks".into(), &"report".into()));
    }
}
