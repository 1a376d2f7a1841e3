//! A job whose clip is a BVH file (`"kind": "bvh"`) retargeted onto its rig: the spec parses,
//! the clip binds, unmapped rig joints reach the warnings, bad joint maps are refused naming
//! the field, and `kinetrace pose --clip x.bvh` retargets the same way.
//!
//! Assets: `$KINETRACE_ASSETS`, else `<CARGO_MANIFEST_DIR>/../../shared/assets`. Without them
//! the tests print where they looked and pass, unless `$CI` is set, where they fail.

use std::path::{Path, PathBuf};

use anim::Clip;
use anim::skinning::Skinning;
use kinetrace_jobs::load_spec;
use kinetrace_jobs::spec::parse_spec;
use kinetrace_jobs::{PoseAt, PoseClip, Posing};

fn assets() -> Option<PathBuf> {
    test_support::require_asset(&["bvh/cmu_12_01_walk.bvh"])
}

fn job(rig: &str, clip: serde_json::Value) -> String {
    serde_json::json!({ "version": 1, "name": "bvh_clip", "rig": { "path": rig }, "clip": clip, "frames": "1-3" })
        .to_string()
}

#[test]
fn a_bvh_clip_retargets_onto_a_json_rig_and_reports_unmapped_joints() {
    let Some(assets) = assets() else { return };
    let rig = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/leg_walk/leg.rig.json");
    let bvh = assets.join("bvh/cmu_12_01_walk.bvh");
    let text = job(
        &rig.to_string_lossy(),
        serde_json::json!({
            "kind": "bvh",
            "path": bvh.to_string_lossy(),
            "scale": 0.056444,
            "joint_map": { "Hips": "pelvis", "LeftUpLeg": "hip", "LeftLeg": "knee" },
        }),
    );
    let (spec, _) = parse_spec(&text, "job").unwrap();
    let loaded = load_spec(spec, None, PathBuf::from(".")).unwrap_or_else(|e| panic!("{e}"));
    let Clip::Retargeted(r) = &loaded.clip() else { panic!("not a retargeted clip") };
    assert_eq!(r.report().mapped.len(), 3);
    // The ankle is not in the map: it keeps its rest pose and the report says so, as it
    // lists the clip joints that drive nothing.
    assert_eq!(r.report().unmapped_rig, ["ankle"]);
    let warnings = loaded.rig().warnings.join("\n");
    assert!(warnings.contains("ankle") && warnings.contains("RightUpLeg"), "{warnings}");
    // The clip's span is the BVH's.
    let (_, end) = loaded.clip().time_range();
    assert!((end - 523.0 / 120.0).abs() < 1e-3, "{end}");
}

#[test]
fn bad_bvh_clips_are_refused_naming_the_field() {
    let Some(assets) = assets() else { return };
    let bvh = assets.join("bvh/cmu_12_01_walk.bvh");
    let bvh = bvh.to_string_lossy();
    let cases = [
        (serde_json::json!({ "kind": "bvh", "path": &*bvh, "joint_map": { "Hipz": "Hips" } }), "clip.joint_map.Hipz"),
        (serde_json::json!({ "kind": "bvh", "path": &*bvh, "joint_map": { "Hips": "nope" } }), "no joint 'nope'"),
        (serde_json::json!({ "kind": "bvh", "path": &*bvh, "scale": -1.0 }), "scale"),
        (serde_json::json!({ "kind": "bvh", "path": &*bvh, "up_axis": "x" }), "clip.up_axis"),
        (serde_json::json!({ "kind": "bvh", "path": &*bvh, "speed": 2 }), "speed"),
        (serde_json::json!({ "kind": "bvh", "path": "/nonexistent/walk.bvh" }), "walk.bvh"),
    ];
    for (clip, needle) in cases {
        let text = job(&bvh, clip.clone());
        let err = match parse_spec(&text, "job") {
            Err(e) => e.to_string(),
            Ok((spec, _)) => match load_spec(spec, None, PathBuf::from(".")) {
                Err(e) => e.to_string(),
                Ok(_) => panic!("{clip}: accepted"),
            },
        };
        assert!(err.contains(needle), "{clip}: the error should mention '{needle}': {err}");
    }
}

/// The BVH as its own rig, driven by itself through `--clip`: the retargeted joints are where
/// the BVH's own motion puts them (identity retargeting), frame by frame.
#[test]
fn pose_with_a_bvh_clip_retargets() {
    let Some(assets) = assets() else { return };
    let bvh = assets.join("bvh/cmu_12_01_walk.bvh");
    let own = Posing::of_rig(&bvh, &PoseClip::Own, Skinning::Lbs, 24.0).unwrap();
    let retargeted = Posing::of_rig(&bvh, &PoseClip::File(bvh.clone()), Skinning::Lbs, 24.0).unwrap();
    assert!(retargeted.warnings().is_empty(), "{:?}", retargeted.warnings());
    let fps = own.motion_fps().expect("a BVH has its own rate");
    assert_eq!(retargeted.motion_fps(), Some(fps));
    for frame in (0..=20).step_by(5) {
        let (a, b) = (
            own.pose(PoseAt::MotionFrame { frame, fps }, false),
            retargeted.pose(PoseAt::MotionFrame { frame, fps }, false),
        );
        for (j, (wa, wb)) in a.world.iter().zip(&b.world).enumerate() {
            let d = (wa.translation - wb.translation).length();
            assert!(d < 1e-9, "frame {frame} joint {}: {d}", own.rig().skeleton.joint(j).name);
        }
    }
}
