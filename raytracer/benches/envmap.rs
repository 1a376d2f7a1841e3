//! Cost of environment-map lighting: one 64 x 48 frame at 16 spp of a sphere on a ground
//! under a sky map with a small bright sun (next-event estimation toward the map + MIS),
//! against the same frame under a constant environment (BSDF rays only), and the raw cost
//! of one importance-sampled map lookup. Single thread.
//! `cargo bench -p kinetrace-raytracer --bench envmap -- --warm-up-time 1 --measurement-time 3`

use criterion::{Criterion, criterion_group, criterion_main};
use kinetrace_raytracer::{
    Camera, Environment, EnvironmentMap, GroundPlane, RenderSettings, SceneAccel, fixtures, glam::Vec3, render,
};

/// 128 x 64 sky: blue gradient above the horizon, dim below, a 2 x 2 texel sun.
fn sky() -> EnvironmentMap {
    let (w, h) = (128u32, 64u32);
    let texels = (0..w * h)
        .map(|i| {
            let (x, y) = (i % w, i / w);
            let elevation = 90.0 - 180.0 * (y as f32 + 0.5) / h as f32;
            if (x == 20 || x == 21) && (y == 17 || y == 18) {
                [20000.0, 18000.0, 15000.0]
            } else if elevation > 0.0 {
                let t = elevation / 90.0;
                [0.3 + 0.2 * (1.0 - t), 0.45 + 0.2 * (1.0 - t), 0.9]
            } else {
                [0.05; 3]
            }
        })
        .collect();
    EnvironmentMap::from_texels(w, h, texels).unwrap()
}

fn bench(c: &mut Criterion) {
    let mut scene = fixtures::empty_scene(0.7);
    scene.meshes.push(fixtures::icosphere("ball", Vec3::new(0.0, 1.0, 0.0), 1.0, 4, true));
    scene.ground = Some(GroundPlane { height: 0.0, albedo: Vec3::splat(0.5) });
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let accel = pool.install(|| SceneAccel::build(&scene).unwrap());
    let camera = Camera::look_at(Vec3::new(0.0, 1.5, 5.0), Vec3::new(0.0, 0.8, 0.0), Vec3::Y, 40.0);
    let settings = RenderSettings { width: 64, height: 48, spp: 16, max_depth: 5, seed: 1, frame: 0 };
    let map = sky();
    let mut g = c.benchmark_group("envmap");
    g.sample_size(10);
    for (name, env) in [
        ("frame_map_nee_mis", Environment::Map(map.clone())),
        ("frame_constant_env", Environment::Constant(Vec3::splat(0.5))),
    ] {
        scene.environment = env;
        g.bench_function(name, |b| b.iter(|| pool.install(|| render(&scene, &accel, &camera, &settings).unwrap())));
    }
    let dirs: Vec<Vec3> = (0..4096)
        .map(|i| {
            let (a, b) = (i as f32 * 0.618_034, i as f32 * 0.414_214);
            Vec3::new(a.sin() * b.cos(), a.cos(), a.sin() * b.sin())
        })
        .collect();
    g.bench_function("radiance_lookup_4096", |b| b.iter(|| dirs.iter().map(|&d| map.radiance(d).x).sum::<f32>()));
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
