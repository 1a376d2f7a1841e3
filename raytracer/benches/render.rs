//! Render time per sample of the peer comparisons' reference scene (`fixtures::reference_scene`,
//! `max_depth` 4), one thread, at a size that keeps a criterion run short (64x64, 16 spp: the
//! camera-ray frustum and packets apply as in full renders). For instruction counts, which
//! stay repeatable on a loaded machine, run `examples/reference_scene` under callgrind.
//! `cargo bench -p kinetrace-raytracer --bench render -- --warm-up-time 1 --measurement-time 5`

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use kinetrace_raytracer::{RenderSettings, SceneAccel, fixtures::reference_scene, render};

fn bench(c: &mut Criterion) {
    let (scene, camera) = reference_scene();
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let accel = pool.install(|| SceneAccel::build(&scene).unwrap());
    let settings = RenderSettings { width: 64, height: 64, spp: 16, max_depth: 4, seed: 1, frame: 0 };
    let mut g = c.benchmark_group("render");
    g.sample_size(10);
    // Throughput in samples (pixels x spp), so criterion reports samples per second.
    g.throughput(Throughput::Elements(u64::from(settings.width * settings.height * settings.spp)));
    g.bench_function("reference_scene_64x64_16spp_1_thread", |b| {
        b.iter(|| pool.install(|| render(&scene, &accel, &camera, &settings).unwrap()))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
