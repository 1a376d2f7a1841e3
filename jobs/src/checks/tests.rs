//! Checks on analytic tubes: named joints, masks, rest-pose intersections.

use super::*;
use anim::deform::testmesh::{Tube, two_bone_pose, two_bone_tube};
use anim::skinning::{SkinnedVertices, Skinning, skin};
use anim::{Clip, Rig, RigSource};
use glam::{DAffine3, DQuat};

fn tube_rig() -> (Rig, Tube) {
    let t = Tube { rings: 33, segments: 16, ..Default::default() };
    let (skeleton, mesh) = two_bone_tube(&t, 1.0);
    let rig = Rig {
        name: "tube".into(),
        source: RigSource::Json,
        skeleton,
        meshes: vec![mesh],
        animations: Vec::new(),
        cameras: Vec::new(),
        materials: Default::default(),
        warnings: Vec::new(),
    };
    (rig, t)
}

/// An evaluator of the tube rig posed by `rotation` at the elbow, skinned by `method`.
fn posed<'a>(rig: &'a Rig, t: &Tube, method: Skinning, rotation: DQuat) -> Evaluator<'a> {
    let mut eval = Evaluator::new(rig, &Clip::Rest, method);
    eval.world = two_bone_pose(t, rotation);
    let mut out = SkinnedVertices::default();
    skin(&rig.meshes[0], &eval.world, method, &[], &mut out);
    eval.skinned = vec![out];
    eval
}

fn check<'a>(results: &'a [CheckResult], name: &str) -> &'a CheckResult {
    results.iter().find(|r| r.check == name).unwrap_or_else(|| panic!("no {name} result in {results:?}"))
}

#[test]
fn twist_and_bend_fail_with_named_joints_and_masks() {
    let (rig, t) = tube_rig();
    // Folds judged too, so the 150 degree bend's fold fails the intersection check itself.
    let spec = ChecksSpec { joint_limits: false, max_fold_length: Some(0.02), ..Default::default() };
    for (method, rotation, fails) in [
        (Skinning::Lbs, DQuat::from_rotation_x(std::f64::consts::PI), true),
        (Skinning::Dqs, DQuat::from_rotation_x(std::f64::consts::PI), false),
        (Skinning::Lbs, DQuat::from_rotation_z(150f64.to_radians()), true),
    ] {
        let baseline = CheckBaseline::with_skinning(&rig, &[], method);
        assert!(baseline.notes(&rig).is_empty(), "{:?}", baseline.notes(&rig));
        let eval = posed(&rig, &t, method, rotation);
        let (results, masks) = run_checks_with_masks(&spec, &baseline, &eval);
        let failed: Vec<&CheckResult> = results.iter().filter(|r| !r.passed).collect();
        assert_eq!(!failed.is_empty(), fails, "{method:?} {rotation:?}: {results:#?}");
        let faces = rig.meshes[0].indices.len();
        assert_eq!((masks[0].intersection.len(), masks[0].volume.len()), (faces, faces));
        if method == Skinning::Lbs && rotation.x.abs() > 0.5 {
            // The candy wrapper: local volume and cross-section name the joints.
            let local = check(&results, "local_volume");
            assert!(!local.passed && local.message.contains("root"), "{}", local.message);
            assert!(!check(&results, "cross_section").passed);
            assert!(masks[0].volume.iter().any(|v| *v < -0.1));
        }
        if rotation.z.abs() > 0.5 {
            let x = check(&results, "intersection");
            assert!(!x.passed && x.values[0] > 0.0 && x.message.contains("elbow"), "{}", x.message);
            assert!(masks[0].intersection.contains(&1.0));
            let again: CheckResult = serde_json::from_str(&serde_json::to_string(x).unwrap()).unwrap();
            assert_eq!(&again, x);
        }
    }
}

#[test]
fn a_failed_cross_section_is_tinted_in_the_overlay() {
    let (rig, t) = tube_rig();
    let spec = ChecksSpec { joint_limits: false, intersections: false, ..Default::default() };
    let baseline = CheckBaseline::with_skinning(&rig, &[], Skinning::Lbs);
    let eval = posed(&rig, &t, Skinning::Lbs, DQuat::from_rotation_x(170f64.to_radians()));
    let (results, _) = run_checks_with_masks(&spec, &baseline, &eval);
    let pinch = check(&results, "cross_section");
    assert!(!pinch.passed, "{pinch:?}");
    let (k, worst) = pinch.values.iter().copied().enumerate().min_by(|a, b| a.1.total_cmp(&b.1)).unwrap();
    let joint = rig.skeleton.find(pinch.details[k]["joint"].as_str().unwrap()).unwrap();
    let along = pinch.details[k]["along_bone"].as_f64().unwrap();
    let region = baseline.meshes[0].regions.regions.iter().find(|r| r.joint == joint).unwrap();
    let slab = region.slabs.iter().find(|s| s.t == along).unwrap();
    let indices = &rig.meshes[0].indices;
    let in_slab = |f: u32| indices[f as usize].iter().any(|v| slab.vertices.contains(v));
    // Where the volume mask reads no change (a slab the local check does not judge alone),
    // the pinched slab's faces read the pinch as a loss; a larger change already there stays.
    let mut mask = vec![0.0f32; indices.len()];
    let bigger = *region.faces.iter().find(|&&f| in_slab(f)).unwrap();
    mask[bigger as usize] = -0.95;
    super::local::mark_pinch(&mut mask, region, along, worst, indices);
    for (f, v) in mask.iter().enumerate() {
        let expected = if f as u32 == bigger {
            -0.95
        } else if region.faces.contains(&(f as u32)) && in_slab(f as u32) {
            (worst - 1.0) as f32
        } else {
            0.0
        };
        assert_eq!(*v, expected, "face {f}");
    }
    assert!(mask.iter().filter(|v| **v < 0.0).count() > 8);
}

#[test]
fn rest_pose_intersections_are_the_rigs_own() {
    let (mut rig, t) = tube_rig();
    // A second tube crossing the first at rest: reported once, never per frame.
    let mut other = rig.meshes[0].clone();
    other.name = "cross".into();
    for p in &mut other.positions {
        *p = glam::Vec3::new(1.0 + p.y, p.x - 1.0, p.z);
    }
    rig.meshes.push(other);
    let baseline = CheckBaseline::with_skinning(&rig, &[], Skinning::Lbs);
    let notes = baseline.notes(&rig);
    assert!(notes.iter().any(|n| n.contains("'tube#0' and 'cross#0' interpenetrate")), "{notes:?}");
    let clip = Clip::Rest;
    let mut eval = Evaluator::new(&rig, &clip, Skinning::Lbs);
    eval.world = two_bone_pose(&t, DQuat::from_rotation_x(0.3));
    eval.skinned = rig
        .meshes
        .iter()
        .map(|m| {
            let mut out = SkinnedVertices::default();
            skin(m, &eval.world, Skinning::Lbs, &[], &mut out);
            out
        })
        .collect();
    let spec = ChecksSpec { joint_limits: false, ..Default::default() };
    let results = run_checks(&spec, &baseline, &eval);
    let x = check(&results, "intersection");
    assert!(x.passed && x.message.contains("rest-pose pairs not counted"), "{}", x.message);
    // The ground check flags faces below the given height.
    let spec = ChecksSpec { ground_height: Some(0.0), ..spec };
    let x = run_checks(&spec, &baseline, &eval).into_iter().find(|r| r.check == "intersection").unwrap();
    assert!(!x.passed && x.subjects.iter().any(|s| s.ends_with("x ground")), "{}", x.message);
}

/// A rig that scales its joints on purpose (RecursiveSkeletons sizes instanced copies of one
/// mesh by 0.1 and 0.3 through its bind matrices) keeps its volume: the checks measure
/// against the volume the joints' own scales leave. A bend under LBS still fails on top.
#[test]
fn joint_scale_is_not_volume_loss() {
    let (rig, t) = tube_rig();
    let spec = ChecksSpec { joint_limits: false, intersections: false, ..Default::default() };
    let baseline = CheckBaseline::with_skinning(&rig, &[], Skinning::Lbs);
    let mut eval = Evaluator::new(&rig, &Clip::Rest, Skinning::Lbs);
    let scale = DAffine3::from_scale(glam::DVec3::splat(0.3));
    let run = |eval: &mut Evaluator, rotation: DQuat| {
        eval.world = two_bone_pose(&t, rotation).into_iter().map(|m| scale * m).collect();
        let mut out = SkinnedVertices::default();
        skin(&rig.meshes[0], &eval.world, Skinning::Lbs, &[], &mut out);
        eval.skinned = vec![out];
        run_checks(&spec, &baseline, eval)
    };
    let results = run(&mut eval, DQuat::IDENTITY);
    assert!(results.iter().all(|r| r.passed), "{results:#?}");
    for r in &results {
        assert!(r.values.iter().all(|v| (v - 1.0).abs() < 1e-4), "{}: {:?}", r.check, r.values);
    }
    let results = run(&mut eval, DQuat::from_rotation_x(std::f64::consts::PI));
    assert!(!check(&results, "local_volume").passed && !check(&results, "cross_section").passed, "{results:#?}");
}

/// A failing check names its worst subjects first and says how many more there are.
#[test]
fn long_failure_lists_are_cut_worst_first() {
    let items: Vec<(f64, String)> = (0..20).map(|i| (i as f64, format!("j{i}"))).collect();
    let text = worst_first(items, ", ");
    assert!(text.starts_with("j19, j18, j17"), "{text}");
    assert!(text.ends_with(&format!(" and {} more", 20 - MESSAGE_ITEMS)), "{text}");
    assert_eq!(worst_first(vec![(1.0, "a".into())], ", "), "a");
}

/// By default a fold (the 150 degree bend folding the tube onto itself at the elbow) is
/// reported with its length but judged by the local checks, which fail it; a collision
/// between two separate parts of one mesh fails the intersection check.
#[test]
fn folds_are_reported_and_collisions_fail() {
    let (rig, t) = tube_rig();
    let spec = ChecksSpec { joint_limits: false, ..Default::default() };
    let baseline = CheckBaseline::with_skinning(&rig, &[], Skinning::Lbs);
    let eval = posed(&rig, &t, Skinning::Lbs, DQuat::from_rotation_z(150f64.to_radians()));
    let (results, masks) = run_checks_with_masks(&spec, &baseline, &eval);
    let x = check(&results, "intersection");
    assert!(
        x.passed && x.message.contains("skin folds at joints") && x.message.contains("tube#0 folds"),
        "{}",
        x.message
    );
    assert!(x.values[0] > 0.5, "the fold is long: {:?}", x.values);
    assert!(!masks[0].intersection.contains(&1.0), "an unjudged fold is not drawn as a failure");
    let local_failed =
        results.iter().any(|r| !r.passed && matches!(r.check.as_str(), "local_volume" | "cross_section" | "volume"));
    assert!(local_failed, "the volume checks judge the fold: {results:#?}");

    // Two copies of the tube in one mesh, side by side at rest, moved into each other.
    let (mut rig, t) = tube_rig();
    let m = &mut rig.meshes[0];
    let n = m.positions.len() as u32;
    let shifted: Vec<glam::Vec3> = m.positions.iter().map(|p| *p + glam::Vec3::new(0.0, 0.0, 3.0)).collect();
    m.positions.extend(shifted);
    let more: Vec<[u32; 3]> = m.indices.iter().map(|t| t.map(|v| v + n)).collect();
    m.indices.extend(more);
    let lists: Vec<Vec<(u16, f32)>> =
        (0..2 * n as usize).map(|v| m.influences.of(v % n as usize).map(|(j, w)| (j as u16, w)).collect()).collect();
    m.influences = anim::Influences::from_lists(&lists, 1e-3).0;
    if let Some(normals) = m.normals.as_mut() {
        let copy = normals.clone();
        normals.extend(copy);
    }
    let baseline = CheckBaseline::with_skinning(&rig, &[], Skinning::Lbs);
    let mut eval = Evaluator::new(&rig, &Clip::Rest, Skinning::Lbs);
    eval.world = two_bone_pose(&t, DQuat::IDENTITY);
    let mut out = SkinnedVertices::default();
    skin(&rig.meshes[0], &eval.world, Skinning::Lbs, &[], &mut out);
    for p in &mut out.positions[n as usize..] {
        p.z -= 3.0;
        p.y += 0.3 * t.radius;
    }
    eval.skinned = vec![out];
    let x = run_checks(&spec, &baseline, &eval).into_iter().find(|r| r.check == "intersection").unwrap();
    assert!(!x.passed && x.message.contains("tube#0 self"), "{}", x.message);
}
