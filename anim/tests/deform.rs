//! The deformation checks on the experiments they exist for: the candy wrapper (a twisted
//! two-bone tube), an elbow bent past its limit, and the rest poses of the shipped models.

use std::path::PathBuf;

use glam::{DAffine3, DQuat, Vec3};
use kinetrace_anim::deform::intersect::faces_of_self;
use kinetrace_anim::deform::testmesh::{Tube, two_bone_pose, two_bone_tube};
use kinetrace_anim::deform::{LocalRegions, MeshBvh, Parts, Welding, self_intersections};
use kinetrace_anim::skinning::{SkinnedVertices, Skinning, skin, skinning_matrices_f64};
use kinetrace_anim::{Pose, forward_kinematics};

const LOCAL_LIMIT: f64 = 0.10;

fn candy(method: Skinning) -> (Vec<Option<f64>>, Vec<Option<f64>>, f64) {
    let t = Tube { rings: 65, segments: 32, ..Default::default() };
    let (skeleton, mesh) = two_bone_tube(&t, 1.0);
    let regions = LocalRegions::new(&mesh, &skeleton);
    let world = two_bone_pose(&t, DQuat::from_rotation_x(std::f64::consts::PI));
    let mut out = SkinnedVertices::default();
    skin(&mesh, &world, method, &[], &mut out);
    let m = regions.measure(&out.positions, &mesh.indices, &skinning_matrices_f64(&mesh, &world));
    let welded = Welding::new(&mesh.positions).triangles(&mesh.indices);
    let parts = Parts::new(&welded);
    let global =
        parts.closed_volume(&out.positions, &mesh.indices) / parts.closed_volume(&mesh.positions, &mesh.indices);
    (m.iter().map(|r| r.volume_ratio).collect(), m.iter().map(|r| r.min_radius.map(|x| x.0)).collect(), global)
}

#[test]
fn candy_wrapper_fails_lbs_and_passes_dqs() {
    let (lbs_vol, lbs_rad, lbs_global) = candy(Skinning::Lbs);
    let (dqs_vol, dqs_rad, dqs_global) = candy(Skinning::Dqs);
    eprintln!("LBS local {lbs_vol:?} radius {lbs_rad:?} global {lbs_global}");
    eprintln!("DQS local {dqs_vol:?} radius {dqs_rad:?} global {dqs_global}");
    // LBS collapses the tube at the twist: a region loses more than the 10% limit and the
    // ring at the joint shrinks to (almost) nothing.
    assert!(lbs_vol.iter().flatten().any(|v| (v - 1.0).abs() > LOCAL_LIMIT));
    assert!(lbs_rad.iter().flatten().any(|r| *r < 0.5));
    // DQS keeps every region within 1% and every ring round.
    assert!(dqs_vol.iter().all(|v| v.is_some_and(|v| (v - 1.0).abs() < 0.01)), "{dqs_vol:?}");
    assert!(dqs_rad.iter().flatten().all(|r| (r - 1.0).abs() < 0.01), "{dqs_rad:?}");
    assert!((dqs_global - 1.0).abs() < 0.01 && lbs_global < 0.95);
}

#[test]
fn elbow_bent_past_its_limit_intersects_inside_the_bend() {
    let t = Tube { rings: 33, segments: 24, ..Default::default() };
    let (_, mesh) = two_bone_tube(&t, 0.5);
    let welded = Welding::new(&mesh.positions).triangles(&mesh.indices);
    let mut out = SkinnedVertices::default();
    // At rest and at a moderate bend the tube is clean.
    for angle in [0.0_f64, 60.0] {
        let world = two_bone_pose(&t, DQuat::from_rotation_z(angle.to_radians()));
        skin(&mesh, &world, Skinning::Lbs, &[], &mut out);
        assert!(self_intersections(&out.positions, &mesh.indices, &welded).is_empty(), "{angle} degrees");
    }
    // 150 degrees about z folds the far bone toward +y: the inside of the bend is +y.
    let world = two_bone_pose(&t, DQuat::from_rotation_z(150f64.to_radians()));
    skin(&mesh, &world, Skinning::Lbs, &[], &mut out);
    let pairs = self_intersections(&out.positions, &mesh.indices, &welded);
    assert!(!pairs.is_empty(), "a 150 degree LBS bend must intersect itself");
    let faces = faces_of_self(&pairs);
    let centre = |f: u32| mesh.indices[f as usize].iter().map(|&v| mesh.positions[v as usize]).sum::<Vec3>() / 3.0;
    for &f in &faces {
        // Folded this far, the two halves press together along their inner sides.
        assert!(centre(f).y > -0.05, "face {f} at bind {} is not on the inside of the bend", centre(f));
    }
    assert!(faces.iter().any(|&f| (centre(f).x - 1.0).abs() < 0.2), "nothing found at the elbow itself");
    eprintln!("elbow 150 deg LBS: {} pairs, {} faces", pairs.len(), faces.len());
}

/// The intersection severity (curve length over model size) of the elbow bent 150 degrees
/// under LBS, on a 2k and a 200k triangle version of the same tube: the pair count grows
/// with the resolution, the curve length does not.
#[test]
fn intersection_severity_does_not_depend_on_resolution() {
    let measure = |rings: usize, segments: usize| {
        let t = Tube { rings, segments, ..Default::default() };
        let (_, mesh) = two_bone_tube(&t, 0.5);
        let welded = Welding::new(&mesh.positions).triangles(&mesh.indices);
        let world = two_bone_pose(&t, DQuat::from_rotation_z(150f64.to_radians()));
        let mut out = SkinnedVertices::default();
        skin(&mesh, &world, Skinning::Lbs, &[], &mut out);
        let bvh = MeshBvh::new(&out.positions, &mesh.indices);
        let pairs = bvh.self_intersections(&welded);
        let size = (2.0f64 * 2.0 + 0.5 * 0.5 * 2.0).sqrt();
        (mesh.indices.len(), pairs.len(), bvh.curve_length(&bvh, &pairs) / size)
    };
    let (coarse_tris, coarse_pairs, coarse) = measure(42, 24);
    let (fine_tris, fine_pairs, fine) = measure(417, 240);
    eprintln!("{coarse_tris} triangles: {coarse_pairs} pairs, severity {coarse}");
    eprintln!("{fine_tris} triangles: {fine_pairs} pairs, severity {fine}");
    assert!((1900..2100).contains(&coarse_tris) && (195_000..205_000).contains(&fine_tris));
    assert!(fine_pairs > 5 * coarse_pairs, "the pair count should grow with the resolution");
    assert!(coarse > 0.05, "the fold must be a severe intersection: {coarse}");
    assert!((fine / coarse - 1.0).abs() < 0.15, "severity {coarse} at 2k vs {fine} at 200k");
}

fn assets() -> Option<PathBuf> {
    test_support::require_asset(&["gltf"])
}

/// The shipped models' meshes in their rest poses (LBS and DQS) and bind poses: the expected
/// self-intersection set of every one is empty. Measured on the 7 sample models (99 meshes,
/// 2 to 4672 triangles): no pair under either skinning nor in the bind pose, so a change
/// that makes the detector see a pair here (a lost weld, a bad skin) fails, and the other
/// tests of this file show the detector does find pairs where there are some. The files'
/// mesh count is the expected one too, so the test cannot pass by looking at nothing.
const EXPECTED_MESHES: usize = 99;

#[test]
fn rest_poses_of_the_shipped_models_do_not_intersect_themselves() {
    let Some(dir) = assets() else { return };
    let mut checked = Vec::new();
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir.join("gltf"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| matches!(p.extension().and_then(|e| e.to_str()), Some("gltf" | "glb")))
        .collect();
    files.sort();
    for path in files {
        let rig = kinetrace_anim::load_rig(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let pose = Pose::rest(&rig.skeleton);
        let mut world = Vec::new();
        forward_kinematics(&rig.skeleton, &pose.local, DAffine3::IDENTITY, &mut world);
        for mesh in &rig.meshes {
            let welded = Welding::new(&mesh.positions).triangles(&mesh.indices);
            let mut runs = Vec::new();
            for method in [Skinning::Lbs, Skinning::Lbs, Skinning::Dqs] {
                let mut out = SkinnedVertices::default();
                skin(mesh, &world, method, &mesh.default_morph_weights, &mut out);
                runs.push(self_intersections(&out.positions, &mesh.indices, &welded));
            }
            // The same pose gives the same set, every time.
            assert_eq!(runs[0], runs[1], "{} {}", path.display(), mesh.name);
            let regions = LocalRegions::new(mesh, &rig.skeleton);
            let bind = regions.measure(&mesh.positions, &mesh.indices, &vec![DAffine3::IDENTITY; mesh.joints.len()]);
            // Measured on the bind pose against the bind pose itself: every ratio is 1, and
            // the regions' closed volumes add up to the closed mesh's.
            for m in bind {
                assert!(m.volume_ratio.is_none_or(|v| (v - 1.0).abs() < 1e-9));
                assert!(m.worst_slab.is_none_or(|(v, _)| (v - 1.0).abs() < 1e-9));
            }
            let parts = Parts::new(&welded);
            // The regions add up to the closed mesh: every cell is closed at its cuts and the
            // caps cancel between neighbours (see `anim::deform::cells`), junctions of three
            // or more cells included (Fox: 68 cells, gap 9e-16).
            if parts.is_closed() {
                let sum: f64 = regions.regions.iter().map(|r| r.rest_volume).sum();
                let whole = parts.closed_volume(&mesh.positions, &mesh.indices);
                let gap = (sum - whole).abs() / whole.abs().max(1e-300);
                assert!(gap <= 1e-9, "{}: {sum} vs {whole}", mesh.name);
                assert!(regions.cells.exactly_closed().iter().all(|&c| c), "{}: a cell is not closed", mesh.name);
            }
            let bind_pairs = self_intersections(&mesh.positions, &mesh.indices, &welded);
            let name = format!("{} '{}'", path.file_name().unwrap().to_string_lossy(), mesh.name);
            assert!(runs[0].is_empty(), "{name}: rest pose under LBS intersects itself: {:?}", runs[0]);
            assert!(runs[2].is_empty(), "{name}: rest pose under DQS intersects itself: {:?}", runs[2]);
            assert!(bind_pairs.is_empty(), "{name}: bind pose intersects itself: {bind_pairs:?}");
            checked.push(name);
        }
    }
    assert_eq!(checked.len(), EXPECTED_MESHES, "meshes checked: {checked:?}");
}
