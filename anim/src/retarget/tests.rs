use super::*;
use crate::fk::forward_kinematics;
use crate::import::json_rig::{RigDesc, build_rig};
use crate::joint::JointKind;
use crate::mocap::{BvhFile, BvhOptions, parse_bvh};
use crate::skeleton::Joint;
use crate::transform::Transform;

/// A small biped: hips with two three-bone legs and a spine to the head, three frames of
/// large rotations on every joint and a moving root.
const BIPED: &str = "HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT LeftUpLeg
  {
    OFFSET 1 -0.5 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    JOINT LeftLeg
    {
      OFFSET 0 -4 0
      CHANNELS 3 Zrotation Xrotation Yrotation
      JOINT LeftFoot
      {
        OFFSET 0 -4 0.2
        CHANNELS 3 Zrotation Xrotation Yrotation
        End Site
        {
          OFFSET 0 -0.5 1
        }
      }
    }
  }
  JOINT RightUpLeg
  {
    OFFSET -1 -0.5 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    JOINT RightLeg
    {
      OFFSET 0 -4 0
      CHANNELS 3 Zrotation Xrotation Yrotation
      JOINT RightFoot
      {
        OFFSET 0 -4 0.2
        CHANNELS 3 Zrotation Xrotation Yrotation
        End Site
        {
          OFFSET 0 -0.5 1
        }
      }
    }
  }
  JOINT Spine
  {
    OFFSET 0 1 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    JOINT Head
    {
      OFFSET 0 3 0.1
      CHANNELS 3 Zrotation Xrotation Yrotation
      End Site
      {
        OFFSET 0 1 0
      }
    }
  }
}
MOTION
Frames: 3
Frame Time: 0.1
0 9 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0
1 9.2 0.5 10 -20 30 40 -10 5 -60 0 0 15 25 -35 -30 10 5 70 0 0 -5 15 5 12 -8 20 -30 40 50
2 8.9 1.5 -15 25 -40 -30 20 10 -80 0 5 20 -15 10 20 -5 0 50 10 0 10 -25 15 -20 30 -40 60 -70 80
";

fn biped() -> BvhFile {
    parse_bvh(BIPED, &BvhOptions::default()).unwrap()
}

fn world_of(skeleton: &Skeleton, pose: &Pose) -> Vec<DVec3> {
    let mut world = Vec::new();
    forward_kinematics(skeleton, &pose.local, DAffine3::IDENTITY, &mut world);
    world.iter().map(|m| m.translation).collect()
}

/// World positions of the rig posed by the retargeted clip at `t`.
fn rig_world(clip: &RetargetedClip, rig: &Skeleton, t: f64) -> Vec<DVec3> {
    let mut pose = Pose::rest(rig);
    clip.sample(rig, t, &mut pose);
    world_of(rig, &pose)
}

fn clip_world(bvh: &BvhFile, t: f64) -> Vec<DVec3> {
    let mut pose = Pose::rest(&bvh.skeleton);
    bvh.clip.sample(t, &mut pose);
    world_of(&bvh.skeleton, &pose)
}

const TIMES: [f64; 6] = [0.0, 0.03, 0.1, 0.15, 0.2, 0.5];

#[test]
fn onto_itself_is_the_identity() {
    let bvh = biped();
    let (clip, report) =
        RetargetedClip::new(&bvh.skeleton, &bvh.clip, &bvh.skeleton, &RetargetOptions::default()).unwrap();
    assert!(report.unmapped_rig.is_empty() && report.unmapped_clip.is_empty(), "{report:?}");
    assert_eq!(report.root_scale, 1.0);
    for t in TIMES {
        let (got, want) = (rig_world(&clip, &bvh.skeleton, t), clip_world(&bvh, t));
        for (j, (g, w)) in got.iter().zip(&want).enumerate() {
            assert!((*g - *w).length() < 1e-9, "t={t} joint {j}: {g} vs {w}");
        }
    }
}

#[test]
fn onto_a_scaled_copy_scales_every_position() {
    let bvh = biped();
    let joints: Vec<Joint> = bvh
        .skeleton
        .joints()
        .iter()
        .map(|j| Joint { rest: Transform { translation: j.rest.translation * 2.5, ..j.rest }, ..j.clone() })
        .collect();
    let big = Skeleton::new(joints).unwrap();
    let (clip, report) = RetargetedClip::new(&bvh.skeleton, &bvh.clip, &big, &RetargetOptions::default()).unwrap();
    assert!((report.root_scale - 2.5).abs() < 1e-12, "{}", report.root_scale);
    for t in TIMES {
        let (got, want) = (rig_world(&clip, &big, t), clip_world(&bvh, t));
        for (j, (g, w)) in got.iter().zip(&want).enumerate() {
            assert!((*g - *w * 2.5).length() < 1e-9, "t={t} joint {j}: {g} vs 2.5 x {w}");
        }
    }
}

/// A JSON rig with the biped's rest joint positions but other joint frames (every joint has a
/// rest rotation, offsets are in the rotated parent frames) and other names: the retargeted
/// joints land where the clip's do.
#[test]
fn onto_a_json_rig_with_other_rest_orientations() {
    let bvh = biped();
    let names = [
        ("Hips", "pelvis"),
        ("LeftUpLeg", "thigh_l"),
        ("LeftLeg", "calf_l"),
        ("LeftFoot", "foot_l"),
        ("LeftFoot_End", "toe_tip_l"),
        ("RightUpLeg", "thigh_r"),
        ("RightLeg", "calf_r"),
        ("RightFoot", "foot_r"),
        ("RightFoot_End", "toe_tip_r"),
        ("Spine", "spine_01"),
        ("Head", "head"),
        ("Head_End", "head_top"),
    ];
    let rig_name = |bvh_name: &str| names.iter().find(|(b, _)| *b == bvh_name).unwrap().1;
    let rest = rest_world_positions(&bvh.skeleton);
    let desc = |offsets: &[[f64; 3]]| -> RigDesc {
        let joints: Vec<serde_json::Value> = bvh
            .skeleton
            .joints()
            .iter()
            .enumerate()
            .map(|(i, j)| {
                let a = 17.0 * i as f64;
                serde_json::json!({
                    "name": rig_name(&j.name),
                    "parent": j.parent.map(|p| rig_name(&bvh.skeleton.joint(p).name)),
                    "type": if j.parent.is_none() { "free" } else { "ball" },
                    "offset": offsets[i],
                    "rotation_deg": [a - 40.0, 90.0 - a, 0.5 * a],
                })
            })
            .collect();
        serde_json::from_value(serde_json::json!({ "version": 1, "name": "other", "joints": joints })).unwrap()
    };
    // First pass for the rest world rotations, second with offsets that put every joint at
    // the biped's rest position: offset = B_parent^-1 (P_joint - P_parent).
    let first = build_rig(&desc(&vec![[0.0, 0.0, 0.0]; rest.len()])).unwrap();
    let b = rest_world_rotations(&first.skeleton);
    let offsets: Vec<[f64; 3]> = bvh
        .skeleton
        .joints()
        .iter()
        .enumerate()
        .map(|(i, j)| match j.parent {
            None => rest[i].to_array(),
            Some(p) => (b[p].inverse() * (rest[i] - rest[p])).to_array(),
        })
        .collect();
    let rig = build_rig(&desc(&offsets)).unwrap().skeleton;
    for (i, p) in rest_world_positions(&rig).iter().enumerate() {
        assert!((*p - rest[i]).length() < 1e-9, "rest of joint {i}");
    }
    assert!(rig.joints().iter().any(|j| j.rest.rotation.angle_between(DQuat::IDENTITY) > 0.5));

    // By aliases: Hips/pelvis, LeftUpLeg/thigh_l, ... ; the End Sites and the spine have no
    // alias match (the BVH's `LeftFoot_End` is not a part; `Spine` is, `spine_01` too).
    let (clip, report) = RetargetedClip::new(&bvh.skeleton, &bvh.clip, &rig, &RetargetOptions::default()).unwrap();
    let mapped: Vec<(&str, &str)> = report.mapped.iter().map(|(a, b)| (a.as_str(), b.as_str())).collect();
    for pair in [("Hips", "pelvis"), ("LeftUpLeg", "thigh_l"), ("RightLeg", "calf_r"), ("Head", "head")] {
        assert!(mapped.contains(&pair), "{pair:?} not in {mapped:?}");
    }
    assert!(report.unmapped_rig.contains(&"toe_tip_l".to_string()), "{report:?}");
    assert!(report.warnings().iter().any(|w| w.contains("toe_tip_l")));

    // With the full explicit map every joint follows the clip.
    let map: BTreeMap<String, String> = names.iter().map(|(a, b)| (a.to_string(), b.to_string())).collect();
    let options = RetargetOptions { joint_map: Some(map), ..Default::default() };
    let (clip_full, report) = RetargetedClip::new(&bvh.skeleton, &bvh.clip, &rig, &options).unwrap();
    assert!(report.unmapped_rig.is_empty());
    assert!((report.root_scale - 1.0).abs() < 1e-12);
    for t in TIMES {
        let (got, want) = (rig_world(&clip_full, &rig, t), clip_world(&bvh, t));
        for (j, (g, w)) in got.iter().zip(&want).enumerate() {
            assert!((*g - *w).length() < 1e-9, "t={t} joint {j}: {g} vs {w}");
        }
        // The alias-mapped clip agrees on every joint it drives whose parents it drives too.
        let partial = rig_world(&clip, &rig, t);
        for name in ["pelvis", "thigh_l", "calf_l", "foot_l", "thigh_r", "calf_r", "foot_r"] {
            let j = rig.find(name).unwrap();
            assert!((partial[j] - want[j]).length() < 1e-9, "t={t} {name}");
        }
    }
}

#[test]
fn unmapped_joints_keep_their_rest_pose_and_root_scales_by_leg_length() {
    let bvh = biped();
    // Rig: only hips and the left leg, with legs twice as long and another root height.
    let joint = |name: &str, parent: Option<usize>, t: DVec3| Joint {
        name: name.into(),
        parent,
        rest: Transform::from_translation(t),
        kind: JointKind::Free,
    };
    let rig = Skeleton::new(vec![
        joint("pelvis", None, DVec3::new(0.0, 20.0, 0.0)),
        joint("thigh_l", Some(0), DVec3::new(1.0, -1.0, 0.0)),
        joint("calf_l", Some(1), DVec3::new(0.0, -8.0, 0.0)),
        joint("foot_l", Some(2), DVec3::new(0.0, -8.0, 0.4)),
        joint("tail", Some(0), DVec3::new(0.0, 0.0, -3.0)),
    ])
    .unwrap();
    let (clip, report) = RetargetedClip::new(&bvh.skeleton, &bvh.clip, &rig, &RetargetOptions::default()).unwrap();
    assert_eq!(report.unmapped_rig, ["tail"]);
    assert!(report.unmapped_clip.contains(&"RightUpLeg".to_string()));
    // Leg chain thigh -> foot: clip 4 + sqrt(16.04), rig 8 + sqrt(64.16): exactly 2.
    assert!((report.root_scale - 2.0).abs() < 1e-12, "{}", report.root_scale);
    let mut pose = Pose::rest(&rig);
    clip.sample(&rig, 0.1, &mut pose);
    assert_eq!(pose.local[4], rig.joint(4).rest, "tail keeps its rest pose");
    let src = clip_world(&bvh, 0.1);
    assert!((pose.local[0].translation - src[0] * 2.0).length() < 1e-12);
}

#[test]
fn explicit_map_errors_name_the_entry() {
    let bvh = biped();
    let map = |pairs: &[(&str, &str)]| RetargetOptions {
        joint_map: Some(pairs.iter().map(|(a, b)| (a.to_string(), b.to_string())).collect()),
        ..Default::default()
    };
    let e = RetargetedClip::new(&bvh.skeleton, &bvh.clip, &bvh.skeleton, &map(&[("Hipz", "Hips")])).unwrap_err();
    assert_eq!(e.to_string(), "joint_map.Hipz: the clip has no joint 'Hipz'");
    let e = RetargetedClip::new(&bvh.skeleton, &bvh.clip, &bvh.skeleton, &map(&[("Hips", "pelvis")])).unwrap_err();
    assert_eq!(e.to_string(), "joint_map.Hips: the rig has no joint 'pelvis'");
    let e = RetargetedClip::new(&bvh.skeleton, &bvh.clip, &bvh.skeleton, &map(&[("Hips", "Hips"), ("Spine", "Hips")]))
        .unwrap_err();
    assert!(e.to_string().contains("already driven"), "{e}");
    let lonely = Skeleton::new(vec![Joint {
        name: "wing".into(),
        parent: None,
        rest: Transform::IDENTITY,
        kind: JointKind::Free,
    }])
    .unwrap();
    let e = RetargetedClip::new(&bvh.skeleton, &bvh.clip, &lonely, &RetargetOptions::default()).unwrap_err();
    assert!(e.to_string().contains("joint_map"), "{e}");
}

#[test]
fn body_parts_from_common_naming_schemes() {
    let cases = [
        ("Hips", Some((Side::Centre, "hips"))),
        ("hip", Some((Side::Centre, "hips"))),
        ("pelvis", Some((Side::Centre, "hips"))),
        ("mixamorig:Hips", Some((Side::Centre, "hips"))),
        ("LeftUpLeg", Some((Side::Left, "upperleg"))),
        ("thigh_l", Some((Side::Left, "upperleg"))),
        ("upperleg.L", Some((Side::Left, "upperleg"))),
        ("Bip01 R Thigh", Some((Side::Right, "upperleg"))),
        ("RightLeg", Some((Side::Right, "lowerleg"))),
        ("calf_r", Some((Side::Right, "lowerleg"))),
        ("shin.R", Some((Side::Right, "lowerleg"))),
        ("LeftForeArm", Some((Side::Left, "forearm"))),
        ("upper_arm.L", Some((Side::Left, "upperarm"))),
        ("LeftArm", Some((Side::Left, "upperarm"))),
        ("clavicle_l", Some((Side::Left, "shoulder"))),
        ("LeftToeBase", Some((Side::Left, "toe"))),
        ("Spine1", Some((Side::Centre, "chest"))),
        ("Head", Some((Side::Centre, "head"))),
        ("LHipJoint", None),
        ("LThumb", None),
        ("arm_joint_L_1", None),
        ("Leg", None), // a limb needs a side
        ("LeftHead", None),
    ];
    for (name, want) in cases {
        assert_eq!(body_part(name), want, "{name}");
    }
}
