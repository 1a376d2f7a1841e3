//! The per-frame deformation checks on 100k-triangle skinned meshes on two cores: global
//! volume, local volume (closed slabs) and cross-sections, self-intersection with its curve
//! length. Two subjects: a tube on a chain of 8 joints, every joint bent 25° and twisted 17°,
//! and the issue-16 subject, a two-bone tube bent 150° under LBS (the elbow folds into
//! itself). Goal (issue 16): all checks of a frame in about 20 ms. The self-intersection
//! benchmarks take the job's per-frame path: the rest pose's BVH, built once, refit.

use criterion::{Criterion, criterion_group, criterion_main};
use glam::DQuat;
use kinetrace_anim::Skeleton;
use kinetrace_anim::deform::bvh::{Aabb, Bvh};
use kinetrace_anim::deform::testmesh::{Tube, two_bone_pose, two_bone_tube};
use kinetrace_anim::deform::{LocalRegions, MeshBvh, Parts, RestTree, Welding};
use kinetrace_anim::joint::JointKind;
use kinetrace_anim::skeleton::Joint;
use kinetrace_anim::skinning::{SkinnedVertices, Skinning, skin, skinning_matrices_f64};
use kinetrace_anim::transform::Transform;

mod common;

fn bench(c: &mut Criterion) {
    let mesh = common::chain_tube(224, 224);
    let tris = mesh.indices.len();
    assert!(tris >= 100_000);
    let joints: Vec<Joint> = (0..common::JOINTS)
        .map(|j| Joint {
            name: format!("j{j}"),
            parent: j.checked_sub(1),
            rest: Transform::from_translation(glam::DVec3::new(if j == 0 { 0.0 } else { 1.0 }, 0.0, 0.0)),
            kind: JointKind::Free,
        })
        .collect();
    let skeleton = Skeleton::new(joints).unwrap();
    let pool = common::two_cores();
    // Baseline work, once per job.
    let welded = Welding::new(&mesh.positions).triangles(&mesh.indices);
    let parts = Parts::new(&welded);
    let rest = parts.closed_volume(&mesh.positions, &mesh.indices);
    let regions = LocalRegions::new(&mesh, &skeleton);
    let tree = RestTree::new(&mesh.positions, &mesh.indices);
    // A frame: every joint bent 25 degrees and twisted 17.
    let world = common::chain_pose(25f64.to_radians(), 17f64.to_radians());
    let mut out = SkinnedVertices::default();
    skin(&mesh, &world, Skinning::Lbs, &[], &mut out);
    let palette = skinning_matrices_f64(&mesh, &world);
    let mut group = c.benchmark_group(format!("checks_{}k_triangles_2_threads", tris / 1000));
    group.bench_function("global_volume", |b| {
        b.iter(|| pool.install(|| parts.closed_volume(&out.positions, &mesh.indices) / rest))
    });
    group.bench_function("local_volume_and_cross_sections", |b| {
        b.iter(|| pool.install(|| regions.measure(&out.positions, &mesh.indices, &palette)))
    });
    let boxes: Vec<Aabb> =
        mesh.indices.iter().map(|t| Aabb::of_triangle(&t.map(|v| out.positions[v as usize]))).collect();
    group.bench_function("bvh_build", |b| b.iter(|| pool.install(|| Bvh::build(boxes.clone()))));
    let rest_boxes: Vec<Aabb> =
        mesh.indices.iter().map(|t| Aabb::of_triangle(&t.map(|v| mesh.positions[v as usize]))).collect();
    let rest_bvh = Bvh::build_refittable(rest_boxes);
    group.bench_function("bvh_refit", |b| {
        b.iter(|| {
            let mut bvh = rest_bvh.clone();
            bvh.refit(boxes.clone());
            bvh
        })
    });
    let bvh = Bvh::build(boxes.clone());
    group.bench_function("broad_phase_box_pairs", |b| b.iter(|| pool.install(|| bvh.self_pairs(&|_, _| false))));
    group.bench_function("self_intersection", |b| {
        b.iter(|| pool.install(|| MeshBvh::refit(&tree, &out.positions, &mesh.indices).self_intersections(&welded)))
    });
    group.bench_function("all_checks", |b| {
        b.iter(|| {
            pool.install(|| {
                let v = parts.closed_volume(&out.positions, &mesh.indices) / rest;
                let l = regions.measure(&out.positions, &mesh.indices, &palette);
                let x = MeshBvh::refit(&tree, &out.positions, &mesh.indices).self_intersections(&welded);
                (v, l.len(), x.len())
            })
        })
    });
    group.finish();
}

/// The two-bone tube bent 150 degrees: every check of a frame, as the job runs them.
fn bent_tube(c: &mut Criterion) {
    let t = Tube { length: 2.0, radius: 0.25, rings: 392, segments: 128 };
    let (skeleton, mesh) = two_bone_tube(&t, 0.5);
    let tris = mesh.indices.len();
    assert!(tris >= 100_000);
    let pool = common::two_cores();
    let welded = Welding::new(&mesh.positions).triangles(&mesh.indices);
    let parts = Parts::new(&welded);
    let rest = parts.closed_volume(&mesh.positions, &mesh.indices);
    let regions = LocalRegions::new(&mesh, &skeleton);
    // Once per job: the rest pose's tree, refit every frame.
    let tree = RestTree::new(&mesh.positions, &mesh.indices);
    let world = two_bone_pose(&t, DQuat::from_rotation_z(150f64.to_radians()));
    let mut out = SkinnedVertices::default();
    skin(&mesh, &world, Skinning::Lbs, &[], &mut out);
    let palette = skinning_matrices_f64(&mesh, &world);
    let mut group = c.benchmark_group(format!("checks_bent_tube_{}k_triangles_2_threads", tris / 1000));
    group.bench_function("local_volume_and_cross_sections", |b| {
        b.iter(|| pool.install(|| regions.measure(&out.positions, &mesh.indices, &palette)))
    });
    group.bench_function("self_intersection_and_curve_length", |b| {
        b.iter(|| {
            pool.install(|| {
                let bvh = MeshBvh::refit(&tree, &out.positions, &mesh.indices);
                let pairs = bvh.self_intersections(&welded);
                bvh.curve_length(&bvh, &pairs)
            })
        })
    });
    group.bench_function("all_checks", |b| {
        b.iter(|| {
            pool.install(|| {
                let v = parts.closed_volume(&out.positions, &mesh.indices) / rest;
                let l = regions.measure(&out.positions, &mesh.indices, &palette);
                let bvh = MeshBvh::refit(&tree, &out.positions, &mesh.indices);
                let pairs = bvh.self_intersections(&welded);
                (v, l.len(), bvh.curve_length(&bvh, &pairs))
            })
        })
    });
    group.finish();
}

criterion_group!(benches, bench, bent_tube);
criterion_main!(benches);
