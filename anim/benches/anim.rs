//! Evaluation speed (issue 3): sampling plus forward kinematics per frame for the CMU
//! skeleton (cmu_12_01_walk.bvh, 38 joints with End Sites) and for Fox; the same through
//! retargeting; skinning throughput in vertices per second for Fox, CesiumMan and a generated
//! 100k-vertex, 4-influence mesh with normals, on two threads (the goal's two cores).
//!
//! Assets: `$KINETRACE_ASSETS`, else `<CARGO_MANIFEST_DIR>/../../shared/assets`; without them
//! the asset benches are skipped with a message and only the generated mesh runs.

use std::path::{Path, PathBuf};

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use glam::DAffine3;
use kinetrace_anim::mocap::{BvhOptions, load_bvh};
use kinetrace_anim::retarget::{RetargetOptions, RetargetedClip};
use kinetrace_anim::skinning::{SkinnedVertices, Skinning, skin};
use kinetrace_anim::{Clip, Pose, forward_kinematics};

mod common;

fn assets() -> Option<PathBuf> {
    test_support::require_asset(&["bvh", "gltf"])
}

fn sampling(c: &mut Criterion, assets: &Path) {
    let bvh = load_bvh(&assets.join("bvh/cmu_12_01_walk.bvh"), &BvhOptions::default()).expect("CMU walk loads");
    let skeleton = &bvh.skeleton;
    let clip = Clip::Mocap(bvh.clip.clone());
    let frames = bvh.clip.frame_count();
    let mut group = c.benchmark_group(format!("cmu_12_01_walk_{}_joints", skeleton.len()));
    group.throughput(Throughput::Elements(1));
    let mut pose = Pose::rest(skeleton);
    let mut world = Vec::with_capacity(skeleton.len());
    // A time between frames, so the slerp path runs; advanced each iteration.
    let mut f = 0usize;
    group.bench_function("sample_between_frames_plus_fk", |b| {
        b.iter(|| {
            f = (f + 7) % (frames - 1);
            clip.sample(skeleton, (f as f64 + 0.37) * bvh.frame_time, &mut pose);
            forward_kinematics(skeleton, &pose.local, DAffine3::IDENTITY, &mut world);
            world[world.len() - 1].translation
        })
    });
    group.bench_function("exact_frame_plus_fk", |b| {
        b.iter(|| {
            f = (f + 7) % frames;
            bvh.clip.sample_frame(f, &mut pose);
            forward_kinematics(skeleton, &pose.local, DAffine3::IDENTITY, &mut world);
            world[world.len() - 1].translation
        })
    });
    let (retargeted, _) =
        RetargetedClip::new(skeleton, &bvh.clip, skeleton, &RetargetOptions::default()).expect("retargets onto itself");
    let retargeted = Clip::Retargeted(Box::new(retargeted));
    group.bench_function("retargeted_onto_itself_sample_plus_fk", |b| {
        b.iter(|| {
            f = (f + 7) % (frames - 1);
            retargeted.sample(skeleton, (f as f64 + 0.37) * bvh.frame_time, &mut pose);
            forward_kinematics(skeleton, &pose.local, DAffine3::IDENTITY, &mut world);
            world[world.len() - 1].translation
        })
    });
    group.finish();

    let fox = kinetrace_anim::load_rig(&assets.join("gltf/Fox.glb")).expect("Fox loads");
    let walk = fox.animation("Walk").expect("Fox has Walk").clip.clone();
    let (start, end) = walk.time_range();
    let mut group = c.benchmark_group(format!("fox_walk_{}_nodes", fox.skeleton.len()));
    group.throughput(Throughput::Elements(1));
    let mut pose = Pose::rest(&fox.skeleton);
    let mut k = 0u32;
    group.bench_function("gltf_sample_plus_fk", |b| {
        b.iter(|| {
            k = (k + 1) % 97;
            walk.sample(&fox.skeleton, start + (end - start) * f64::from(k) / 97.0, &mut pose);
            forward_kinematics(&fox.skeleton, &pose.local, DAffine3::IDENTITY, &mut world);
            world[world.len() - 1].translation
        })
    });
    group.finish();
}

/// Skins `rig`'s first mesh posed by its animation `name` at mid-clip.
fn skin_rig(c: &mut Criterion, pool: &rayon::ThreadPool, assets: &Path, file: &str, name: &str) {
    let rig = kinetrace_anim::load_rig(&assets.join("gltf").join(file)).expect("rig loads");
    let clip = rig.animation(name).expect("animation").clip.clone();
    let (start, end) = clip.time_range();
    let mut pose = Pose::rest(&rig.skeleton);
    clip.sample(&rig.skeleton, 0.5 * (start + end), &mut pose);
    let mut world = Vec::new();
    forward_kinematics(&rig.skeleton, &pose.local, DAffine3::IDENTITY, &mut world);
    let mesh = &rig.meshes[0];
    let mut out = SkinnedVertices::default();
    let label = file.split('.').next().unwrap_or(file);
    let mut group = c.benchmark_group(format!("skin_{label}_{}_vertices_2_threads", mesh.positions.len()));
    group.throughput(Throughput::Elements(mesh.positions.len() as u64));
    for method in [Skinning::Lbs, Skinning::Dqs] {
        group.bench_function(method.name(), |b| {
            b.iter(|| pool.install(|| skin(mesh, &world, method, &mesh.default_morph_weights, &mut out)))
        });
    }
    group.finish();
}

fn bench(c: &mut Criterion) {
    let pool = common::two_cores();
    if let Some(assets) = assets() {
        sampling(c, &assets);
        skin_rig(c, &pool, &assets, "Fox.glb", "Walk");
        skin_rig(c, &pool, &assets, "CesiumMan-embedded-pre2020.gltf", "0");
    }
    let mesh = common::chain_tube(400, 250);
    let world = common::chain_pose(0.25, 0.3);
    let mut out = SkinnedVertices::default();
    let mut group =
        c.benchmark_group(format!("skin_generated_{}_vertices_4_influences_2_threads", mesh.positions.len()));
    group.throughput(Throughput::Elements(mesh.positions.len() as u64));
    group.bench_function("lbs_positions_and_normals", |b| {
        b.iter(|| pool.install(|| skin(&mesh, &world, Skinning::Lbs, &[], &mut out)))
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
