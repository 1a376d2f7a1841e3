//! `kinetrace farm export`: every engine's export is parsed and checked against its format
//! (Open Job Description with `openjd check`, the Kubernetes Job against the fields of
//! batch/v1 Job, the Flamenco job type compiled under node with a stand-in for Flamenco's
//! author API, the Slurm script with `bash -n` and its #SBATCH lines), and then the
//! commands each export would run are run for real on a tiny job, chunk by chunk, and
//! their frames compared bit for bit with one local render of the whole job.
//! (tests/farm/slurm.sh and tests/farm/openjd.sh run real Slurm and openjd.)

use crate::common;

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

use common::*;
use serde_json::Value;

const FRAMES: &str = "1-11:2";
const FRAME_LIST: [i64; 6] = [1, 3, 5, 7, 9, 11];

/// A tiny job (16x12 pixels, 1 sample) of the leg walk, in its own folder.
fn tiny_job(dir: &Path, out: &str) -> PathBuf {
    let ex = repo().join("examples/leg_walk");
    tiny_job_with_clip(dir, out, serde_json::json!({ "kind": "keyframes", "path": ex.join("walk.clip.json") }))
}

/// The frames of [`failing_job`] whose joint-limit check fails.
const FAILING_FRAMES: [i64; 3] = [7, 9, 11];

/// The tiny job with a knee that bends forward past its [-140, 0] degree range from
/// t = 0.25 s (frame 6 at 24 fps): frames 7, 9 and 11 fail their joint-limit check.
fn failing_job(dir: &Path, out: &str) -> PathBuf {
    let keys = serde_json::json!([{"time": 0, "value": -30}, {"time": 0.5, "value": 30}]);
    tiny_job_with_clip(
        dir,
        out,
        serde_json::json!({"kind": "keyframes", "channels": [{"joint": "knee", "keys": keys}]}),
    )
}

fn tiny_job_with_clip(dir: &Path, out: &str, clip: Value) -> PathBuf {
    let ex = repo().join("examples/leg_walk");
    let job = serde_json::json!({
        "version": 1,
        "name": "tiny_walk",
        "rig": { "path": ex.join("leg.rig.json") },
        "clip": clip,
        "frames": FRAMES,
        "render": { "width": 16, "height": 12, "spp": 1, "max_depth": 2, "seed": 3 },
        "output": { "dir": out }
    });
    let path = dir.join("tiny_walk.job.json");
    std::fs::write(&path, serde_json::to_string_pretty(&job).unwrap()).unwrap();
    path
}

/// The whole job rendered once locally: the frames every farm run must reproduce.
fn reference() -> &'static Path {
    static DIR: OnceLock<tempfile::TempDir> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let job = tiny_job(dir.path(), "out");
        let o = run(&["render", job.to_str().unwrap(), "--threads", "1"]);
        assert!(o.status.success(), "reference render failed: {}", stderr(&o));
        dir
    })
    .path()
}

fn exr_bytes(dir: &Path) -> BTreeMap<i64, Vec<u8>> {
    exr_bytes_of(dir, &FRAME_LIST)
}

fn exr_bytes_of(dir: &Path, frames: &[i64]) -> BTreeMap<i64, Vec<u8>> {
    frames
        .iter()
        .map(|f| {
            let p = dir.join(format!("tiny_walk.{f:04}.exr"));
            (*f, std::fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display())))
        })
        .collect()
}

/// The frames in `out` equal the local render's bit for bit, and the merged report is complete.
fn assert_same_frames_and_complete(out: &Path) {
    assert_eq!(exr_bytes(out), exr_bytes(&reference().join("out")), "farm frames differ from a local render");
    let report: Value = serde_json::from_slice(&std::fs::read(out.join("tiny_walk.report.json")).unwrap()).unwrap();
    let frames: Vec<i64> = report["frames"].as_array().unwrap().iter().map(|f| f["frame"].as_i64().unwrap()).collect();
    assert_eq!(frames, FRAME_LIST, "the merged report lists every frame once");
    let missing = &report["summary"]["frames_missing"];
    assert!(missing.is_null() || missing.as_array().is_some_and(|m| m.is_empty()), "missing: {missing}");
}

struct Export {
    dir: tempfile::TempDir,
    job: PathBuf,
    out: PathBuf,
    file: PathBuf,
}

fn export(engine: &str, chunk: &str, extra: &[&str]) -> Export {
    export_of(tiny_job, engine, chunk, extra)
}

fn export_of(make_job: fn(&Path, &str) -> PathBuf, engine: &str, chunk: &str, extra: &[&str]) -> Export {
    let dir = tempfile::tempdir().unwrap();
    let job = make_job(dir.path(), "out");
    let file = dir.path().join(format!("export.{engine}"));
    let mut args = vec!["farm", "export", "--engine", engine, job.to_str().unwrap(), "--chunk", chunk];
    args.extend(["--out", file.to_str().unwrap()]);
    args.extend(extra);
    let o = run(&args);
    assert!(o.status.success(), "export failed: {}", stderr(&o));
    assert!(stderr(&o).contains("wrote"), "{}", stderr(&o));
    let out = dir.path().join("out");
    Export { dir, job, out, file }
}

fn text(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap()
}

fn ok(o: &Output, what: &str) {
    assert!(o.status.success(), "{what} failed ({:?}):\n{}\n{}", o.status.code(), stdout(o), stderr(o));
}

// ---------------------------------------------------------------------------------------
// Slurm

/// sbatch options the script may set on #SBATCH lines (`man sbatch`, long forms).
const SBATCH_OPTIONS: &[&str] =
    &["job-name", "array", "output", "error", "open-mode", "cpus-per-task", "partition", "time", "mem"];

#[test]
fn slurm_script_is_valid_bash_with_valid_sbatch_lines() {
    let e = export("slurm", "4", &["--threads", "1"]);
    let script = text(&e.file);
    ok(&Command::new("bash").arg("-n").arg(&e.file).output().unwrap(), "bash -n");
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        assert_eq!(std::fs::metadata(&e.file).unwrap().permissions().mode() & 0o111, 0o111, "the script is executable");
    }
    // sbatch reads #SBATCH lines only before the first command.
    let mut options = BTreeMap::new();
    let mut seen_command = false;
    for line in script.lines().skip(1) {
        if let Some(opt) = line.strip_prefix("#SBATCH ") {
            assert!(!seen_command, "#SBATCH line after the first command: {line}");
            let (k, v) = opt.strip_prefix("--").and_then(|o| o.split_once('=')).expect("--option=value");
            assert!(SBATCH_OPTIONS.contains(&k), "unknown sbatch option {k}");
            options.insert(k.to_string(), v.to_string());
        } else if !line.trim().is_empty() && !line.starts_with('#') {
            seen_command = true;
        }
    }
    // 6 frames in chunks of 4: array tasks 0 and 1.
    assert_eq!(options["array"], "0-1");
    assert_eq!(options["job-name"], "kinetrace-tiny_walk");
    assert_eq!(options["cpus-per-task"], "1", "--threads 1 asks Slurm for one CPU per task");
    assert!(!options.contains_key("output"), "a plain `sbatch FILE` may run before OUT/logs exists");
}

#[test]
fn a_plain_sbatch_of_the_script_logs_into_a_logs_folder_it_makes() {
    // Under `sbatch FILE` (no submission half), Slurm starts the task with the array's
    // variables set, and nothing has made OUT/logs yet.
    let e = export("slurm", "4", &["--threads", "1"]);
    assert!(!e.out.exists());
    let o = Command::new("bash")
        .arg(&e.file)
        .env("SLURM_ARRAY_TASK_ID", "1")
        .env("SLURM_ARRAY_JOB_ID", "77")
        .env("KINETRACE_LOG", "info")
        .output()
        .unwrap();
    ok(&o, "array task 1");
    let log = e.out.join("logs/tiny_walk.render.77_1.log");
    let text = std::fs::read_to_string(&log).unwrap_or_else(|e| panic!("{}: {e}", log.display()));
    assert!(text.contains("array task 77_1 renders frames 9,11"), "{text}");
    assert!(e.out.join("tiny_walk.0011.exr").is_file());
}

/// A stand-in `sbatch` that records its arguments and prints a job id, so the submission
/// half of the script runs here without Slurm.
fn fake_sbatch(dir: &Path) -> PathBuf {
    let bin = dir.join("bin");
    std::fs::create_dir_all(&bin).unwrap();
    let log = dir.join("sbatch.calls");
    let sbatch = bin.join("sbatch");
    std::fs::write(
        &sbatch,
        format!(
            "#!/bin/bash\nprintf '%s\\n' \"$@\" > {log}.$$\necho ---  >> {log}.$$\ncat {log}.$$ >> {log}\nrm {log}.$$\nn=$(grep -c -- --- {log})\necho \"$((100 + n))\"\n",
            log = log.display()
        ),
    )
    .unwrap();
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&sbatch, std::fs::Permissions::from_mode(0o755)).unwrap();
    }
    bin
}

#[test]
fn slurm_script_submits_the_array_then_the_merge_and_its_tasks_render_the_job() {
    let e = export("slurm", "4", &[]);
    let bin = fake_sbatch(e.dir.path());
    let path = format!("{}:{}", bin.display(), std::env::var("PATH").unwrap_or_default());
    let o = Command::new("bash").arg(&e.file).arg("--time=5").env("PATH", &path).output().unwrap();
    ok(&o, "submission");
    assert!(stdout(&o).contains("submitted render array 101 (2 chunk(s)) and merge job 102"), "{}", stdout(&o));
    let calls = text(&e.dir.path().join("sbatch.calls"));
    let calls: Vec<Vec<&str>> = calls.split("---\n").filter(|c| !c.is_empty()).map(|c| c.lines().collect()).collect();
    assert_eq!(calls.len(), 2, "{calls:?}");
    // The array: the script itself, with the extra sbatch options passed through.
    assert!(calls[0].contains(&"--parsable") && calls[0].contains(&"--time=5"), "{:?}", calls[0]);
    assert_eq!(Path::new(calls[0].last().unwrap()), e.file);
    // The merge: after the whole array, whatever its tasks' exit codes.
    assert!(calls[1].contains(&"--dependency=afterany:101"), "{:?}", calls[1]);
    let wrap = calls[1].iter().find_map(|a| a.strip_prefix("--wrap=")).expect("--wrap");
    assert!(wrap.ends_with(" --frames 1-7:2,9,11"), "the merge merges the array's chunks: {wrap}");
    assert!(e.out.join("logs").is_dir(), "the log folder exists before sbatch opens logs in it");

    // The array tasks, as Slurm would start them, then the merge command line under sh.
    for task in 0..2 {
        let o = Command::new("bash")
            .arg(&e.file)
            .env("SLURM_ARRAY_TASK_ID", task.to_string())
            .env("SLURM_ARRAY_JOB_ID", "101")
            .output()
            .unwrap();
        ok(&o, &format!("array task {task}"));
    }
    let o = Command::new("bash").arg(&e.file).env("SLURM_ARRAY_TASK_ID", "2").output().unwrap();
    assert_eq!(o.status.code(), Some(2), "an index past the chunks is bad input: {}", stderr(&o));
    ok(&Command::new("sh").arg("-c").arg(wrap).output().unwrap(), "merge");
    assert_same_frames_and_complete(&e.out);

    // Submitting one chunk again (`--array=1`) merges that chunk's frames.
    std::fs::remove_file(e.dir.path().join("sbatch.calls")).unwrap();
    let o = Command::new("bash").arg(&e.file).arg("--array=1").env("PATH", &path).output().unwrap();
    ok(&o, "submission of chunk 1");
    let calls = text(&e.dir.path().join("sbatch.calls"));
    assert!(calls.contains(" --frames 9,11\n"), "{calls}");
    let o = Command::new("bash").arg(&e.file).arg("--array=5").env("PATH", &path).output().unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("task 5 has no chunk"), "{}", stderr(&o));
}

// ---------------------------------------------------------------------------------------
// Open Job Description

/// The openjd CLI, or `None` (skipped; under CI a failure).
fn openjd() -> Option<PathBuf> {
    test_support::require_tool(
        &["tests/peers/.venv-openjd/bin/openjd", "openjd"],
        "--help",
        "the openjd CLI (tests/farm/setup.sh installs it into tests/peers/.venv-openjd)",
    )
}

/// `openjd run` of an export with its job file and output folder as the PATH parameters
/// (plus `extra`), as a submitter passes them.
fn openjd_run(openjd: &Path, e: &Export, extra: &[&str]) -> Output {
    Command::new(openjd)
        .arg("run")
        .arg(&e.file)
        .arg("-p")
        .arg(format!("JobFile={}", e.job.display()))
        .arg("-p")
        .arg(format!("OutputDir={}", e.out.display()))
        .args(extra)
        .env("KINETRACE_LOG", "warn")
        .output()
        .unwrap()
}

/// The merged report's frames and failed frames.
fn merged(out: &Path) -> (Vec<i64>, Vec<i64>, Value) {
    let report: Value = serde_json::from_slice(&std::fs::read(out.join("tiny_walk.report.json")).unwrap()).unwrap();
    let frames = report["frames"].as_array().unwrap().iter().map(|f| f["frame"].as_i64().unwrap()).collect();
    let failed = report["summary"]["frames_failed"].as_array().unwrap().iter().map(|f| f.as_i64().unwrap()).collect();
    (frames, failed, report)
}

#[test]
fn openjd_template_passes_openjd_check_and_runs() {
    let e = export("openjd", "4", &[]);
    let doc: serde_yaml::Value = serde_yaml::from_str(&text(&e.file)).unwrap();
    assert_eq!(doc["specificationVersion"], "jobtemplate-2023-09");
    let params = doc["parameterDefinitions"].as_sequence().unwrap();
    let param = |n: &str| params.iter().find(|p| p["name"] == n).unwrap().clone();
    assert_eq!(param("Frames")["default"], FRAMES);
    assert_eq!((param("JobFile")["type"].as_str(), param("OutputDir")["type"].as_str()), (Some("PATH"), Some("PATH")));
    let header =
        format!("-p JobFile={} -p OutputDir={}", std::path::absolute(&e.job).unwrap().display(), e.out.display());
    assert!(text(&e.file).contains(&header), "the header says what to pass: {header}");
    let Some(openjd) = openjd() else { return };
    let o = Command::new(&openjd).arg("check").arg(&e.file).output().unwrap();
    ok(&o, "openjd check");
    assert!(stdout(&o).contains("passes validation checks"), "{}", stdout(&o));
    let o = openjd_run(&openjd, &e, &[]);
    ok(&o, "openjd run");
    assert!(stdout(&o).contains("Session ended successfully"), "{}", stdout(&o));
    assert_same_frames_and_complete(&e.out);
}

#[test]
fn openjd_run_of_a_clip_failing_a_check_renders_every_frame_and_the_merge_decides() {
    let Some(openjd) = openjd() else { return };
    // Default policy: every Render task succeeds, the Merge exits 3 naming the frames.
    let e = export_of(failing_job, "openjd", "2", &[]);
    let o = openjd_run(&openjd, &e, &[]);
    let log = stdout(&o);
    assert!(!o.status.success() && log.contains("Session ended with errors"), "{log}");
    let chunks = log.matches("Frame(CHUNK[INT]) =").count();
    assert_eq!(chunks, 3, "all three Render tasks ran: {log}");
    assert_eq!(log.matches("exited with code: 3").count(), 1, "only the Merge exits 3: {log}");
    assert!(log.contains("checks failed on 3 of 6 frame(s): 7,9,11"), "the Merge names the frames: {log}");
    let (frames, failed, _) = merged(&e.out);
    assert_eq!((frames, failed), (FRAME_LIST.to_vec(), FAILING_FRAMES.to_vec()), "every frame rendered and merged");

    // --checks report: the session succeeds; the verdict is in the report.
    let e = export_of(failing_job, "openjd", "2", &["--checks", "report"]);
    let o = openjd_run(&openjd, &e, &[]);
    assert!(o.status.success() && stdout(&o).contains("Session ended successfully"), "{}", stdout(&o));
    let (frames, failed, report) = merged(&e.out);
    assert_eq!((frames, failed), (FRAME_LIST.to_vec(), FAILING_FRAMES.to_vec()));
    assert_eq!(report["summary"]["passed"], false);

    // --checks fail-task: today's behaviour, the first failing chunk ends the session.
    let e = export_of(failing_job, "openjd", "2", &["--checks", "fail-task"]);
    let o = openjd_run(&openjd, &e, &[]);
    assert!(!o.status.success() && stdout(&o).contains("exited with code: 3"), "{}", stdout(&o));
    assert!(!stdout(&o).contains("checks failed on"), "the Merge did not run: {}", stdout(&o));
}

#[test]
fn openjd_run_of_a_frames_subset_merges_those_frames() {
    let Some(openjd) = openjd() else { return };
    let e = export("openjd", "2", &[]);
    let o = openjd_run(&openjd, &e, &["-p", "Frames=3-7:2"]);
    ok(&o, "openjd run -p Frames=3-7:2");
    assert!(stdout(&o).contains("Session ended successfully"), "{}", stdout(&o));
    let (frames, failed, report) = merged(&e.out);
    assert_eq!((frames, failed), (vec![3, 5, 7], vec![]));
    assert_eq!(report["frames_requested"], "3-7:2");
    assert!(!e.out.join("tiny_walk.0001.exr").exists(), "frames outside the subset are not rendered");
    assert_eq!(exr_bytes_of(&e.out, &[3, 5, 7]), exr_bytes_of(&reference().join("out"), &[3, 5, 7]));
}

#[test]
fn openjd_path_parameters_follow_path_mapping_rules() {
    let Some(openjd) = openjd() else { return };
    // The submitter's paths are under /mnt/studio; this worker has that storage at the
    // export's folder.
    let e = export("openjd", "4", &[]);
    let rules = serde_json::json!({
        "version": "pathmapping-1.0",
        "path_mapping_rules": [{
            "source_path_format": "POSIX",
            "source_path": "/mnt/studio",
            "destination_path": e.dir.path(),
        }]
    });
    let o = Command::new(&openjd)
        .arg("run")
        .arg(&e.file)
        .args(["-p", "JobFile=/mnt/studio/tiny_walk.job.json", "-p", "OutputDir=/mnt/studio/out"])
        .arg("--path-mapping-rules")
        .arg(rules.to_string())
        .env("KINETRACE_LOG", "warn")
        .output()
        .unwrap();
    ok(&o, "openjd run --path-mapping-rules");
    assert!(stdout(&o).contains("Session ended successfully"), "{}", stdout(&o));
    assert_same_frames_and_complete(&e.out);
}

// ---------------------------------------------------------------------------------------
// Flamenco

#[test]
fn flamenco_job_type_compiles_and_its_tasks_render_the_job() {
    let e = export("flamenco", "4", &[]);
    let Some(node) = test_support::require_tool(
        &["node", "nodejs"],
        "--version",
        "node (for the Flamenco job type; tests/farm/setup.sh)",
    ) else {
        return;
    };
    let compile = |settings: &str| {
        let o = Command::new(&node)
            .arg(repo().join("tests/farm/flamenco_compile.js"))
            .arg(&e.file)
            .arg(settings)
            .output()
            .unwrap();
        ok(&o, "compiling the Flamenco job type");
        serde_json::from_slice::<Value>(&o.stdout).unwrap()
    };
    let job = compile("{}");
    assert_eq!(job["settings"]["frames"], "1,3,5,7,9,11", "Flamenco's grammar has no steps");
    let tasks = job["tasks"].as_array().unwrap();
    let names: Vec<&str> = tasks.iter().map(|t| t["name"].as_str().unwrap()).collect();
    assert_eq!(names, ["render-1,3,5,7", "render-9,11", "merge"]);
    let merge = &tasks[2];
    assert_eq!(merge["dependencies"], serde_json::json!(["render-1,3,5,7", "render-9,11"]));
    for t in tasks {
        assert_eq!(t["type"], "misc", "exec belongs to the misc task type every worker runs");
        assert_eq!(t["commands"][0]["name"], "exec");
    }
    assert_eq!(tasks[0]["commands"][0]["totalStepCount"], 4);
    // Settings a submitter changes are honoured.
    let other = compile(r#"{"chunk_size": 1, "frames": "3-5", "threads": 2}"#);
    let args = &other["tasks"][0]["commands"][0]["parameters"]["args"];
    assert_eq!(other["tasks"].as_array().unwrap().len(), 4);
    assert_eq!(args[3], "3");
    assert_eq!(args.as_array().unwrap()[6..8], [Value::from("--threads"), Value::from("2")]);
    assert_eq!(args.as_array().unwrap()[8..], [Value::from("--checks"), Value::from("report")]);
    let merge_args = &other["tasks"][3]["commands"][0]["parameters"]["args"];
    assert_eq!(merge_args.as_array().unwrap()[4..], [Value::from("--frames"), Value::from("3-5")]);

    // Run the default job's tasks as a worker would (exec: no shell), dependencies first.
    for t in tasks {
        let params = &t["commands"][0]["parameters"];
        let args: Vec<&str> = params["args"].as_array().unwrap().iter().map(|a| a.as_str().unwrap()).collect();
        let o =
            Command::new(params["exe"].as_str().unwrap()).args(&args).env("KINETRACE_LOG", "warn").output().unwrap();
        ok(&o, &format!("task {}", t["name"]));
    }
    assert_same_frames_and_complete(&e.out);
}

// ---------------------------------------------------------------------------------------
// Kubernetes

/// The fields of the batch/v1 Job objects the export may use (Kubernetes 1.33 API
/// reference: Job, JobSpec, PodFailurePolicy, PodTemplateSpec, PodSpec, Container,
/// Volume), by the path of the object that holds them; `[]` marks list items.
fn batch_v1_job_fields() -> BTreeMap<&'static str, Vec<&'static str>> {
    BTreeMap::from([
        ("", vec!["apiVersion", "kind", "metadata", "spec", "status"]),
        ("metadata", vec!["name", "generateName", "namespace", "labels", "annotations"]),
        ("metadata.labels", vec!["*"]),
        (
            "spec",
            vec![
                "activeDeadlineSeconds",
                "backoffLimit",
                "backoffLimitPerIndex",
                "completionMode",
                "completions",
                "managedBy",
                "manualSelector",
                "maxFailedIndexes",
                "parallelism",
                "podFailurePolicy",
                "podReplacementPolicy",
                "selector",
                "successPolicy",
                "suspend",
                "template",
                "ttlSecondsAfterFinished",
            ],
        ),
        ("spec.podFailurePolicy", vec!["rules"]),
        ("spec.podFailurePolicy.rules[]", vec!["action", "onExitCodes", "onPodConditions"]),
        ("spec.podFailurePolicy.rules[].onExitCodes", vec!["containerName", "operator", "values"]),
        ("spec.podFailurePolicy.rules[].onPodConditions[]", vec!["type", "status"]),
        ("spec.template", vec!["metadata", "spec"]),
        ("spec.template.metadata", vec!["name", "labels", "annotations"]),
        ("spec.template.metadata.labels", vec!["*"]),
        (
            "spec.template.spec",
            vec![
                "activeDeadlineSeconds",
                "affinity",
                "containers",
                "initContainers",
                "nodeSelector",
                "restartPolicy",
                "securityContext",
                "serviceAccountName",
                "terminationGracePeriodSeconds",
                "tolerations",
                "volumes",
            ],
        ),
        (
            "spec.template.spec.containers[]",
            vec![
                "args",
                "command",
                "env",
                "envFrom",
                "image",
                "imagePullPolicy",
                "name",
                "resources",
                "securityContext",
                "volumeMounts",
                "workingDir",
            ],
        ),
        ("spec.template.spec.containers[].resources", vec!["limits", "requests", "claims"]),
        ("spec.template.spec.containers[].resources.requests", vec!["cpu", "memory", "ephemeral-storage"]),
        ("spec.template.spec.containers[].volumeMounts[]", vec!["mountPath", "name", "readOnly", "subPath"]),
        ("spec.template.spec.volumes[]", vec!["name", "persistentVolumeClaim", "hostPath", "emptyDir", "nfs"]),
        ("spec.template.spec.volumes[].persistentVolumeClaim", vec!["claimName", "readOnly"]),
    ])
}

/// Every key of `v` is a field of the object at `path`, recursively.
fn check_fields(v: &Value, path: &str, fields: &BTreeMap<&str, Vec<&str>>) {
    match v {
        Value::Object(map) => {
            let allowed = fields.get(path).unwrap_or_else(|| panic!("{path}: not an object in batch/v1 Job"));
            for (k, child) in map {
                if allowed != &["*"] {
                    assert!(allowed.contains(&k.as_str()), "{path}: {k} is not a field of batch/v1 Job");
                    let sub = if path.is_empty() { k.clone() } else { format!("{path}.{k}") };
                    check_fields(child, &sub, fields);
                } else {
                    assert!(child.is_string(), "{path}.{k}: label values are strings");
                }
            }
        }
        Value::Array(items) => {
            for item in items {
                if item.is_object() {
                    check_fields(item, &format!("{path}[]"), fields);
                }
            }
        }
        _ => {}
    }
}

fn is_dns_label(s: &str) -> bool {
    (1..=63).contains(&s.len())
        && s.bytes().all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'-')
        && !s.starts_with('-')
        && !s.ends_with('-')
}

#[test]
fn k8s_indexed_job_has_batch_v1_fields_and_its_pods_render_the_job() {
    let e = export("k8s", "4", &["--image", "registry.example/kinetrace:0.1", "--threads", "1"]);
    let doc: Value = serde_yaml::from_str(&text(&e.file)).unwrap();
    check_fields(&doc, "", &batch_v1_job_fields());
    assert_eq!(doc["apiVersion"], "batch/v1");
    assert_eq!(doc["kind"], "Job");
    assert!(is_dns_label(doc["metadata"]["name"].as_str().unwrap()));
    let spec = &doc["spec"];
    // The rules the API server enforces on what the export uses.
    assert_eq!(spec["completionMode"], "Indexed");
    assert_eq!(spec["completions"], 2);
    assert!(spec["parallelism"].as_u64().unwrap() <= 2);
    let pod = &spec["template"]["spec"];
    assert_eq!(pod["restartPolicy"], "Never", "podFailurePolicy needs restartPolicy Never");
    assert!(spec["backoffLimitPerIndex"].is_u64(), "FailIndex needs backoffLimitPerIndex");
    let containers: BTreeSet<&str> =
        pod["containers"].as_array().unwrap().iter().map(|c| c["name"].as_str().unwrap()).collect();
    for rule in spec["podFailurePolicy"]["rules"].as_array().unwrap() {
        assert!(["FailJob", "FailIndex", "Ignore", "Count"].contains(&rule["action"].as_str().unwrap()));
        if let Some(codes) = rule.get("onExitCodes") {
            assert!(containers.contains(codes["containerName"].as_str().unwrap()));
            assert_eq!(codes["operator"], "In");
            let values: Vec<i64> = codes["values"].as_array().unwrap().iter().map(|v| v.as_i64().unwrap()).collect();
            // The merge decides failed checks (pods exit 0 for them): only bad input fails
            // an index at once.
            assert_eq!(values, [2], "bad input is not retried");
        }
    }
    // With `--checks fail-task` a pod exits 3 for a failed check: not retried either.
    let strict = export("k8s", "4", &["--image", "registry.example/kinetrace:0.1", "--checks", "fail-task"]);
    let strict: Value = serde_yaml::from_str(&text(&strict.file)).unwrap();
    let codes = &strict["spec"]["podFailurePolicy"]["rules"][0]["onExitCodes"]["values"];
    assert_eq!(codes, &serde_json::json!([2, 3]), "{codes:?}");
    let container = &pod["containers"][0];
    assert_eq!(container["image"], "registry.example/kinetrace:0.1");
    assert_eq!(container["resources"]["requests"]["cpu"], "1");
    let command: Vec<&str> = container["command"].as_array().unwrap().iter().map(|c| c.as_str().unwrap()).collect();
    assert_eq!(command[..2], ["/bin/sh", "-c"]);

    // Each pod as Kubernetes starts it: the completion index picks the chunk.
    for index in 0..2 {
        let o = Command::new(command[0])
            .args(&command[1..])
            .env("JOB_COMPLETION_INDEX", index.to_string())
            .env("KINETRACE_LOG", "warn")
            .output()
            .unwrap();
        ok(&o, &format!("pod {index}"));
    }
    let o = Command::new(command[0]).args(&command[1..]).env("JOB_COMPLETION_INDEX", "2").output().unwrap();
    assert_eq!(o.status.code(), Some(2), "an index past the chunks fails its index: {}", stderr(&o));
    ok(&run(&["merge", e.out.to_str().unwrap(), "--job", "tiny_walk"]), "merge");
    assert_same_frames_and_complete(&e.out);
}

// ---------------------------------------------------------------------------------------
// Bad input

#[test]
fn bad_exports_are_refused_with_exit_code_2() {
    let dir = tempfile::tempdir().unwrap();
    let job = tiny_job(dir.path(), "out");
    let job = job.to_str().unwrap();
    let cases: [(&[&str], &str); 5] = [
        (&["--engine", "slurm", job, "--chunk", "0"], "--chunk"),
        (&["--engine", "k8s", job, "--chunk", "2"], "--image"),
        (&["--engine", "slurm", job, "--chunk", "2", "--image", "x"], "--image is only for the k8s engine"),
        (&["--engine", "openjd", "/no/such/job.json", "--chunk", "2"], "/no/such/job.json"),
        (
            &["--engine", "k8s", job, "--chunk", "2", "--image", "x", "--volume-claim", "data"],
            "--volume-claim: needs a mount",
        ),
    ];
    for (args, expect) in cases {
        let mut all = vec!["farm", "export"];
        all.extend(args);
        let o = run(&all);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(expect), "{args:?}: {}", stderr(&o));
    }
    // Without --out the export goes to stdout.
    let o = run(&["farm", "export", "--engine", "openjd", job, "--chunk", "3"]);
    ok(&o, "export to stdout");
    assert!(stdout(&o).contains("specificationVersion: jobtemplate-2023-09"));
}
