//! The motion checks through the jobs layer (issue 26): with the skin's lowest point, on
//! the clean sample clips as jobs run them, no motion check fails (CMU 12_01's jump from its
//! calibration T-pose on frame 0 is reported as a pop, on frame 1 only); a chunk of a job
//! gets the same motion verdicts as the whole job, with or without the cache; a contact
//! that is not a joint is refused naming `checks.contacts[i]`.
//!
//! Assets: `$KINETRACE_ASSETS`, else `<CARGO_MANIFEST_DIR>/../../shared/assets`. Without them
//! the tests print where they looked and pass, unless `$CI` is set, where they fail.

use std::path::{Path, PathBuf};

use crate::checks::{CheckName, MotionChecks};
use crate::evaluate::Evaluator;
use crate::frames::FrameSet;
use crate::load::{LoadedJob, load_spec};
use crate::spec::parse_spec;
use crate::validate_job::{ValidateOptions, validate_job};
use anim::skinning::Skinning;

fn assets() -> Option<PathBuf> {
    test_support::require_asset(&["bvh/cmu_12_01_walk.bvh", "bvh/cmu_131_03.bvh", "gltf/Fox.glb"])
}

fn job(rig: &Path, clip: serde_json::Value, frames: &str, fps: f64, checks: serde_json::Value) -> LoadedJob {
    let text = serde_json::json!({
        "version": 1, "name": "motion", "rig": { "path": rig.to_string_lossy() }, "clip": clip,
        "frames": frames, "fps": fps, "checks": checks,
    })
    .to_string();
    let (spec, _) = parse_spec(&text, "job").unwrap_or_else(|e| panic!("{e}"));
    load_spec(spec, None, PathBuf::from(".")).unwrap_or_else(|e| panic!("{e}"))
}

/// The motion checks' failures as (check, frame, message).
fn motion_failures(job: &LoadedJob) -> Vec<(CheckName, i64, String)> {
    let mut eval = Evaluator::new(&job.rig, &job.clip, Skinning::Lbs);
    let motion = MotionChecks::compute(job, &mut eval).unwrap();
    assert!(motion.warnings.iter().all(|w| w.starts_with("jitter: not judged")), "{:?}", motion.warnings);
    let mut out = Vec::new();
    for &f in job.frames.frames() {
        for r in motion.results(&job.spec.checks, f) {
            assert!(CheckName::MOTION.contains(&r.check));
            if !r.passed {
                out.push((r.check, f, r.message));
            }
        }
    }
    out
}

#[test]
fn clean_clips_pass_the_motion_checks_with_their_skin() {
    let Some(dir) = assets() else { return };
    let none = serde_json::json!({});
    let cases = [
        ("bvh/cmu_12_01_walk.bvh", serde_json::json!({ "kind": "embedded" }), "0-523", 120.0),
        ("bvh/cmu_131_01.bvh", serde_json::json!({ "kind": "embedded" }), "0-993", 120.0),
        ("bvh/cmu_131_03.bvh", serde_json::json!({ "kind": "embedded" }), "0-1101", 120.0),
        ("gltf/Fox.glb", serde_json::json!({ "kind": "embedded", "animation": "Survey" }), "0-81", 24.0),
        ("gltf/Fox.glb", serde_json::json!({ "kind": "embedded", "animation": "Walk" }), "0-17", 24.0),
        ("gltf/Fox.glb", serde_json::json!({ "kind": "embedded", "animation": "Run" }), "0-16", 24.0),
        ("gltf/CesiumMan-embedded-pre2020.gltf", serde_json::json!({ "kind": "embedded" }), "0-47", 24.0),
        ("gltf/RiggedFigure.glb", serde_json::json!({ "kind": "embedded" }), "0-23", 24.0),
    ];
    let mut failures = Vec::new();
    for (file, clip, frames, fps) in cases {
        let j = job(&dir.join(file), clip, frames, fps, none.clone());
        let found = motion_failures(&j);
        eprintln!("{file} {frames}: {} failing (check, frame)s", found.len());
        for f in found.iter().take(12) {
            eprintln!("    {f:?}");
        }
        // 131_01's and 131_03's right thumb flips by about 176 degrees on single frames: a
        // defect of the captures, reported as pops (anim/tests/motion_qa.rs).
        let found: Vec<_> = found
            .into_iter()
            .filter(|f| {
                !(file.contains("131_0")
                    && f.0 == CheckName::Pop
                    && (f.2.contains("RThumb ") || f.2.contains("RightWrist ")))
            })
            .collect();
        if file.contains("12_01") {
            assert!(found.iter().any(|f| f.0 == CheckName::Pop && f.1 == 1), "the T-pose jump is a pop: {found:?}");
            failures.extend(found.into_iter().filter(|f| f.1 > 1).map(|f| (file, f)));
        } else {
            failures.extend(found.into_iter().map(|f| (file, f)));
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

#[test]
fn a_chunk_gets_the_whole_jobs_motion_verdicts_with_and_without_the_cache() {
    let Some(dir) = assets() else { return };
    let j = job(
        &dir.join("bvh/cmu_12_01_walk.bvh"),
        serde_json::json!({ "kind": "embedded" }),
        "0-240",
        120.0,
        serde_json::json!({}),
    );
    let motion_of = |r: &crate::validate_job::ValidateReport| -> Vec<(i64, Vec<crate::checks::CheckResult>)> {
        r.frames
            .iter()
            .map(|f| (f.frame, f.checks.iter().filter(|c| CheckName::MOTION.contains(&c.check)).cloned().collect()))
            .collect()
    };
    let whole = motion_of(&validate_job(&j, &ValidateOptions::default()).unwrap());
    assert_eq!(whole[1].1.iter().filter(|c| !c.passed).map(|c| c.check).collect::<Vec<_>>(), [CheckName::Pop]);
    let out = tempfile::tempdir().unwrap();
    for cached in [false, true, true] {
        let opts = ValidateOptions {
            frames: Some(FrameSet::parse("1-3").unwrap()),
            out_dir: cached.then(|| out.path().to_path_buf()),
            mask_images: false,
        };
        let chunk = motion_of(&validate_job(&j, &opts).unwrap());
        assert_eq!(chunk.len(), 3);
        for (frame, checks) in &chunk {
            let w = whole.iter().find(|(f, _)| f == frame).unwrap();
            assert_eq!(checks, &w.1, "frame {frame} (cached: {cached})");
        }
    }
    assert!(out.path().join("motion.motion.json").is_file());
    let page = std::fs::read_to_string(out.path().join("motion.motion.html")).unwrap();
    assert!(page.contains("<svg") && page.contains("LeftFoot") && !page.contains("<script"), "a self-contained page");
}

#[test]
fn an_unknown_contact_is_refused_naming_the_field() {
    let Some(dir) = assets() else { return };
    let j = job(
        &dir.join("bvh/cmu_12_01_walk.bvh"),
        serde_json::json!({ "kind": "embedded" }),
        "0-10",
        120.0,
        serde_json::json!({ "contacts": ["LeftFoot", "LeftPaw"] }),
    );
    let mut eval = Evaluator::new(&j.rig, &j.clip, Skinning::Lbs);
    let err = MotionChecks::compute(&j, &mut eval).unwrap_err().to_string();
    assert!(err.contains("checks.contacts[1]") && err.contains("LeftPaw"), "{err}");
}
