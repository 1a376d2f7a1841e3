//! End to end: `kinetrace pose` on the bundled rig and on every model and clip in the
//! shared assets.

use crate::common;

use common::*;

fn pose_json(args: &[&str]) -> serde_json::Value {
    let mut all = vec!["pose"];
    all.extend_from_slice(args);
    let o = run(&all);
    assert!(o.status.success(), "kinetrace {all:?} failed: {}", stderr(&o));
    serde_json::from_slice(&o.stdout).unwrap()
}

#[test]
fn json_rig_with_keyframe_clip() {
    let ex = repo().join("examples/leg_walk");
    let v = pose_json(&[
        "--rig",
        ex.join("leg.rig.json").to_str().unwrap(),
        "--clip",
        ex.join("walk.clip.json").to_str().unwrap(),
        "--frames",
        "0-24:12",
        "--fps",
        "24",
        "--vertices",
    ]);
    let samples = v["samples"].as_array().unwrap();
    assert_eq!(samples.len(), 3);
    assert_eq!(samples[1]["frame"], 12);
    assert!((samples[1]["time"].as_f64().unwrap() - 0.5).abs() < 1e-12);
    let joints = samples[0]["joints"].as_array().unwrap();
    let names: Vec<&str> = joints.iter().map(|j| j["name"].as_str().unwrap()).collect();
    assert_eq!(names, ["pelvis", "hip", "knee", "ankle"]);
    assert_eq!(joints[2]["parent"], "hip");
    assert!(joints[0]["parent"].is_null());
    // The knee sits one thigh (0.44) below the hip: the loop makes frame 0 and 24 identical.
    let pos = |s: usize, j: usize| -> Vec<f64> {
        samples[s]["joints"][j]["position"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect()
    };
    let (hip, knee) = (pos(0, 1), pos(0, 2));
    let d = ((hip[0] - knee[0]).powi(2) + (hip[1] - knee[1]).powi(2) + (hip[2] - knee[2]).powi(2)).sqrt();
    assert!((d - 0.44).abs() < 1e-9, "thigh length {d}");
    assert_eq!(pos(0, 3), pos(2, 3));
    assert_ne!(pos(0, 3), pos(1, 3));
    let q: Vec<f64> =
        samples[0]["joints"][1]["rotation"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    assert!((q.iter().map(|x| x * x).sum::<f64>() - 1.0).abs() < 1e-9);
    assert!(samples[0]["meshes"][0]["vertices"].as_array().unwrap().len() > 1000);
}

#[test]
fn every_gltf_model_poses() {
    let Some(assets) = assets() else { return };
    for name in [
        "RiggedSimple.glb",
        "RiggedFigure.glb",
        "CesiumMan-embedded-pre2020.gltf",
        "Fox.glb",
        "SimpleSkin.gltf",
        "RecursiveSkeletons.glb",
        "InterpolationTest.glb",
    ] {
        let rig = assets.join("gltf").join(name);
        let v = pose_json(&["--rig", rig.to_str().unwrap(), "--times", "0,0.5", "--vertices"]);
        let s = &v["samples"][0];
        assert!(!s["joints"].as_array().unwrap().is_empty(), "{name}: no joints");
        for j in s["joints"].as_array().unwrap() {
            assert!(j["position"].as_array().unwrap().iter().all(|x| x.as_f64().unwrap().is_finite()), "{name}");
        }
        if name != "InterpolationTest.glb" {
            assert!(!s["meshes"].as_array().unwrap().is_empty(), "{name}: no meshes");
        }
    }
    // Fox's animations by name.
    let fox = assets.join("gltf/Fox.glb");
    let v = pose_json(&["--rig", fox.to_str().unwrap(), "--animation", "Walk", "--times", "0.1"]);
    assert_eq!(v["samples"].as_array().unwrap().len(), 1);
    let o = run(&["pose", "--rig", fox.to_str().unwrap(), "--animation", "Dance", "--times", "0"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("no animation 'Dance'") && stderr(&o).contains("Walk"), "{}", stderr(&o));
}

#[test]
fn bvh_frames_are_motion_lines_and_end_sites_are_joints() {
    let Some(assets) = assets() else { return };
    let bvh = assets.join("bvh/bvhio_example.bvh");
    let v = pose_json(&["--rig", bvh.to_str().unwrap(), "--frames", "0,1"]);
    let s0 = &v["samples"][0];
    assert_eq!(s0["frame"], 0);
    let names: Vec<&str> = s0["joints"].as_array().unwrap().iter().map(|j| j["name"].as_str().unwrap()).collect();
    assert_eq!(names[0], "Hips");
    assert!(names.contains(&"Head_End"), "{names:?}");
    // pybvh: frame 0 Hips at (8.03, 35.01, 88.36): root position channels replace the OFFSET.
    let hips: Vec<f64> = s0["joints"][0]["position"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    assert!(
        (hips[0] - 8.03).abs() < 1e-12 && (hips[1] - 35.01).abs() < 1e-12 && (hips[2] - 88.36).abs() < 1e-12,
        "{hips:?}"
    );
    for f in ["cmu_12_01_walk.bvh", "cmu_131_03.bvh", "pybvh_bvh_example.bvh", "bvh_anim_test_simple.bvh"] {
        let p = assets.join("bvh").join(f);
        pose_json(&["--rig", p.to_str().unwrap(), "--frames", "0-2", "--vertices"]);
    }
}

#[test]
fn invalid_gltf_is_refused_not_a_crash() {
    let Some(assets) = assets() else { return };
    let bad = assets.join("gltf/invalid/SimpleSkin_joints_u32.gltf");
    let o = run(&["pose", "--rig", bad.to_str().unwrap(), "--times", "0"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(err.contains("SimpleSkin_joints_u32.gltf") && err.contains("JOINTS_n") && err.contains("U32"), "{err}");
    assert!(!err.contains("panicked"));
}
