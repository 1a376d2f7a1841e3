//! Refit against rebuild on a deforming mesh, the measurements behind the policy in
//! `raytracer/src/bvh_update.rs`.
//!
//! Mesh: an "arm", icosphere(6) (81,920 triangles) stretched to 4 x 1 x 1, deformed like a
//! skinned elbow: vertices beyond the middle rotate about the z axis by `bend` degrees, with
//! a linear blend over the middle fifth (as linear blend skinning with two bones does), plus
//! a twist about the long axis of `bend / 90` radians per unit length. Each amount is measured
//! twice: refitted from the tree built on the rest pose (what a run of refits ends at) and
//! rebuilt. Rays: 2^16 incoherent rays from a sphere around the deformed mesh's box toward
//! uniform points inside that box, one thread, single-ray traversal in random order (path
//! tracing's secondary and shadow rays are incoherent; camera rays are coherent and slow
//! down less, so this bounds the render's slowdown from above).
//!
//! Prints per amount the SAH ratio of the refitted tree over the rest-pose tree (the policy's
//! input) and that of the rebuilt tree over the rest-pose tree (how much of the change is the
//! geometry's own).
//!
//! The `SUMMARY` lines use thread CPU time, best of 9 alternating runs (criterion's wall
//! times swing by 2x on a shared machine). Measured 2026-12-12, 2-core VM under load
//! (ratio = refit SAH over rest-tree SAH; slowdown = refit trace over rebuild trace - 1):
//!
//! | bend | SAH ratio | rebuilt / rest SAH | trace refit ms | trace rebuild ms | slowdown |
//! |---|---|---|---|---|---|
//! | 0 | 1.000 | 1.000 | 27.5 | 28.6 | -3.7 % (noise: same tree) |
//! | 5 | 1.029 | 1.002 | 25.9 | 25.7 | +0.5 % |
//! | 10 | 1.062 | 0.987 | 26.4 | 25.2 | +5.0 % |
//! | 20 | 1.114 | 0.962 | 25.8 | 24.4 | +5.8 % |
//! | 30 | 1.145 | 0.920 | 26.0 | 23.6 | +10.5 % |
//! | 45 | 1.172 | 0.877 | 25.3 | 21.6 | +17.3 % |
//! | 60 | 1.194 | 0.861 | 27.3 | 23.2 | +17.7 % |
//! | 90 | 1.359 | 0.893 | 27.6 | 21.6 | +27.7 % |
//! | 120 | 1.813 | 1.096 | 34.2 | 26.2 | +30.7 % |
//!
//! Update, whole `SceneAccel::update` (CPU ms): refit 5.4-6.5, rebuild 37.7-45.3; the trees
//! alone (wall, min of 9): refit 2.0-2.3, rebuild 36-40.
//!
//! `cargo bench -p kinetrace-raytracer --bench bvh_update -- --warm-up-time 1 --measurement-time 3`

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use kinetrace_raytracer::{
    Environment, Material, Scene, SceneAccel, TriangleMesh, UpdateHint, UpdateMode, fixtures::icosphere, glam::Vec3,
};

/// Bend amounts in degrees.
const BENDS: [f32; 9] = [0.0, 5.0, 10.0, 20.0, 30.0, 45.0, 60.0, 90.0, 120.0];

fn rest_mesh() -> TriangleMesh {
    let mut m = icosphere("arm", Vec3::ZERO, 1.0, 6, false);
    for p in &mut m.positions {
        p.x *= 2.0;
        p.y *= 0.5;
        p.z *= 0.5;
    }
    m
}

/// The elbow bend plus twist described in the module docs.
fn deform(rest: &[Vec3], bend_deg: f32) -> Vec<Vec3> {
    let bend = bend_deg.to_radians();
    let twist_per_unit = bend_deg / 90.0;
    rest.iter()
        .map(|&p| {
            // Blend weight of the "forearm" bone: 0 left of -0.2, 1 right of 0.2.
            let w = ((p.x + 0.2) / 0.4).clamp(0.0, 1.0);
            let t = twist_per_unit * p.x.max(0.0);
            let twisted = Vec3::new(p.x, p.y * t.cos() - p.z * t.sin(), p.y * t.sin() + p.z * t.cos());
            let a = bend * w;
            Vec3::new(twisted.x * a.cos() - twisted.y * a.sin(), twisted.x * a.sin() + twisted.y * a.cos(), twisted.z)
        })
        .collect()
}

fn scene(mesh: TriangleMesh) -> Scene {
    Scene {
        meshes: vec![mesh],
        materials: vec![Material::Diffuse { albedo: Vec3::ONE }],
        lights: Vec::new(),
        ground: None,
        environment: Environment::Constant(Vec3::ZERO),
        ..Default::default()
    }
}

/// Incoherent rays toward the box of `positions`: `(origin, direction)`.
fn rays(positions: &[Vec3], n: usize) -> Vec<(Vec3, Vec3)> {
    let (lo, hi) = positions.iter().fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(l, h), &p| (l.min(p), h.max(p)));
    let (c, r) = ((lo + hi) * 0.5, (hi - lo).length());
    let mut s = 0x9E37_79B9u32;
    let mut rnd = move || {
        s ^= s << 13;
        s ^= s >> 17;
        s ^= s << 5;
        s as f32 / u32::MAX as f32
    };
    (0..n)
        .map(|_| {
            let dir = loop {
                let v = Vec3::new(rnd() * 2.0 - 1.0, rnd() * 2.0 - 1.0, rnd() * 2.0 - 1.0);
                if v.length_squared() <= 1.0 && v.length_squared() > 1e-6 {
                    break v.normalize();
                }
            };
            let o = c + dir * r;
            let target = lo + (hi - lo) * Vec3::new(rnd(), rnd(), rnd());
            (o, (target - o).normalize())
        })
        .collect()
}

fn trace(accel: &SceneAccel, rays: &[(Vec3, Vec3)]) -> f32 {
    rays.iter().filter_map(|&(o, d)| accel.closest_hit_distance(o, d, f32::INFINITY)).sum()
}

/// CPU time of the calling thread in ms (`CLOCK_THREAD_CPUTIME_ID`): unlike wall time it
/// does not count the time other processes held the core.
// The one unsafe call of the bench: std has no per-thread CPU clock, and libc's
// `clock_gettime` is the plain way to read it.
#[allow(unsafe_code)]
fn thread_cpu_ms() -> f64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: `ts` is a valid, writable timespec.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    assert_eq!(rc, 0, "clock_gettime(CLOCK_THREAD_CPUTIME_ID) failed");
    ts.tv_sec as f64 * 1e3 + ts.tv_nsec as f64 * 1e-6
}

/// Best of `n` alternating runs of `a` and `b`, thread CPU ms: the minimum is the run least
/// disturbed by the other processes' use of the caches, and alternating exposes both alike.
fn best_of(n: usize, mut a: impl FnMut(), mut b: impl FnMut()) -> (f64, f64) {
    let time = |f: &mut dyn FnMut()| {
        let t = thread_cpu_ms();
        f();
        thread_cpu_ms() - t
    };
    (0..n).fold((f64::INFINITY, f64::INFINITY), |(ba, bb), _| (ba.min(time(&mut a)), bb.min(time(&mut b))))
}

fn bench(c: &mut Criterion) {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let rest = rest_mesh();
    let rest_scene = scene(rest.clone());
    let mut rest_accel = SceneAccel::default();
    let rest_sah = pool.install(|| rest_accel.update(&rest_scene, &UpdateHint::default()).unwrap()).sah_cost.unwrap();
    let refit = UpdateHint { mode: UpdateMode::AlwaysRefit, ..Default::default() };
    let rebuild = UpdateHint { mode: UpdateMode::AlwaysRebuild, ..Default::default() };

    let mut g = c.benchmark_group("bvh_update");
    g.sample_size(10);
    let bent = scene(TriangleMesh { positions: deform(&rest.positions, 30.0), ..rest.clone() });
    // Alternate between two poses so every iteration really moves the vertices.
    let poses = [&rest_scene, &bent];
    for (name, hint) in [("refit_81920_tris", refit), ("rebuild_81920_tris", rebuild)] {
        let mut accel = rest_accel.clone();
        let mut k = 0;
        g.bench_function(name, |b| {
            b.iter(|| {
                k ^= 1;
                pool.install(|| accel.update(poses[k], &hint).unwrap())
            })
        });
    }
    g.finish();

    let mut g = c.benchmark_group("trace_after_update");
    g.sample_size(10);
    for bend in BENDS {
        let deformed = scene(TriangleMesh { positions: deform(&rest.positions, bend), ..rest.clone() });
        let rays = rays(&deformed.meshes[0].positions, 1 << 16);
        let mut refitted = rest_accel.clone();
        let up_refit = pool.install(|| refitted.update(&deformed, &refit).unwrap());
        let mut rebuilt = rest_accel.clone();
        let up_rebuild = pool.install(|| rebuilt.update(&deformed, &rebuild).unwrap());
        let (t_refit, t_rebuild) = pool.install(|| {
            best_of(
                9,
                || _ = std::hint::black_box(trace(&refitted, &rays)),
                || _ = std::hint::black_box(trace(&rebuilt, &rays)),
            )
        });
        // Update costs: repeated updates to the same pose redo all the work.
        let (mut tree_refit, mut tree_rebuild) = (f64::INFINITY, f64::INFINITY);
        let (mut a, mut b) = (refitted.clone(), rebuilt.clone());
        let (u_refit, u_rebuild) = pool.install(|| {
            best_of(
                9,
                || tree_refit = tree_refit.min(a.update(&deformed, &refit).unwrap().refit_ms),
                || tree_rebuild = tree_rebuild.min(b.update(&deformed, &rebuild).unwrap().rebuild_ms),
            )
        });
        eprintln!(
            "SUMMARY bend {bend:>5} deg: refit SAH ratio {:.4} (rebuilt/rest SAH {:.4}); trace CPU ms best of 9: \
             refit {t_refit:.2}, rebuild {t_rebuild:.2}, slowdown {:+.2} %; update CPU ms: refit {u_refit:.2}, \
             rebuild {u_rebuild:.2} (tree only, wall min: {tree_refit:.2} / {tree_rebuild:.2})",
            up_refit.sah_ratio.unwrap(),
            up_rebuild.sah_cost.unwrap() / rest_sah,
            (t_refit / t_rebuild - 1.0) * 100.0,
        );
        assert_eq!(trace(&refitted, &rays), trace(&rebuilt, &rays), "refit and rebuild must hit the same");
        g.throughput(Throughput::Elements(rays.len() as u64));
        g.bench_function(format!("refit_bend{bend}"), |b| b.iter(|| pool.install(|| trace(&refitted, &rays))));
        g.bench_function(format!("rebuild_bend{bend}"), |b| b.iter(|| pool.install(|| trace(&rebuilt, &rays))));
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
