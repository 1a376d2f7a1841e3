//! Closest-hit throughput of `SceneAccel::closest_hits` on incoherent rays against an
//! 81,920-triangle icosphere (the scene of `tests/peers/embree`), and the per-frame BVH
//! build. `cargo bench -p kinetrace-raytracer --bench trace -- --warm-up-time 1 --measurement-time 3`

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use kinetrace_raytracer::{Environment, Material, Scene, SceneAccel, TriangleMesh, glam::Vec3};

/// The unit icosphere with `subdiv` subdivisions, as positions and triangles.
fn icosphere(subdiv: u32) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let mesh = kinetrace_raytracer::fixtures::icosphere("sphere", Vec3::ZERO, 1.0, subdiv, false);
    (mesh.positions, mesh.indices)
}

fn scene_and_rays() -> (Scene, Vec<[f32; 6]>) {
    let (positions, indices) = icosphere(6);
    let mut s = 0x9E37_79B9u32;
    let mut rnd = move || {
        s ^= s << 13;
        s ^= s >> 17;
        s ^= s << 5;
        s as f32 / u32::MAX as f32
    };
    let mut in_ball = move || loop {
        let p = Vec3::new(rnd() * 2.0 - 1.0, rnd() * 2.0 - 1.0, rnd() * 2.0 - 1.0);
        if p.length_squared() <= 1.0 && p.length_squared() > 1e-6 {
            return p;
        }
    };
    // Origins on the sphere of radius 3, aimed at uniform points of the ball of radius 0.9.
    let rays = (0..1 << 18)
        .map(|_| {
            let o = in_ball().normalize() * 3.0;
            let d = (in_ball() * 0.9 - o).normalize();
            [o.x, o.y, o.z, d.x, d.y, d.z]
        })
        .collect();
    let mesh = TriangleMesh { name: "ico".into(), positions, indices, ..Default::default() };
    let scene = Scene {
        meshes: vec![mesh],
        materials: vec![Material::Diffuse { albedo: Vec3::ONE }],
        lights: Vec::new(),
        ground: None,
        environment: Environment::Constant(Vec3::ZERO),
        ..Default::default()
    };
    (scene, rays)
}

fn bench(c: &mut Criterion) {
    let (scene, rays) = scene_and_rays();
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let accel = pool.install(|| SceneAccel::build(&scene).unwrap());
    let mut g = c.benchmark_group("trace");
    g.sample_size(10);
    g.throughput(Throughput::Elements(rays.len() as u64));
    g.bench_function("closest_hits_incoherent_1_thread", |b| b.iter(|| pool.install(|| accel.closest_hits(&rays))));
    g.finish();
    let mut g = c.benchmark_group("bvh");
    g.sample_size(10);
    g.bench_function("build_81920_tris_1_thread", |b| b.iter(|| pool.install(|| SceneAccel::build(&scene).unwrap())));
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
