//! Compares the wide BVH batch tracer with obvhs' CWBVH single-ray traversal on the same
//! incoherent rays against an icosphere, alternating runs so machine noise hits both alike.
//! `cargo run --release -p kinetrace-raytracer --example trace_compare`

use std::time::{Duration, Instant};

use kinetrace_raytracer::{Environment, Material, Scene, SceneAccel, TriangleMesh, glam::Vec3};
use obvhs::{
    BvhBuildParams,
    cwbvh::builder::build_cwbvh_from_tris,
    ray::{Ray, RayHit},
    rt_triangle::RtTriangle,
    triangle::Triangle,
};

/// The unit icosphere with `subdiv` subdivisions, as positions and triangles.
fn icosphere(subdiv: u32) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let mesh = kinetrace_raytracer::fixtures::icosphere("sphere", Vec3::ZERO, 1.0, subdiv, false);
    (mesh.positions, mesh.indices)
}

/// CPU time of all threads of this process, from /proc/self/task/*/schedstat (ns).
fn cpu_seconds() -> f64 {
    let mut ns = 0u64;
    for t in std::fs::read_dir("/proc/self/task").unwrap() {
        let s = std::fs::read_to_string(t.unwrap().path().join("schedstat")).unwrap_or_default();
        ns += s.split_whitespace().next().and_then(|v| v.parse().ok()).unwrap_or(0);
    }
    ns as f64 * 1e-9
}

fn main() {
    let (pos, idx) = icosphere(6);
    let mut s = 0x9E3779B9u32;
    let mut rnd = || {
        s ^= s << 13;
        s ^= s >> 17;
        s ^= s << 5;
        s as f32 / u32::MAX as f32
    };
    let unit = |r: &mut dyn FnMut() -> f32| loop {
        let p = Vec3::new(r() * 2.0 - 1.0, r() * 2.0 - 1.0, r() * 2.0 - 1.0);
        if p.length_squared() <= 1.0 && p.length_squared() > 1e-6 {
            return p;
        }
    };
    let n = 1 << 20;
    let rays: Vec<[f32; 6]> = (0..n)
        .map(|_| {
            let o = unit(&mut rnd).normalize() * 3.0;
            let p = unit(&mut rnd) * 0.9;
            let d = (p - o).normalize();
            [o.x, o.y, o.z, d.x, d.y, d.z]
        })
        .collect();
    let mut rays = rays;
    if let Ok(bits) = std::env::var("SORT_BITS") {
        let bits: u32 = bits.parse().unwrap();
        let q =
            |v: f32, lo: f32, hi: f32| (((v - lo) / (hi - lo)).clamp(0.0, 0.999_999) * (1u32 << bits) as f32) as u64;
        let key = |r: &[f32; 6]| {
            let c = [
                q(r[0], -3.0, 3.0),
                q(r[1], -3.0, 3.0),
                q(r[2], -3.0, 3.0),
                q(r[3], -1.0, 1.0),
                q(r[4], -1.0, 1.0),
                q(r[5], -1.0, 1.0),
            ];
            let mut k = 0u64;
            for b in (0..bits).rev() {
                for v in c {
                    k = (k << 1) | ((v >> b) & 1);
                }
            }
            k
        };
        rays.sort_by_key(key);
        println!("sorted by {bits} bits/dim");
    }
    let scene = Scene {
        meshes: vec![TriangleMesh {
            name: "s".into(),
            positions: pos.clone(),
            normals: None,
            indices: idx.clone(),
            material: 0,
            face_channels: Vec::new(),
            ..Default::default()
        }],
        materials: vec![Material::Diffuse { albedo: Vec3::ONE }],
        lights: vec![],
        ground: None,
        environment: Environment::Constant(Vec3::ZERO),
        ..Default::default()
    };
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    pool.install(|| {
        let t0 = Instant::now();
        let accel = SceneAccel::build(&scene).unwrap();
        println!("wide build {:.1} ms", t0.elapsed().as_secs_f64() * 1e3);
        let tris: Vec<Triangle> = idx
            .iter()
            .map(|i| Triangle { v0: pos[i[0] as usize].into(), v1: pos[i[1] as usize].into(), v2: pos[i[2] as usize].into() })
            .collect();
        let preset = std::env::args().nth(1).unwrap_or("fastest".into());
        let params = if preset == "medium" { BvhBuildParams::medium_build() } else { BvhBuildParams::fastest_build() };
        let cw = build_cwbvh_from_tris(&tris, params, &mut Duration::default());
        let rt: Vec<RtTriangle> = cw.primitive_indices.iter().map(|&i| RtTriangle::from(&tris[i as usize])).collect();
        for round in 0..3 {
            let t0 = cpu_seconds();
            let ts = accel.closest_hits(&rays);
            let a = cpu_seconds() - t0;
            let t0 = cpu_seconds();
            let mut sum_b = 0.0f64;
            for r in &rays {
                let ray = Ray::new_inf(Vec3::new(r[0], r[1], r[2]).into(), Vec3::new(r[3], r[4], r[5]).into());
                let mut hit = RayHit::none();
                if cw.ray_traverse(ray, &mut hit, |r, id| rt[id].intersect(r)) {
                    sum_b += f64::from(hit.t);
                }
            }
            let b = cpu_seconds() - t0;
            let sum_a: f64 = ts.iter().filter(|t| t.is_finite()).map(|&t| f64::from(t)).sum();
            println!(
                "round {round}: wide {:.2} Mrays/cpu-s, cwbvh({preset}) {:.2} Mrays/cpu-s, ratio {:.2}; sums {sum_a:.1} {sum_b:.1}",
                n as f64 / a / 1e6,
                n as f64 / b / 1e6,
                b / a
            );
        }
    });
}
