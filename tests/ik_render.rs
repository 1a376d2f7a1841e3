//! End to end: IK clips rendered through the real `kinetrace render`, with the per-goal
//! numbers in the report; a subset of frames renders bit-identical pixels (the warm start is
//! deterministic); unreachable targets fail the `ik` check; a BVH walk with a foot pinned.

use crate::common;

use std::path::Path;

use common::{assets, kinetrace, repo, stderr};
use serde_json::Value;

fn ik_job() -> std::path::PathBuf {
    repo().join("examples/ik_reach/ik_reach.job.json")
}

fn render(job: &Path, out: &Path, extra: &[&str]) -> (i32, Value, String) {
    let mut cmd = kinetrace();
    cmd.arg("render").arg(job).arg("--out").arg(out).args(extra);
    let o = cmd.output().expect("kinetrace runs");
    // The job's report, `<name>.report.json` (whatever the job is called).
    let report = std::fs::read_dir(out)
        .into_iter()
        .flatten()
        .flatten()
        .find(|e| e.file_name().to_string_lossy().ends_with(".report.json"))
        .and_then(|e| std::fs::read_to_string(e.path()).ok())
        .map_or(Value::Null, |t| serde_json::from_str(&t).unwrap());
    (o.status.code().unwrap_or(-1), report, stderr(&o))
}

#[test]
fn foot_follows_its_path_and_the_report_has_per_goal_numbers() {
    let out = tempfile::tempdir().unwrap();
    let (code, report, err) = render(&ik_job(), out.path(), &[]);
    assert_eq!(code, 0, "render failed: {err}");
    let frames = report["frames"].as_array().unwrap();
    assert_eq!(frames.len(), 25);
    for f in frames {
        let ik = f["ik"].as_array().unwrap_or_else(|| panic!("frame {} has no ik numbers", f["frame"]));
        assert_eq!(ik.len(), 1);
        let g = &ik[0];
        assert_eq!(g["goal"], "foot");
        assert_eq!(g["solver"], "two_bone");
        assert_eq!(g["reached"], true, "frame {}: {g}", f["frame"]);
        assert!(g["residual"].as_f64().unwrap() < 1e-5, "frame {}: {g}", f["frame"]);
        assert!(g["iterations"].as_u64().unwrap() >= 1);
        let check = f["checks"].as_array().unwrap().iter().find(|c| c["check"] == "ik").expect("an ik check");
        assert_eq!(check["passed"], true);
        let limits = f["checks"].as_array().unwrap().iter().find(|c| c["check"] == "joint_limits").unwrap();
        assert_eq!(limits["passed"], true, "frame {}: {limits}", f["frame"]);
    }
    // Frame 6 is at 0.5 s, the second key: the target is that key's value exactly.
    let f6 = frames.iter().find(|f| f["frame"] == 6).unwrap();
    let t: Vec<f64> = f6["ik"][0]["target"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    assert!((t[0] - 0.1).abs() < 1e-12 && (t[1] - 0.24).abs() < 1e-12 && (t[2] - 0.05).abs() < 1e-12, "{t:?}");
    assert!(report["clip"].as_str().unwrap().starts_with("ik (1 goals)"));

    // One frame alone, in a fresh process: the same bytes as in the full run.
    let alone = tempfile::tempdir().unwrap();
    let (code, _, err) = render(&ik_job(), alone.path(), &["--frames", "17"]);
    assert_eq!(code, 0, "{err}");
    let a = std::fs::read(out.path().join("ik_reach.0017.exr")).unwrap();
    let b = std::fs::read(alone.path().join("ik_reach.0017.exr")).unwrap();
    assert!(a == b, "frame 17 rendered alone differs from frame 17 of the full run");
}

#[test]
fn unreachable_target_fails_the_ik_check() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(ik_job()).unwrap();
    let rig = repo().join("examples/ik_reach/leg.rig.json");
    let text = text
        .replace("\"leg.rig.json\"", &serde_json::to_string(&rig.display().to_string()).unwrap())
        .replace("[0.1, 0.24, 0.05]", "[0.1, 0.3, 1.5]")
        .replace("\"frames\": \"0-24\"", "\"frames\": \"5-7\"");
    let job = dir.path().join("far.job.json");
    std::fs::write(&job, text).unwrap();
    let out = dir.path().join("out");
    let (code, report, err) = render(&job, &out, &[]);
    assert_eq!(code, 3, "a failed check should exit with 3: {err}");
    let f6 = report["frames"].as_array().unwrap().iter().find(|f| f["frame"] == 6).unwrap();
    let g = &f6["ik"][0];
    assert_eq!(g["reached"], false);
    // The leg (0.86 long) stretches toward a target 1.61 from the hip.
    let residual = g["residual"].as_f64().unwrap();
    let hip: [f64; 3] = [0.1, 0.9, 0.0];
    let d = ((0.0f64).powi(2) + (0.3 - hip[1]).powi(2) + (1.5f64).powi(2)).sqrt();
    assert!((residual - (d - 0.86)).abs() < 1e-3, "residual {residual}, want {}", d - 0.86);
    let check = f6["checks"].as_array().unwrap().iter().find(|c| c["check"] == "ik").unwrap();
    assert_eq!(check["passed"], false);
    assert!(check["message"].as_str().unwrap().contains("foot"), "{check}");
}

#[test]
fn bad_ik_goal_names_the_field() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(ik_job()).unwrap();
    let rig = repo().join("examples/ik_reach/leg.rig.json");
    let text = text
        .replace("\"leg.rig.json\"", &serde_json::to_string(&rig.display().to_string()).unwrap())
        .replace("{ \"time\": 0.5,", "{ \"time\": -0.5,");
    let job = dir.path().join("bad.job.json");
    std::fs::write(&job, text).unwrap();
    let o = kinetrace().arg("render").arg(&job).arg("--out").arg(dir.path().join("o")).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(e.contains("clip.goals[0].target.keys[1].time: must be >= 0, got -0.5"), "{e}");
}

/// The world position of `joint` at `frame` of the BVH's own clip, from `kinetrace pose`.
fn bvh_joint(bvh: &Path, joint: &str, frames: &str, fps: f64) -> Vec<[f64; 3]> {
    let o = kinetrace()
        .args(["pose", "--rig"])
        .arg(bvh)
        .args(["--frames", frames, "--fps", &fps.to_string()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    v["samples"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| {
            let j = s["joints"].as_array().unwrap().iter().find(|j| j["name"] == joint).unwrap();
            let p = j["position"].as_array().unwrap();
            [p[0].as_f64().unwrap(), p[1].as_f64().unwrap(), p[2].as_f64().unwrap()]
        })
        .collect()
}

#[test]
fn bvh_walk_with_a_foot_pinned() {
    let Some(assets) = assets() else { return };
    let bvh = assets.join("bvh/cmu_12_01_walk.bvh");
    // Frames 28-34 at 30 fps, the left foot's stance; pin it where the mocap has it at frame 31
    // (the hip stays within the leg's reach of that point over the window).
    let mocap = bvh_joint(&bvh, "LeftFoot", "28-34", 30.0);
    let pin = mocap[3];
    let drift =
        mocap.iter().map(|p| ((p[0] - pin[0]).powi(2) + (p[1] - pin[1]).powi(2) + (p[2] - pin[2]).powi(2)).sqrt());
    let drift = drift.fold(0.0, f64::max);
    let dir = tempfile::tempdir().unwrap();
    let job = serde_json::json!({
        "version": 1, "name": "pinned", "rig": { "path": bvh.display().to_string() },
        "clip": { "kind": "ik", "base": { "kind": "embedded" }, "solver": "two_bone", "max_residual": 1e-4,
                  "goals": [ { "name": "left_foot", "effector": "LeftFoot", "root": "LeftUpLeg",
                               "target": { "value": pin } } ] },
        "frames": "28-34", "fps": 30,
        "render": { "width": 48, "height": 36, "spp": 1, "max_depth": 2 },
        "checks": { "joint_limits": true, "max_volume_change": null },
        "output": { "dir": "out", "png": false }
    });
    let path = dir.path().join("pinned.job.json");
    std::fs::write(&path, serde_json::to_string_pretty(&job).unwrap()).unwrap();
    let (code, report, err) = render(&path, &dir.path().join("out"), &[]);
    // The mocap's own skinning may fail the deformation checks (exit 3); IK's must pass.
    assert!(code == 0 || code == 3, "{err}");
    let frames = report["frames"].as_array().unwrap();
    assert_eq!(frames.len(), 7);
    for f in frames {
        for c in f["checks"].as_array().unwrap() {
            if c["check"] == "ik" || c["check"] == "joint_limits" {
                assert_eq!(c["passed"], true, "frame {}: {c}", f["frame"]);
            }
        }
        let g = &f["ik"][0];
        assert_eq!(g["reached"], true, "frame {}: {g}", f["frame"]);
        assert!(g["residual"].as_f64().unwrap() < 1e-4, "frame {}: {g}", f["frame"]);
    }
    // The mocap foot moves over the window, so the pin really held it.
    assert!(drift > 1e-2, "the mocap foot barely moves ({drift}): the test would prove nothing");
}
