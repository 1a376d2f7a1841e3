//! End to end: bad input exits with code 2 and one clear sentence; a failed check exits 3.

use crate::common;

use std::path::{Path, PathBuf};

use common::*;

/// Writes a job next to copies of the example's rig and clip, returning the job path.
fn job_with(dir: &Path, edit: impl FnOnce(&mut serde_json::Value)) -> PathBuf {
    let ex = repo().join("examples/leg_walk");
    for f in ["leg.rig.json", "walk.clip.json"] {
        std::fs::copy(ex.join(f), dir.join(f)).unwrap();
    }
    let mut job: serde_json::Value =
        serde_json::from_slice(&std::fs::read(ex.join("leg_walk.job.json")).unwrap()).unwrap();
    job["output"]["dir"] = "out".into();
    job["frames"] = "1-2".into();
    job["render"]["width"] = 32.into();
    job["render"]["height"] = 24.into();
    job["render"]["spp"] = 1.into();
    edit(&mut job);
    let p = dir.join("job.json");
    std::fs::write(&p, serde_json::to_vec_pretty(&job).unwrap()).unwrap();
    p
}

fn render_err(job: &Path) -> (i32, String) {
    let o = run(&["render", job.to_str().unwrap()]);
    (o.status.code().unwrap_or(-1), stderr(&o))
}

#[test]
fn the_small_job_itself_is_fine() {
    let dir = tempfile::tempdir().unwrap();
    let job = job_with(dir.path(), |_| {});
    let (code, err) = render_err(&job);
    assert_eq!(code, 0, "{err}");
    assert!(dir.path().join("out/leg_walk.0002.exr").is_file());
}

#[test]
fn malformed_json_names_the_file_and_line() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("broken.json");
    std::fs::write(&p, "{\n  \"version\": 1,\n  \"name\": \"x\"\n  \"rig\": {}\n}").unwrap();
    let (code, err) = render_err(&p);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("broken.json:4") && err.contains("not valid JSON"), "{err}");
}

type JobEdit = Box<dyn FnOnce(&mut serde_json::Value)>;

#[test]
fn field_errors_name_the_field_path() {
    let cases: Vec<(JobEdit, &str)> = vec![
        (Box::new(|j| j["render"]["spp"] = 0.into()), "render.spp: must be between 1 and 65536, got 0"),
        (Box::new(|j| j["render"]["width"] = "wide".into()), "render.width: invalid type: string \"wide\""),
        (Box::new(|j| j["render"]["samples"] = 4.into()), "render.samples: unknown field `samples`"),
        (Box::new(|j| j["frames"] = "10-1".into()), "frames: '10-1' is an empty range"),
        (Box::new(|j| j["frames"] = "1-5,3".into()), "frames: '1-5' and '3' overlap at frame 3"),
        (Box::new(|j| j["version"] = 2.into()), "version: must be 1, got 2"),
        (
            Box::new(|j| j["render"]["lights"][0]["direction"] = serde_json::json!([0, 0, 0])),
            "render.lights[0].direction: must not be the zero vector",
        ),
        (
            Box::new(
                |j| j["clip"] = serde_json::json!({"kind": "keyframes", "channels": [{"joint": "knee", "keys": [{"time": 0, "value": 1}, {"time": -2, "value": 3}]}]}),
            ),
            "clip.channels[0].keys[1].time: must be >= 0, got -2",
        ),
        (
            Box::new(
                |j| j["clip"] = serde_json::json!({"kind": "keyframes", "channels": [{"joint": "elbow", "keys": [{"time": 0, "value": 1}]}]}),
            ),
            "clip.channels[0].joint: the rig has no joint named 'elbow'",
        ),
        (
            Box::new(
                |j| j["clip"] = serde_json::json!({"kind": "keyframes", "channels": [{"joint": "knee", "keys": [{"time": "zero", "value": 1}]}]}),
            ),
            "clip.channels[0].keys[0].time: invalid type: string \"zero\", expected f64",
        ),
        (Box::new(|j| j["clip"] = serde_json::json!({"kind": "keyframez"})), "clip.kind: unknown kind `keyframez`"),
    ];
    for (edit, expected) in cases {
        let dir = tempfile::tempdir().unwrap();
        let job = job_with(dir.path(), edit);
        let (code, err) = render_err(&job);
        assert_eq!(code, 2, "expected exit 2 for `{expected}`, got {code}: {err}");
        assert!(err.contains(expected), "expected `{expected}` in: {err}");
        assert!(err.contains("job.json"), "the message names the file: {err}");
        assert_eq!(err.trim().lines().count(), 1, "one sentence: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
}

#[test]
fn every_wrong_value_is_printed_on_its_own_line() {
    let dir = tempfile::tempdir().unwrap();
    let job = job_with(dir.path(), |j| {
        j["render"]["spp"] = 0.into();
        j["render"]["lights"][0]["direction"] = serde_json::json!([0, 0, 0]);
    });
    let (code, err) = render_err(&job);
    assert_eq!(code, 2, "{err}");
    let lines: Vec<&str> = err.trim().lines().collect();
    assert_eq!(lines.len(), 2, "two problems, two lines: {err}");
    assert!(lines[0].ends_with("job.json: render.spp: must be between 1 and 65536, got 0"), "{err}");
    assert!(lines[1].ends_with("job.json: render.lights[0].direction: must not be the zero vector"), "{err}");
}

#[test]
fn pose_names_the_flag_of_a_wrong_option() {
    let rig = repo().join("examples/leg_walk/leg.rig.json");
    let rig = rig.to_str().unwrap();
    let o = run(&["pose", "--rig", rig, "--animation", "nope", "--times", "0"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--animation: rig 'leg' has no animation 'nope'"), "{}", stderr(&o));
    let o = run(&["pose", "--rig", rig, "--clip", "/nonexistent.clip.json", "--times", "0"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--clip: no such file: /nonexistent.clip.json"), "{}", stderr(&o));
}

#[test]
fn missing_files_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let (code, err) = render_err(&dir.path().join("nope.json"));
    assert_eq!(code, 2);
    assert!(err.contains("nope.json") && err.contains("cannot read the job file"), "{err}");

    let job = job_with(dir.path(), |j| j["rig"]["path"] = "missing.glb".into());
    let (code, err) = render_err(&job);
    assert_eq!(code, 2);
    assert!(err.contains("rig.path: no such file") && err.contains("missing.glb"), "{err}");

    let job = job_with(dir.path(), |j| j["clip"]["path"] = "gone.clip.json".into());
    let (code, err) = render_err(&job);
    assert_eq!(code, 2);
    assert!(err.contains("gone.clip.json") && err.contains("cannot read"), "{err}");
}

#[test]
fn bad_command_line_arguments_exit_2() {
    let o = run(&["render", example_job().to_str().unwrap(), "--frames", "5-x"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--frames: '5-x'"), "{}", stderr(&o));
    let o = run(&["render", example_job().to_str().unwrap(), "--threads", "0"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--threads: must be between 1 and 1024, got 0"), "{}", stderr(&o));
    let o = run(&["frobnicate"]);
    assert_eq!(o.status.code(), Some(2));
    let o = run(&["pose", "--rig", "/nonexistent.glb", "--times", "0"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--rig: no such file"), "{}", stderr(&o));
}

#[test]
fn a_failed_check_exits_3_with_the_reason() {
    let dir = tempfile::tempdir().unwrap();
    // The knee bends forward, past its [-140, 0] degree range.
    let job = job_with(dir.path(), |j| {
        j["clip"] = serde_json::json!({"kind": "keyframes", "channels": [{"joint": "knee", "keys": [{"time": 0, "value": 0}, {"time": 1, "value": 40}]}]});
    });
    let (code, err) = render_err(&job);
    assert_eq!(code, 3, "{err}");
    assert!(err.contains("joint_limits") && err.contains("knee"), "{err}");
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("out/leg_walk.report.json")).unwrap()).unwrap();
    assert_eq!(report["summary"]["passed"], false);
    assert_eq!(report["summary"]["frames_failed"], serde_json::json!([1, 2]));
    // The frames were still written.
    assert!(dir.path().join("out/leg_walk.0002.exr").is_file());
}

#[test]
fn schema_is_json_schema_of_the_job() {
    let o = run(&["schema"]);
    assert!(o.status.success());
    let schema: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(schema["title"], "JobSpec");
    for field in ["version", "name", "rig", "clip", "frames", "fps", "skinning", "render", "checks", "output"] {
        assert!(schema["properties"][field].is_object(), "schema lacks {field}");
    }
    let required: Vec<&str> = schema["required"].as_array().unwrap().iter().map(|v| v.as_str().unwrap()).collect();
    assert!(required.contains(&"rig") && required.contains(&"frames"));
}

#[test]
fn an_output_folder_that_cannot_be_made_exits_2_naming_the_field_or_flag_with_the_os_reason() {
    let dir = tempfile::tempdir().unwrap();
    let job = job_with(dir.path(), |j| j["output"]["dir"] = "/proc/nope/out".into());
    let (code, err) = render_err(&job);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("output.dir: cannot create /proc/nope/out: No such file or directory"), "{err}");
    let job = job_with(dir.path(), |_| {});
    let o = run(&["render", job.to_str().unwrap(), "--out", "/proc/nope/out"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--out: cannot create /proc/nope/out: No such file or directory"), "{}", stderr(&o));
    // farm export --out into a folder that is not there.
    let o = run(&[
        "farm",
        "export",
        "--engine",
        "openjd",
        job.to_str().unwrap(),
        "--chunk",
        "1",
        "--out",
        "/no/such/dir/x.yaml",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("--out: cannot write /no/such/dir/x.yaml: /no/such/dir: No such file or directory"),
        "{}",
        stderr(&o)
    );
    // submit --server without a scheme is a usage error, not a failure worth retrying.
    let o = run(&["submit", job.to_str().unwrap(), "--server", "127.0.0.1:9"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--server: give an http:// URL"), "{}", stderr(&o));
}

#[test]
fn frames_past_the_clip_end_and_a_rig_without_a_skin_are_warned_about() {
    let dir = tempfile::tempdir().unwrap();
    // The keyframes end at 0.5 s, frame 12 at 24 fps.
    let job = job_with(dir.path(), |j| {
        j["frames"] = "11-14".into();
        j["clip"] = serde_json::json!({"kind": "keyframes", "channels": [{"joint": "knee",
            "keys": [{"time": 0, "value": -10}, {"time": 0.5, "value": -20}]}]});
    });
    let (code, err) = render_err(&job);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("warning: frames: 2 of the job's frames (13-14) are past the clip's end"), "{err}");
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("out/leg_walk.report.json")).unwrap()).unwrap();
    let warnings = report["warnings"].as_array().unwrap();
    assert!(warnings.iter().any(|w| w.as_str().unwrap().contains("past the clip's end")), "{warnings:?}");

    // One joint: its mesh moves rigidly, so the deformation checks have nothing to judge.
    let rig = serde_json::json!({"version": 1, "name": "stick", "joints": [
        {"name": "root", "type": "fixed", "bone": {"direction": [0, 1, 0], "length": 0.5, "radius": 0.05}}]});
    std::fs::write(dir.path().join("stick.rig.json"), rig.to_string()).unwrap();
    let job = job_with(dir.path(), |j| {
        j["rig"]["path"] = "stick.rig.json".into();
        j["clip"] = serde_json::json!({"kind": "rest"});
    });
    let o = run(&["validate", job.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stderr(&o).contains("warning: rig: ") && stderr(&o).contains("has no skin"), "{}", stderr(&o));
}

#[test]
fn every_shape_problem_of_a_job_file_comes_in_one_run() {
    let dir = tempfile::tempdir().unwrap();
    let job = job_with(dir.path(), |j| {
        j.as_object_mut().unwrap().remove("version");
        j["render"]["samples"] = 4.into();
        j["render"]["width"] = "wide".into();
        j["clip"] = serde_json::json!({"kind": "bvh", "scale": 0.01});
    });
    let (code, err) = render_err(&job);
    assert_eq!(code, 2, "{err}");
    let lines: Vec<&str> = err.trim().lines().collect();
    // Each line names the file and the field; none waits for the next run.
    for expected in [
        "job.json: missing field `version`",
        "job.json: render.samples: unknown field `samples`",
        "job.json: render.width: ",
        "job.json: clip: missing field `path`",
    ] {
        assert!(lines.iter().any(|l| l.contains(expected)), "expected `{expected}` in:\n{err}");
    }
    assert_eq!(lines.len(), 4, "one line per problem:\n{err}");
}

#[test]
fn rig_joints_that_a_mapped_clip_leaves_undriven_are_warned_about() {
    let dir = tempfile::tempdir().unwrap();
    let case = repo().join("golden/mocap_bvh");
    for f in ["mocap.rig.json", "kick.bvh"] {
        std::fs::copy(case.join(f), dir.path().join(f)).unwrap();
    }
    let mut job: serde_json::Value = serde_json::from_slice(&std::fs::read(case.join("job.json")).unwrap()).unwrap();
    // The map drives the pelvis and the hip; the knee and the ankle are left out.
    job["clip"]["joint_map"] = serde_json::json!({"pelvis": "pelvis", "hip": "hip"});
    job["output"]["dir"] = "out".into();
    let p = dir.path().join("job.json");
    std::fs::write(&p, job.to_string()).unwrap();
    let o = run(&["validate", p.to_str().unwrap()]);
    let err = stderr(&o);
    assert!(matches!(o.status.code(), Some(0 | 3)), "{err}");
    assert!(
        err.contains("warning: retarget: 2 rig joint(s) not driven by the clip keep their rest pose: knee, ankle"),
        "{err}"
    );
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("out/mocap_bvh.validate.json")).unwrap()).unwrap();
    let warnings = report["warnings"].to_string();
    assert!(warnings.contains("not driven by the clip"), "{warnings}");
}
