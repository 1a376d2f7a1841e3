//! End to end: `kinetrace pose --job JOB.json` evaluates the job's clip whatever its kind
//! (keyframes, embedded, BVH retargeted, IK, IK layered on another clip) with the job's fps
//! and skinning, and prints what the rig form prints; `pose | head` ends quietly with 0.

use crate::common;

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::Stdio;

use common::*;

fn pose_json(args: &[&str]) -> serde_json::Value {
    let mut all = vec!["pose"];
    all.extend_from_slice(args);
    let o = run(&all);
    assert!(o.status.success(), "kinetrace {all:?} failed: {}", stderr(&o));
    serde_json::from_slice(&o.stdout).unwrap()
}

fn position(v: &serde_json::Value, sample: usize, joint: &str) -> [f64; 3] {
    let joints = v["samples"][sample]["joints"].as_array().unwrap();
    let j = joints.iter().find(|j| j["name"] == joint).unwrap_or_else(|| panic!("no joint {joint}"));
    let p = j["position"].as_array().unwrap();
    [p[0].as_f64().unwrap(), p[1].as_f64().unwrap(), p[2].as_f64().unwrap()]
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn angle(a: [f64; 3], b: [f64; 3]) -> f64 {
    let dot = a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let n = (dot / (dist(a, [0.0; 3]) * dist(b, [0.0; 3]))).clamp(-1.0, 1.0);
    n.acos().to_degrees()
}

/// Writes a job file with this rig and clip into a fresh folder.
fn write_job(name: &str, rig: &Path, clip: serde_json::Value, fps: f64) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("kinetrace-pose-job-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let job = serde_json::json!({
        "version": 1, "name": name, "rig": { "path": rig }, "clip": clip, "frames": "0-4", "fps": fps,
    });
    let path = dir.join(format!("{name}.job.json"));
    std::fs::write(&path, serde_json::to_string_pretty(&job).unwrap()).unwrap();
    path
}

#[test]
fn keyframes_job_poses_like_the_rig_form() {
    let ex = repo().join("examples/leg_walk");
    let job = pose_json(&["--job", ex.join("leg_walk.job.json").to_str().unwrap(), "--frames", "1,7", "--vertices"]);
    let rig = pose_json(&[
        "--rig",
        ex.join("leg.rig.json").to_str().unwrap(),
        "--clip",
        ex.join("walk.clip.json").to_str().unwrap(),
        "--frames",
        "1,7",
        "--fps",
        "24",
        "--vertices",
    ]);
    assert_eq!(job["samples"], rig["samples"]);
    // Without --frames: the job's own frames (1-24).
    let all = pose_json(&["--job", ex.join("leg_walk.job.json").to_str().unwrap()]);
    assert_eq!(all["samples"].as_array().unwrap().len(), 24);
    assert_eq!(all["samples"][0]["frame"], 1);
}

#[test]
fn embedded_job_poses_like_the_rig_form() {
    let Some(assets) = assets() else { return };
    let rig = assets.join("gltf/CesiumMan-embedded-pre2020.gltf");
    let job = write_job("embedded", &rig, serde_json::json!({ "kind": "embedded" }), 30.0);
    let a = pose_json(&["--job", job.to_str().unwrap(), "--times", "0.3,1.1"]);
    let b = pose_json(&["--rig", rig.to_str().unwrap(), "--times", "0.3,1.1"]);
    assert_eq!(a["samples"], b["samples"]);
}

#[test]
fn bvh_job_is_retargeted_with_aligned_rest_poses() {
    let Some(assets) = assets() else { return };
    let bvh = assets.join("bvh/cmu_12_01_walk.bvh");
    let rig = assets.join("gltf/RiggedFigure.glb");
    let job = write_job("bvh", &rig, serde_json::json!({ "kind": "bvh", "path": bvh }), 120.0);
    let got = pose_json(&["--job", job.to_str().unwrap(), "--frames", "0,100,300"]);
    let src = pose_json(&["--rig", bvh.to_str().unwrap(), "--frames", "0,100,300"]);
    for s in 0..3 {
        // Limb-to-torso angles follow the clip's (the figure rests arms down, the clip in a
        // T-pose), elbows and knees bend as the clip's do (the job samples at 120 fps, the
        // BVH's frame time is 0.0083333 s: a hair of interpolation apart).
        for (rig_arm, src_arm) in [
            (["arm_joint_L_1", "arm_joint_L_2", "arm_joint_L_3"], ["LeftArm", "LeftForeArm", "LeftHand"]),
            (["leg_joint_R_1", "leg_joint_R_2", "leg_joint_R_3"], ["RightUpLeg", "RightLeg", "RightFoot"]),
        ] {
            let g: Vec<[f64; 3]> = rig_arm.iter().map(|j| position(&got, s, j)).collect();
            let w: Vec<[f64; 3]> = src_arm.iter().map(|j| position(&src, s, j)).collect();
            let (g_up, w_up) = (
                sub(position(&got, s, "torso_joint_3"), position(&got, s, "torso_joint_1")),
                sub(position(&src, s, "Spine1"), position(&src, s, "Hips")),
            );
            let d_torso = (angle(sub(g[1], g[0]), g_up) - angle(sub(w[1], w[0]), w_up)).abs();
            let d_joint = (angle(sub(g[0], g[1]), sub(g[2], g[1])) - angle(sub(w[0], w[1]), sub(w[2], w[1]))).abs();
            assert!(d_torso < 20.0 && d_joint < 0.01, "sample {s} {}: {d_torso} {d_joint}", rig_arm[0]);
        }
    }
}

#[test]
fn ik_and_layered_jobs_reach_their_targets() {
    let ex = repo().join("examples/ik_reach/ik_reach.job.json");
    // The example's foot target at 1.0 s (frame 12 at 12 fps).
    let v = pose_json(&["--job", ex.to_str().unwrap(), "--frames", "12"]);
    let ankle = position(&v, 0, "ankle");
    assert!(dist(ankle, [0.1, 0.2, 0.3]) < 1e-3, "ankle at {ankle:?}");

    // IK layered on the keyframed walk: the ankle is pinned, the walk still moves the rest.
    let walk = repo().join("examples/leg_walk");
    let job = write_job(
        "layered",
        &walk.join("leg.rig.json"),
        serde_json::json!({
            "kind": "ik", "solver": "dls",
            "base": { "kind": "keyframes", "path": walk.join("walk.clip.json") },
            "goals": [{ "effector": "ankle", "root": "hip", "target": { "value": [0.15, 0.25, 0.0] } }]
        }),
        24.0,
    );
    let v = pose_json(&["--job", job.to_str().unwrap(), "--frames", "0-4"]);
    let base = pose_json(&[
        "--rig",
        walk.join("leg.rig.json").to_str().unwrap(),
        "--clip",
        walk.join("walk.clip.json").to_str().unwrap(),
        "--frames",
        "0-4",
        "--fps",
        "24",
    ]);
    for s in 0..5 {
        assert!(dist(position(&v, s, "ankle"), [0.15, 0.25, 0.0]) < 1e-3, "sample {s}");
        // The pelvis is not in the chain: it moves with the walk.
        assert_eq!(position(&v, s, "pelvis"), position(&base, s, "pelvis"));
    }
}

#[test]
fn pose_into_a_closed_pipe_exits_quietly() {
    let Some(assets) = assets() else { return };
    let rig = assets.join("gltf/CesiumMan-embedded-pre2020.gltf");
    let mut child = kinetrace()
        .args(["pose", "--rig", rig.to_str().unwrap(), "--frames", "0-40", "--vertices"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdout = child.stdout.take().unwrap();
    let mut first = [0u8; 100];
    stdout.read_exact(&mut first).unwrap();
    drop(stdout); // like `head -c 100`
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "exit {:?}: {err}", out.status);
    assert!(!err.contains("Broken pipe"), "{err}");
}

#[test]
fn job_form_refuses_rig_options() {
    let ex = repo().join("examples/leg_walk/leg_walk.job.json");
    let o = run(&["pose", "--job", ex.to_str().unwrap(), "--skinning", "dqs"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let o = run(&["pose", "--job", "/nonexistent/job.json"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("/nonexistent/job.json"), "{}", stderr(&o));
}
