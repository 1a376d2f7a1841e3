//! Renders the peer-comparison reference scene (`tests/peers/reference_scene.py`: a diffuse
//! icosphere(5) on a ground plane under one rect light, 256x256, `max_depth` 4) in-process and
//! prints the render time per sample and a hash of every film channel's bits.
//!
//! A fixed-size workload for `valgrind --tool=callgrind` (instruction counts are repeatable on
//! a loaded machine where wall time is not) and a bit-identity check across changes to the
//! integrator: the same arguments must print the same hash.
//!
//! `cargo run -p kinetrace-raytracer --example reference_scene -- [SPP] [THREADS] [SIZE]`
//! (defaults 32, 1, 256). The scene is `fixtures::reference_scene` (see there how it differs
//! from the peer scripts' GLB). `benches/render.rs` times the same scene with criterion.

use std::hash::{DefaultHasher, Hash, Hasher};
use std::time::Instant;

use kinetrace_raytracer::{RenderSettings, SceneAccel, fixtures::reference_scene, render};

fn main() {
    let args: Vec<u32> = std::env::args().skip(1).map(|a| a.parse().expect("arguments are integers")).collect();
    let spp = args.first().copied().unwrap_or(32);
    let threads = args.get(1).copied().unwrap_or(1) as usize;
    let size = args.get(2).copied().unwrap_or(256);
    let (scene, camera) = reference_scene();
    let settings = RenderSettings { width: size, height: size, spp, max_depth: 4, seed: 1, frame: 0 };
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("thread pool");
    let accel = pool.install(|| SceneAccel::build(&scene)).expect("bvh");
    let start = Instant::now();
    let film = pool.install(|| render(&scene, &accel, &camera, &settings)).expect("render");
    let secs = start.elapsed().as_secs_f64();
    let mut h = DefaultHasher::new();
    for b in &film.beauty {
        b.map(f32::to_bits).hash(&mut h);
    }
    film.depth.iter().map(|d| d.to_bits()).for_each(|b| b.hash(&mut h));
    film.normal.iter().for_each(|n| n.map(f32::to_bits).hash(&mut h));
    film.albedo.iter().for_each(|a| a.map(f32::to_bits).hash(&mut h));
    film.mesh_id.hash(&mut h);
    println!(
        "{size}x{size} {spp} spp, {threads} thread(s): {:.1} ms, {:.2} ms/spp, {} rays, film hash {:016x}",
        secs * 1e3,
        secs * 1e3 / f64::from(spp),
        film.stats.total_rays,
        h.finish()
    );
}
