//! Retargeting real CMU motion capture onto the sample glTF characters and across the two CMU
//! naming schemes (`LeftShoulder` = collarbone in 12_01, = upper arm in 131_*), checked frame by
//! frame against the clip itself: every limb's angle to the torso and every elbow and knee
//! angle of the retargeted rig within 20 degrees of the source's (issue 14).
//!
//! The joints measured are named here, per skeleton, independently of the structural labelling
//! the retargeting does. Assets: `$KINETRACE_ASSETS`, else `<repo>/../shared/assets`; missing
//! assets skip with a message, and fail under `CI`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use glam::{DAffine3, DVec3};
use kinetrace_anim::Pose;
use kinetrace_anim::mocap::{BvhFile, BvhOptions, load_bvh};
use kinetrace_anim::retarget::{RetargetOptions, RetargetReport, RetargetedClip};
use kinetrace_anim::{Skeleton, forward_kinematics};

fn assets() -> Option<PathBuf> {
    test_support::require_asset(&[
        "bvh/cmu_12_01_walk.bvh",
        "bvh/cmu_131_03.bvh",
        "gltf/RiggedFigure.glb",
        "gltf/CesiumMan-embedded-pre2020.gltf",
    ])
}

/// The joints measured on one skeleton: hips, chest, and per limb (left arm, right arm, left
/// leg, right leg) its three joints (shoulder/elbow/wrist, hip/knee/ankle).
struct Marks {
    hips: &'static str,
    chest: &'static str,
    limbs: [[&'static str; 3]; 4],
}

const CMU_12: Marks = Marks {
    hips: "Hips",
    chest: "Spine1",
    limbs: [
        ["LeftArm", "LeftForeArm", "LeftHand"],
        ["RightArm", "RightForeArm", "RightHand"],
        ["LeftUpLeg", "LeftLeg", "LeftFoot"],
        ["RightUpLeg", "RightLeg", "RightFoot"],
    ],
};
const CMU_131: Marks = Marks {
    hips: "Hips",
    chest: "Chest2",
    limbs: [
        ["LeftShoulder", "LeftElbow", "LeftWrist"],
        ["RightShoulder", "RightElbow", "RightWrist"],
        ["LeftHip", "LeftKnee", "LeftAnkle"],
        ["RightHip", "RightKnee", "RightAnkle"],
    ],
};
const RIGGED_FIGURE: Marks = Marks {
    hips: "torso_joint_1",
    chest: "torso_joint_3",
    limbs: [
        ["arm_joint_L_1", "arm_joint_L_2", "arm_joint_L_3"],
        ["arm_joint_R_1", "arm_joint_R_2", "arm_joint_R_3"],
        ["leg_joint_L_1", "leg_joint_L_2", "leg_joint_L_3"],
        ["leg_joint_R_1", "leg_joint_R_2", "leg_joint_R_3"],
    ],
};
/// CesiumMan's nodes have no names (kinetrace calls them `node<index>`); it faces +X, so its
/// left is -Z: nodes 16-18 and 7-9 lie at -Z.
const CESIUM_MAN: Marks = Marks {
    hips: "node2",
    chest: "node12",
    limbs: [
        ["node16", "node17", "node18"],
        ["node13", "node14", "node15"],
        ["node7", "node8", "node9"],
        ["node3", "node4", "node5"],
    ],
};

struct Target {
    skeleton: Skeleton,
    /// Skin joints (glTF); `None` for a BVH skeleton.
    joints: Option<Vec<bool>>,
}

fn load_target(path: &Path) -> Target {
    let rig = kinetrace_anim::load_rig(path).unwrap_or_else(|e| panic!("{e}"));
    let joints = (!rig.meshes.is_empty() && path.extension().is_some_and(|e| e != "bvh")).then(|| {
        let mut mask = vec![false; rig.skeleton.len()];
        for m in &rig.meshes {
            for &j in &m.joints {
                mask[j] = true;
            }
        }
        mask
    });
    Target { skeleton: rig.skeleton, joints }
}

fn positions(skeleton: &Skeleton, pose: &Pose) -> Vec<DVec3> {
    let mut world = Vec::new();
    forward_kinematics(skeleton, &pose.local, DAffine3::IDENTITY, &mut world);
    world.iter().map(|m| m.translation).collect()
}

fn angle(a: DVec3, b: DVec3) -> f64 {
    a.normalize().dot(b.normalize()).clamp(-1.0, 1.0).acos().to_degrees()
}

/// Per limb: (angle of the upper bone to the torso, inner angle at the elbow/knee).
fn limb_angles(skeleton: &Skeleton, marks: &Marks, p: &[DVec3]) -> Vec<(f64, f64)> {
    let at = |n: &str| p[skeleton.find(n).unwrap_or_else(|| panic!("no joint {n}"))];
    let torso = at(marks.chest) - at(marks.hips);
    marks
        .limbs
        .iter()
        .map(|[a, b, c]| {
            let (a, b, c) = (at(a), at(b), at(c));
            (angle(b - a, torso), angle(a - b, c - b))
        })
        .collect()
}

#[derive(Debug)]
struct Errors {
    /// All per-frame differences, degrees: limb-to-torso angles, elbow/knee angles.
    torso: Vec<f64>,
    joint: Vec<f64>,
}

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    s[s.len() / 2]
}

fn worst(v: &[f64]) -> f64 {
    v.iter().copied().fold(0.0, f64::max)
}

/// Retargets `clip` onto `target` and measures every frame.
fn measure(
    bvh: &BvhFile,
    src_marks: &Marks,
    target: &Target,
    tgt_marks: &Marks,
    joint_map: Option<BTreeMap<String, String>>,
) -> (Errors, RetargetReport) {
    let options = RetargetOptions { joint_map, rig_joints: target.joints.clone() };
    let (clip, report) = RetargetedClip::new(&bvh.skeleton, &bvh.clip, &target.skeleton, &options)
        .unwrap_or_else(|e| panic!("retargeting failed: {e}"));
    let mut errors = Errors { torso: Vec::new(), joint: Vec::new() };
    let (mut src_pose, mut tgt_pose) = (Pose::rest(&bvh.skeleton), Pose::rest(&target.skeleton));
    for f in 0..bvh.clip.frame_count() {
        bvh.clip.sample_frame(f, &mut src_pose);
        tgt_pose.reset(&target.skeleton);
        clip.sample_frame(&target.skeleton, f, &mut tgt_pose);
        let want = limb_angles(&bvh.skeleton, src_marks, &positions(&bvh.skeleton, &src_pose));
        let got = limb_angles(&target.skeleton, tgt_marks, &positions(&target.skeleton, &tgt_pose));
        for ((wt, wj), (gt, gj)) in want.iter().zip(&got) {
            errors.torso.push((wt - gt).abs());
            errors.joint.push((wj - gj).abs());
        }
    }
    (errors, report)
}

fn check(name: &str, errors: &Errors, failures: &mut Vec<String>) {
    let line = format!(
        "{name}: limb-torso angle error median {:.2} worst {:.2} deg; elbow/knee median {:.2} worst {:.2} deg",
        median(&errors.torso),
        worst(&errors.torso),
        median(&errors.joint),
        worst(&errors.joint)
    );
    println!("{line}");
    if worst(&errors.torso) > 20.0 || worst(&errors.joint) > 20.0 {
        failures.push(line);
    }
}

fn bvh(assets: &Path, name: &str) -> BvhFile {
    load_bvh(&assets.join("bvh").join(name), &BvhOptions::default()).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn cmu_clips_onto_the_sample_characters_keep_limb_and_joint_angles() {
    let Some(assets) = assets() else { return };
    let cmu12 = bvh(&assets, "cmu_12_01_walk.bvh");
    let cmu131 = bvh(&assets, "cmu_131_03.bvh");
    let figure = load_target(&assets.join("gltf/RiggedFigure.glb"));
    let cesium = load_target(&assets.join("gltf/CesiumMan-embedded-pre2020.gltf"));
    let mut failures = Vec::new();
    for (name, clip, marks, target, tmarks) in [
        ("12_01 -> RiggedFigure", &cmu12, &CMU_12, &figure, &RIGGED_FIGURE),
        ("131_03 -> RiggedFigure", &cmu131, &CMU_131, &figure, &RIGGED_FIGURE),
        ("12_01 -> CesiumMan", &cmu12, &CMU_12, &cesium, &CESIUM_MAN),
        ("131_03 -> CesiumMan", &cmu131, &CMU_131, &cesium, &CESIUM_MAN),
    ] {
        let (errors, report) = measure(clip, marks, target, tmarks, None);
        assert_eq!(report.method, "structure", "{name}: {report:?}");
        // Only skin joints are reported, never the wrapper or mesh nodes.
        for j in &report.unmapped_rig {
            assert!(!["Z_UP", "Armature", "Proxy"].contains(&j.as_str()), "{name}: {j} reported as a joint");
        }
        check(name, &errors, &mut failures);
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

#[test]
fn the_two_cmu_naming_schemes_map_by_structure() {
    let Some(assets) = assets() else { return };
    let cmu12 = bvh(&assets, "cmu_12_01_walk.bvh");
    let cmu131 = bvh(&assets, "cmu_131_03.bvh");
    let as_target = |b: &BvhFile| Target { skeleton: b.skeleton.clone(), joints: None };
    let mut failures = Vec::new();
    let (errors, report) = measure(&cmu131, &CMU_131, &as_target(&cmu12), &CMU_12, None);
    // 131's upper arm (`LeftShoulder`) drives 12's upper arm (`LeftArm`), its collarbone
    // (`LeftCollar`) 12's (`LeftShoulder`), and the thighs are driven.
    let mapped: Vec<(&str, &str)> = report.mapped.iter().map(|(a, b)| (a.as_str(), b.as_str())).collect();
    for pair in [
        ("LeftShoulder", "LeftArm"),
        ("LeftCollar", "LeftShoulder"),
        ("RightElbow", "RightForeArm"),
        ("LeftHip", "LeftUpLeg"),
        ("RightKnee", "RightLeg"),
    ] {
        assert!(mapped.contains(&pair), "{pair:?} not in {mapped:?}");
    }
    check("131_03 -> CMU 12 skeleton", &errors, &mut failures);
    let (errors, _) = measure(&cmu12, &CMU_12, &as_target(&cmu131), &CMU_131, None);
    check("12_01 -> CMU 131 skeleton", &errors, &mut failures);
    assert!(failures.is_empty(), "{failures:#?}");
}

/// The first case: a full explicit joint map (clip joint -> rig joint) from the T-pose
/// walk onto the arms-down figure. The rest-pose difference must not survive as an offset.
#[test]
fn an_explicit_joint_map_aligns_the_rest_poses() {
    let Some(assets) = assets() else { return };
    let cmu12 = bvh(&assets, "cmu_12_01_walk.bvh");
    let figure = load_target(&assets.join("gltf/RiggedFigure.glb"));
    let pairs = [
        ("Hips", "torso_joint_1"),
        ("Spine", "torso_joint_2"),
        ("Spine1", "torso_joint_3"),
        ("Neck1", "neck_joint_1"),
        ("Head", "neck_joint_2"),
        ("LeftArm", "arm_joint_L_1"),
        ("LeftForeArm", "arm_joint_L_2"),
        ("LeftHand", "arm_joint_L_3"),
        ("RightArm", "arm_joint_R_1"),
        ("RightForeArm", "arm_joint_R_2"),
        ("RightHand", "arm_joint_R_3"),
        ("LeftUpLeg", "leg_joint_L_1"),
        ("LeftLeg", "leg_joint_L_2"),
        ("LeftFoot", "leg_joint_L_3"),
        ("LeftToeBase", "leg_joint_L_5"),
        ("RightUpLeg", "leg_joint_R_1"),
        ("RightLeg", "leg_joint_R_2"),
        ("RightFoot", "leg_joint_R_3"),
        ("RightToeBase", "leg_joint_R_5"),
    ];
    let map: BTreeMap<String, String> = pairs.iter().map(|(a, b)| (a.to_string(), b.to_string())).collect();
    let (errors, report) = measure(&cmu12, &CMU_12, &figure, &RIGGED_FIGURE, Some(map));
    assert_eq!(report.method, "joint_map");
    assert!(report.unmapped_rig.is_empty(), "{:?}", report.unmapped_rig);
    let mut failures = Vec::new();
    check("12_01 -> RiggedFigure (joint_map)", &errors, &mut failures);
    assert!(failures.is_empty(), "{failures:#?}");
}
