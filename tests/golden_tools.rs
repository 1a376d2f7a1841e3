//! End to end: `kinetrace diff` (two frames, any source) and `kinetrace validate` (checks
//! without path tracing, report and mask images).

use crate::common;

use common::*;

#[test]
fn diff_compares_two_frames_and_writes_the_pictures() {
    let tmp = tempfile::tempdir().unwrap();
    let job = repo().join("golden/leg_keyframes/job.json");
    let a = tmp.path().join("a");
    let o = run(&["render", job.to_str().unwrap(), "--out", a.to_str().unwrap(), "--frames", "1,9"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (f1, f9) = (a.join("leg_keyframes.0001.exr"), a.join("leg_keyframes.0009.exr"));
    let o = run(&["diff", f1.to_str().unwrap(), f1.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(v["passed"], true);
    let out = tmp.path().join("d");
    let o = run(&["diff", f1.to_str().unwrap(), f9.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(v["passed"], false);
    assert!(v["flip_mean"].as_f64().unwrap() > 0.0);
    for f in ["a.png", "b.png", "diff.png", "flip.png", "diff.json"] {
        assert!(out.join(f).is_file(), "{f}");
    }
    // Two different poses are far apart even for the tolerant mode.
    let o = run(&["diff", f1.to_str().unwrap(), f9.to_str().unwrap(), "--tolerant"]);
    assert_eq!(o.status.code(), Some(3));
    let o = run(&["diff", f1.to_str().unwrap(), tmp.path().join("nope.exr").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("nope.exr: no such file"), "{}", stderr(&o));
}

#[test]
fn validate_checks_every_frame_without_rendering() {
    let tmp = tempfile::tempdir().unwrap();
    let lbs = repo().join("golden/arm_twist_lbs/job.json");
    let o = run(&["validate", lbs.to_str().unwrap(), "--out", tmp.path().to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert!(stderr(&o).contains("check local_volume failed"), "{}", stderr(&o));
    let v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(tmp.path().join("arm_twist_lbs.validate.json")).unwrap()).unwrap();
    assert_eq!(v["frames"].as_array().unwrap().len(), 3);
    assert_eq!(v["frames_failed"], serde_json::json!([12, 24]));
    assert!(!tmp.path().join("arm_twist_lbs.0024.exr").exists(), "nothing rendered");
    let masks = tmp.path().join("arm_twist_lbs.0024.masks.png");
    assert!(masks.is_file());
    let dqs = repo().join("golden/arm_twist_dqs/job.json");
    let o =
        run(&["validate", dqs.to_str().unwrap(), "--out", tmp.path().join("dqs").to_str().unwrap(), "--frames", "24"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let o = run(&["validate", dqs.to_str().unwrap(), "--frames", "5", "--out", tmp.path().to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("5: frame is not in the job's frame range"), "{}", stderr(&o));
}
