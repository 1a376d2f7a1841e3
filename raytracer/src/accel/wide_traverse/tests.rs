use glam::Vec3A;
use obvhs::{rt_triangle::RtTriangle, triangle::Triangle};

use super::*;

/// A crumpled sheet of triangles plus some slivers, and pseudo-random rays through it.
fn scene() -> (Vec<Triangle>, Vec<Ray>) {
    let mut tris = Vec::new();
    let n = 24;
    for i in 0..n {
        for j in 0..n {
            let (x, z) = (i as f32 / n as f32, j as f32 / n as f32);
            let h = |x: f32, z: f32| 0.2 * (7.0 * x).sin() * (5.0 * z).cos();
            let v = |dx: f32, dz: f32| Vec3A::new(x + dx, h(x + dx, z + dz), z + dz);
            let s = 1.0 / n as f32;
            tris.push(Triangle { v0: v(0.0, 0.0), v1: v(s, 0.0), v2: v(s, s) });
            tris.push(Triangle { v0: v(0.0, 0.0), v1: v(s, s), v2: v(0.0, s) });
        }
    }
    let mut state = 12345u32;
    let mut rnd = || {
        state ^= state << 13;
        state ^= state >> 17;
        state ^= state << 5;
        state as f32 / u32::MAX as f32
    };
    let mut rays = Vec::new();
    for k in 0..3000 {
        let o = Vec3A::new(rnd() * 1.4 - 0.2, 1.0 + rnd(), rnd() * 1.4 - 0.2);
        let target = Vec3A::new(rnd(), rnd() * 0.4 - 0.2, rnd());
        let mut d = (target - o).normalize();
        if k % 10 == 0 {
            d = Vec3A::new(0.0, -1.0, 0.0); // axis-aligned: zero direction components
        }
        let tmax = if k % 3 == 0 { 1.2 } else { f32::INFINITY };
        rays.push(Ray::new(o, d, 0.0, tmax));
    }
    (tris, rays)
}

fn slots(n: usize) -> Vec<u32> {
    (0..n as u32).collect()
}

fn brute(tris: &[RtTriangle], ray: &Ray) -> Option<(f32, u32)> {
    let mut best: Option<(f32, u32)> = None;
    for (i, t) in tris.iter().enumerate() {
        let d = t.intersect(ray);
        if d.is_finite() && best.is_none_or(|(b, _)| d < b) {
            best = Some((d, i as u32));
        }
    }
    best
}

#[test]
fn closest_and_occluded_match_brute_force() {
    let (tris, rays) = scene();
    let rt: Vec<RtTriangle> = tris.iter().map(RtTriangle::from).collect();
    let bvh = WideBvh::build(&tris, &slots(tris.len())).unwrap();
    let mut hits = 0;
    for ray in &rays {
        let want = brute(&rt, ray);
        let got = bvh.closest(ray);
        let portable = bvh.with_stack(|s| traverse::<false, false>(&bvh, &RayPre::new(ray), (ray.tmax, u32::MAX), s));
        assert_eq!(got, portable, "{ray:?}");
        match (want, got) {
            (None, None) => {}
            (Some((wt, wi)), Some((gt, gi))) => {
                hits += 1;
                // Same distance up to the rounding of a differently ordered dot product;
                // a different index only on a shared edge (same t).
                assert!((wt - gt).abs() <= 1e-5 * wt.max(1.0), "{wt} {gt}");
                if wi != gi {
                    assert!((wt - gt).abs() < 1e-5);
                }
            }
            _ => panic!("brute {want:?} vs bvh {got:?} for {ray:?}"),
        }
        assert_eq!(bvh.occluded(ray), want.is_some());
    }
    assert!(hits > 1000, "{hits}");
}

#[test]
fn sse_and_scalar_leaf_tests_agree() {
    let (tris, rays) = scene();
    let bvh = WideBvh::build(&tris, &slots(tris.len())).unwrap();
    for ray in rays.iter().take(300) {
        let r = RayPre::new(ray);
        for (p, prims) in bvh.packs.iter().zip(&bvh.pack_prims) {
            assert_eq!(leaf_test(p, prims, &r, ray.tmax), leaf_scalar(p, prims, &r, ray.tmax));
        }
    }
}
