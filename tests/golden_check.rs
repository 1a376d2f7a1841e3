//! End to end: `kinetrace check` and `bless` on temporary copies of the golden cases. Each
//! test blesses a case, breaks it the way a rig or renderer change would, sees `check` fail
//! with exit code 3 and the right report entries, blesses again and sees it pass.

use crate::common;

use crate::common::golden;

use common::*;
use golden::*;
use serde_json::Value;

#[test]
fn a_perturbed_frame_fails_with_its_pixel_and_bless_makes_it_pass() {
    let tmp = tempfile::tempdir().unwrap();
    let case = case_copy(tmp.path(), "leg_keyframes");
    let report = tmp.path().join("report");
    // Not blessed yet: every frame says so.
    let (c, err, r) = check(&case, &report, &[]);
    assert_eq!(c, 3, "{err}");
    assert!(r["cases"][0]["frames"][0]["image_error"].as_str().unwrap().contains("run `kinetrace bless`"), "{r}");
    bless(&case);
    let (c, err, _) = check(&case, &report, &[]);
    assert_eq!(c, 0, "freshly blessed: {err}");
    // One golden pixel off by a visible amount: exact mode names the pixel.
    let golden_frame = case.join("frames/leg_keyframes.0009.exr");
    perturb_exr(&golden_frame, "G", 20, 11, 0.25);
    let (c, err, r) = check(&case, &report, &[]);
    assert_eq!(c, 3, "{err}");
    let frames = r["cases"][0]["frames"].as_array().unwrap();
    let bad: Vec<&serde_json::Value> = frames.iter().filter(|f| f["passed"] == false).collect();
    assert_eq!(bad.len(), 1, "{r:#}");
    assert_eq!(bad[0]["frame"], 9);
    let beauty = bad[0]["image"]["aovs"].as_array().unwrap().iter().find(|a| a["aov"] == "beauty").unwrap();
    assert_eq!((beauty["passed"].as_bool(), beauty["pixels_over"].as_u64()), (Some(false), Some(1)), "{beauty}");
    assert_eq!(beauty["max_at"], serde_json::json!([20, 11]));
    assert!(err.contains("frame 9: beauty: 1 pixel(s)"), "{err}");
    // The reports: JUnit names the frame's image test case; the pictures are there.
    let junit = std::fs::read_to_string(report.join("junit.xml")).unwrap();
    assert!(junit.contains("name=\"frame 0009 image\"") && junit.contains("<failure"), "{junit}");
    assert_eq!(junit.matches("<failure").count(), 1, "{junit}");
    for kind in ["golden", "new", "diff", "flip"] {
        assert!(report.join(format!("leg_keyframes/leg_keyframes.0009.{kind}.png")).is_file(), "{kind}");
    }
    // The same through --rendered: frames a farm rendered, compared without rendering.
    let rendered = tmp.path().join("rendered");
    let o = run(&["render", case.join("job.json").to_str().unwrap(), "--out", rendered.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (c, _, r2) = check(&case, &tmp.path().join("report2"), &["--rendered", rendered.to_str().unwrap()]);
    assert_eq!(c, 3);
    assert_eq!(r2["summary"]["frames_failed"], 1);
    // In tolerant mode one pixel is within 1 % of the frame but over the hard cap.
    edit_json(&case.join("case.json"), |v| v["compare"] = serde_json::json!({"mode": "tolerant", "hard_fail": 0.5}));
    assert_eq!(check(&case, &report, &[]).0, 0);
    edit_json(&case.join("case.json"), |v| v["compare"] = serde_json::json!({"mode": "tolerant", "hard_fail": 0.1}));
    let (c, _, r) = check(&case, &report, &[]);
    assert_eq!(c, 3);
    assert!(r.to_string().contains("over the hard limit 0.1"), "{r}");
    // Bless approves the new render: it passes again, also in exact mode.
    edit_json(&case.join("case.json"), |v| v.as_object_mut().unwrap().remove("compare").map(|_| ()).unwrap());
    bless(&case);
    assert_eq!(check(&case, &report, &[]).0, 0);
}

#[test]
fn a_rig_change_that_makes_limbs_intersect_fails_the_intersection_metrics() {
    let tmp = tempfile::tempdir().unwrap();
    let case = case_copy(tmp.path(), "torso_arm");
    let report = tmp.path().join("report");
    bless(&case);
    assert_eq!(check(&case, &report, &[]).0, 0);
    // The shoulder's axis flipped: the same clip now swings the arm into the torso.
    edit_json(&case.join("reach.rig.json"), |v| v["joints"][1]["axis"] = serde_json::json!([0, 0, -1]));
    let (c, err, r) = check(&case, &report, &[]);
    assert_eq!(c, 3, "{err}");
    let f = findings(&r, 24);
    assert!(f.iter().any(|m| m == "check intersection fails now but passed in golden"), "{f:?}");
    assert!(f.iter().any(|m| m.starts_with("new intersection: torso_arm#0 self")), "{f:?}");
    assert!(findings(&r, 0).is_empty(), "the rest pose is unchanged");
    let junit = std::fs::read_to_string(report.join("junit.xml")).unwrap();
    assert!(
        junit.contains("name=\"frame 0024 check intersection\"><failure")
            || junit.contains("frame 0024 check intersection\" time"),
        "{junit}"
    );
    assert!(report.join("torso_arm/torso_arm.0024.masks.png").is_file());
    // Nothing failing is blessed unseen: bless refuses, naming the frame and the check.
    let (c, err) = code(&["bless", case.to_str().unwrap()]);
    assert_eq!(c, 2, "{err}");
    assert!(err.contains("frame 24: check(s) intersection failed") && err.contains("--accept-failing"), "{err}");
    assert!(!std::fs::read_to_string(case.join("case.json")).unwrap().contains("expect_failing"));
    // --accept-failing records exactly that check on that frame (the case has 0, 12, 24).
    let (c, err) = code(&["bless", case.to_str().unwrap(), "--accept-failing"]);
    assert_eq!(c, 0, "{err}");
    let file: Value = serde_json::from_slice(&std::fs::read(case.join("case.json")).unwrap()).unwrap();
    assert_eq!(file["expect_failing"], serde_json::json!({"intersection": "24"}));
    let (c, err, r) = check(&case, &report, &[]);
    assert_eq!(c, 0, "{err}");
    assert!(err.contains("expected failure: intersection on frame(s) 24"), "listed as such: {err}");
    assert_eq!(r["cases"][0]["frames"][2]["expected_failures"], serde_json::json!(["intersection"]));
    let html = std::fs::read_to_string(report.join("index.html")).unwrap();
    assert!(html.contains("(expected failures: intersection)"), "the summary names them");
}

#[test]
fn a_failing_case_names_what_changed_in_its_job_before_the_pixels() {
    let tmp = tempfile::tempdir().unwrap();
    let case = case_copy(tmp.path(), "arm_twist_dqs");
    let report = tmp.path().join("report");
    bless(&case);
    let metrics: Value = serde_json::from_slice(&std::fs::read(case.join("metrics.json")).unwrap()).unwrap();
    let blessed = &metrics["blessed_job"];
    assert_eq!(blessed["spec"]["skinning"], "dqs", "the canonical spec is recorded: {blessed}");
    let inputs = blessed["inputs"].as_array().unwrap();
    assert!(inputs.iter().all(|i| i["sha256"].as_str().is_some_and(|h| h.len() == 64)), "{inputs:?}");
    assert_eq!(inputs[0]["field"], "rig.path");
    // The job changes: another skinning, and the rig file's bytes (a wider bone).
    edit_json(&case.join("job.json"), |v| v["skinning"] = "lbs".into());
    let rig = inputs[0]["name"].as_str().unwrap().to_string();
    edit_json(&case.join(&rig), |v| v["name"] = "renamed".into());
    let (c, err, r) = check(&case, &report, &[]);
    assert_eq!(c, 3, "{err}");
    let changes: Vec<&str> =
        r["cases"][0]["job_changes"].as_array().unwrap().iter().map(|c| c.as_str().unwrap()).collect();
    let file_name = std::path::Path::new(&rig).file_name().unwrap().to_str().unwrap().to_string();
    assert_eq!(changes, ["skinning: dqs -> lbs".to_string(), format!("rig {file_name} changed")]);
    // The CLI, the JUnit message and the HTML page put them before the pixel lines.
    let first = err.find("the job differs from the blessed job: skinning: dqs -> lbs").expect(&err);
    assert!(err[first..].contains(&format!("the job differs from the blessed job: rig {file_name} changed")));
    let pixel = err.find("  frame ").expect(&err);
    assert!(first < pixel, "{err}");
    let junit = std::fs::read_to_string(report.join("junit.xml")).unwrap();
    assert!(junit.contains("message=\"the job differs from the blessed job: skinning: dqs -&gt; lbs; rig "), "{junit}");
    let html = std::fs::read_to_string(report.join("index.html")).unwrap();
    let job = html.find("The job differs from the blessed job").expect("html names the job change");
    assert!(html[job..].contains("skinning: dqs -&gt; lbs"));
    assert!(html.contains("<th>golden values</th><th>now</th><th>new values</th>"), "golden and new side by side");
    eprintln!("{}", err.lines().take(6).collect::<Vec<_>>().join("\n"));
}

#[test]
fn a_volume_ratio_that_drops_fails_and_bless_approves_it() {
    let tmp = tempfile::tempdir().unwrap();
    let case = case_copy(tmp.path(), "arm_twist_dqs");
    let report = tmp.path().join("report");
    bless(&case);
    assert_eq!(check(&case, &report, &[]).0, 0);
    // DQS -> LBS: the twisted elbow collapses (the candy wrapper).
    edit_json(&case.join("job.json"), |v| v["skinning"] = "lbs".into());
    let (c, err, r) = check(&case, &report, &[]);
    assert_eq!(c, 3, "{err}");
    let f = findings(&r, 24);
    assert!(f.iter().any(|m| m.contains("volume ratio") && m.contains("further from 1 than golden")), "{f:?}");
    assert!(f.iter().any(|m| m.contains("cross-section ratio") && m.contains("below golden")), "{f:?}");
    assert!(findings(&r, 0).is_empty());
    // LBS fails the volume checks on the twisted frame: approving that is said out loud.
    let (c, err) = code(&["bless", case.to_str().unwrap(), "--accept-failing"]);
    assert_eq!(c, 0, "{err}");
    assert_eq!(check(&case, &report, &[]).0, 0);
}

#[test]
fn an_ik_goal_no_longer_reached_fails() {
    let tmp = tempfile::tempdir().unwrap();
    let case = case_copy(tmp.path(), "leg_ik");
    let report = tmp.path().join("report");
    bless(&case);
    assert_eq!(check(&case, &report, &[]).0, 0);
    // The last target moves out of the leg's reach.
    edit_json(&case.join("job.json"), |v| {
        v["clip"]["goals"][0]["target"]["keys"][2]["value"] = serde_json::json!([0.1, -1.5, 0.3]);
    });
    let (c, err, r) = check(&case, &report, &[]);
    assert_eq!(c, 3, "{err}");
    let f = findings(&r, 12);
    assert!(f.iter().any(|m| m.starts_with("IK goal foot is no longer reached")), "{f:?}");
    assert!(f.iter().any(|m| m == "check ik fails now but passed in golden"), "{f:?}");
    let (c, err) = code(&["bless", case.to_str().unwrap(), "--accept-failing"]);
    assert_eq!(c, 0, "{err}");
    assert_eq!(check(&case, &report, &[]).0, 0);
}

#[test]
fn metrics_only_cases_run_validate_and_expected_failures_hold() {
    let tmp = tempfile::tempdir().unwrap();
    let case = case_copy(tmp.path(), "arm_twist_lbs");
    let report = tmp.path().join("report");
    bless(&case);
    assert!(!case.join("frames").exists(), "a metrics-only case has no frames");
    let (c, err, r) = check(&case, &report, &[]);
    assert_eq!(c, 0, "{err}");
    assert!(r["cases"][0]["frames"][0]["image"].is_null());
    // DQS fixes the candy wrapper, which this case exists to show failing.
    edit_json(&case.join("job.json"), |v| v["skinning"] = "dqs".into());
    let (c, _, r) = check(&case, &report, &[]);
    assert_eq!(c, 3);
    let f = findings(&r, 24);
    assert!(f.iter().any(|m| m.contains("check local_volume passes, but the case expects it to fail")), "{f:?}");
    assert!(report.join("arm_twist_lbs/arm_twist_lbs.0024.masks.png").is_file());
}

#[test]
fn bless_refuses_to_overwrite_committed_golden_files_without_yes() {
    let tmp = tempfile::tempdir().unwrap();
    let case = case_copy(tmp.path(), "leg_ik");
    let git = |args: &[&str]| {
        let o = std::process::Command::new("git")
            .current_dir(tmp.path())
            .args(["-c", "user.name=t", "-c", "user.email=t@example.com"])
            .args(args)
            .output()
            .expect("git runs");
        assert!(o.status.success(), "git {args:?}: {}", String::from_utf8_lossy(&o.stderr));
    };
    git(&["init", "-q"]);
    bless(&case);
    git(&["add", "-A"]);
    git(&["commit", "-q", "-m", "golden"]);
    // Blessing the same render again changes nothing: no --yes needed.
    bless(&case);
    let frame = case.join("frames/leg_ik.0006.exr");
    let before = std::fs::read(&frame).unwrap();
    edit_json(&case.join("job.json"), |v| v["render"]["seed"] = 6.into());
    let (c, err) = code(&["bless", case.to_str().unwrap()]);
    assert_eq!(c, 2, "{err}");
    assert!(
        err.contains("tracked by git would change") && err.contains("--yes") && err.contains("leg_ik.0006.exr"),
        "{err}"
    );
    assert_eq!(std::fs::read(&frame).unwrap(), before, "nothing written");
    let (c, err) = code(&["bless", case.to_str().unwrap(), "--yes"]);
    assert_eq!(c, 0, "{err}");
    assert!(err.contains("changed") && err.contains("beauty"), "bless says what changed: {err}");
    assert_ne!(std::fs::read(&frame).unwrap(), before);
}

#[test]
fn bad_cases_exit_2_naming_the_file_and_field() {
    let tmp = tempfile::tempdir().unwrap();
    let report = tmp.path().join("report");
    let (c, err) = code(&["check", tmp.path().to_str().unwrap(), "--report", report.to_str().unwrap()]);
    assert_eq!(c, 2, "{err}");
    assert!(err.contains("no case.json"), "{err}");
    let case = case_copy(tmp.path(), "leg_ik");
    edit_json(&case.join("case.json"), |v| v["compare"] = serde_json::json!({"mode": "exact", "fail": -1}));
    let (c, err, r) = check(&case, &report, &[]);
    assert_eq!(c, 2, "{err}");
    assert!(err.contains("case.json: compare.fail: must be a number >= 0, got -1"), "{err}");
    assert_eq!(r["cases"][0]["error_kind"], "input");
    edit_json(&case.join("case.json"), |v| v["compare"] = serde_json::json!({"mode": "fuzzy"}));
    let (c, err, _) = check(&case, &report, &[]);
    assert_eq!(c, 2);
    assert!(err.contains("compare.mode") && err.contains("fuzzy"), "{err}");
}

#[test]
fn a_case_made_the_way_the_readme_says_blesses_checks_and_narrows_frames() {
    // A new case with its job inline in case.json, next to a rig and clip of its own.
    let tmp = tempfile::tempdir().unwrap();
    let case = tmp.path().join("golden/walk_lbs");
    std::fs::create_dir_all(&case).unwrap();
    for f in ["leg.rig.json", "walk.clip.json"] {
        std::fs::copy(repo().join("examples/leg_walk").join(f), case.join(f)).unwrap();
    }
    let mut job: serde_json::Value =
        serde_json::from_slice(&std::fs::read(repo().join("golden/leg_keyframes/job.json")).unwrap()).unwrap();
    job["name"] = "walk_lbs".into();
    let doc = serde_json::json!({"version": 1, "description": "walk cycle, LBS", "job": job, "frames": "1-24:8"});
    std::fs::write(case.join("case.json"), serde_json::to_vec_pretty(&doc).unwrap()).unwrap();
    let cases = tmp.path().join("golden");
    let (c, err) = code(&["bless", cases.to_str().unwrap()]);
    assert_eq!(c, 0, "{err}");
    assert!(
        err.contains("new") && case.join("frames/walk_lbs.0017.exr").is_file() && case.join("metrics.json").is_file()
    );
    let report = tmp.path().join("report");
    let (c, err, r) = check(&cases, &report, &[]);
    assert_eq!(c, 0, "{err}");
    assert_eq!(r["summary"]["frames"], 3);
    let (c, _, r) = check(&cases, &report, &["--frames", "9"]);
    assert_eq!(c, 0);
    assert_eq!(r["cases"][0]["frames"].as_array().unwrap().len(), 1);
    let (c, err, _) = check(&cases, &report, &["--frames", "2"]);
    assert_eq!(c, 2, "{err}");
    assert!(err.contains("none of the case's frames"), "{err}");
    for f in ["report.json", "junit.xml", "index.html"] {
        assert!(report.join(f).is_file(), "{f}");
    }
}
