//! Helpers of the golden end-to-end tests: temporary copies of golden cases (the tests
//! never touch `golden/`), blessing and checking them with the real binary, EXR surgery.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

use super::*;
use serde_json::Value;

/// Copies `src` into `dst` recursively.
pub(crate) fn copy_dir(src: &Path, dst: &Path) {
    std::fs::create_dir_all(dst).unwrap();
    for e in std::fs::read_dir(src).unwrap() {
        let e = e.unwrap();
        let to = dst.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &to);
        } else {
            std::fs::copy(e.path(), &to).unwrap();
        }
    }
}

/// A copy of `golden/<name>` in `tmp` without its approved files (so the test blesses its
/// own, whatever state the repository's are in).
pub(crate) fn case_copy(tmp: &Path, name: &str) -> PathBuf {
    let dst = tmp.join(name);
    copy_dir(&repo().join("golden").join(name), &dst);
    let _ = std::fs::remove_dir_all(dst.join("frames"));
    let _ = std::fs::remove_file(dst.join("metrics.json"));
    dst
}

/// Runs `kinetrace` and returns (exit code, stderr).
pub(crate) fn code(args: &[&str]) -> (i32, String) {
    let o = run(args);
    (o.status.code().unwrap_or(-1), stderr(&o))
}

pub(crate) fn bless(case: &Path) {
    let (c, err) = code(&["bless", case.to_str().unwrap()]);
    assert_eq!(c, 0, "bless {}: {err}", case.display());
}

/// `kinetrace check CASE --report DIR` -> (exit code, stderr, report.json).
pub(crate) fn check(case: &Path, report: &Path, extra: &[&str]) -> (i32, String, Value) {
    let mut args = vec!["check", case.to_str().unwrap(), "--report", report.to_str().unwrap()];
    args.extend_from_slice(extra);
    let (c, err) = code(&args);
    let text =
        std::fs::read_to_string(report.join("report.json")).unwrap_or_else(|e| panic!("no report.json ({e}): {err}"));
    (c, err, serde_json::from_str(&text).unwrap())
}

/// The messages of the metric findings of `frame` in the first case of a check report.
pub(crate) fn findings(report: &Value, frame: i64) -> Vec<String> {
    let f =
        report["cases"][0]["frames"].as_array().unwrap().iter().find(|f| f["frame"] == frame).expect("frame in report");
    f["metrics"].as_array().unwrap().iter().map(|m| m["message"].as_str().unwrap().to_string()).collect()
}

pub(crate) fn edit_json(path: &Path, edit: impl FnOnce(&mut Value)) {
    let mut v: Value = serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap();
    edit(&mut v);
    std::fs::write(path, serde_json::to_vec_pretty(&v).unwrap()).unwrap();
}

/// Adds `delta` to channel `name` of pixel (x, y) of an EXR, in place (keeping every other
/// sample and the channel types).
pub(crate) fn perturb_exr(path: &Path, name: &str, x: usize, y: usize, delta: f32) {
    use exr::prelude::*;
    let mut image = read_all_flat_layers_from_file(path).unwrap();
    let layer = &mut image.layer_data[0];
    let w = layer.size.0;
    let ch = layer.channel_data.list.iter_mut().find(|c| c.name == *name).expect("channel exists");
    match &mut ch.sample_data {
        FlatSamples::F16(v) => v[y * w + x] = f16::from_f32(v[y * w + x].to_f32() + delta),
        FlatSamples::F32(v) => v[y * w + x] += delta,
        FlatSamples::U32(v) => v[y * w + x] = v[y * w + x].wrapping_add(delta as u32),
    }
    image.write().to_file(path).unwrap();
}
