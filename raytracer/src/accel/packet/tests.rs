use glam::Vec3A;
use obvhs::triangle::Triangle;

use super::*;
use crate::accel::wide_bvh::{EMPTY_CHILD, LEAF_BIT};

/// An icosphere's triangles, each twice (so hits tie at bit-identical distances and the
/// smaller slot must win), and the wide tree over them.
fn doubled_sphere() -> WideBvh {
    let m = crate::fixtures::icosphere("s", glam::Vec3::ZERO, 1.0, 3, false);
    let once: Vec<Triangle> = m
        .indices
        .iter()
        .map(|i| {
            let [a, b, c] = i.map(|k| Vec3A::from(m.positions[k as usize]));
            Triangle { v0: a, v1: b, v2: c }
        })
        .collect();
    let tris: Vec<Triangle> = once.iter().chain(&once).copied().collect();
    let slots: Vec<u32> = (0..tris.len() as u32).collect();
    WideBvh::build(&tris, &slots).unwrap()
}

/// Every leaf of `bvh` with its box, in tree order.
fn all_leaves(bvh: &WideBvh) -> Vec<LeafRef<'_>> {
    let mut out = Vec::new();
    for node in &bvh.nodes {
        for (lane, &child) in node.children.iter().enumerate() {
            if child != EMPTY_CHILD && child & LEAF_BIT != 0 {
                let b = &node.bounds;
                let lo = Vec3A::new(b[0][lane], b[2][lane], b[4][lane]);
                let hi = Vec3A::new(b[1][lane], b[3][lane], b[5][lane]);
                out.push(LeafRef { lo, hi, bvh, leaf: child });
            }
        }
    }
    out
}

fn xorshift(state: &mut u32) -> f32 {
    *state ^= *state << 13;
    *state ^= *state >> 17;
    *state ^= *state << 5;
    (*state >> 8) as f32 / (1u32 << 24) as f32
}

/// Rays from a box around the sphere toward random points near it, some short, some
/// starting inside, some parallel to an axis (direction components of zero).
fn rays(n: usize) -> Vec<Ray> {
    let mut s = 12345u32;
    (0..n)
        .map(|i| {
            let mut r = || xorshift(&mut s) * 2.0 - 1.0;
            let o = Vec3A::new(r(), r(), r()) * if i % 5 == 0 { 0.5 } else { 3.0 };
            let mut d = (Vec3A::new(r(), r(), r()) * 0.8 - o).normalize();
            if i % 7 == 0 {
                d = Vec3A::new(d.x, 0.0, d.z).normalize();
            }
            let tmax = if i % 3 == 0 { 2.5 } else { f32::INFINITY };
            Ray::new(o, d, 0.0, tmax)
        })
        .collect()
}

fn bits(h: Option<TriangleHit>) -> Option<(u32, u32)> {
    h.map(|h| (h.t.to_bits(), h.slot))
}

#[test]
fn single_rays_over_all_leaves_match_the_traversal() {
    let bvh = doubled_sphere();
    let leaves = all_leaves(&bvh);
    let mut hits = 0;
    for ray in rays(3000) {
        let want = bvh.closest(&ray).map(|(t, slot)| (t.to_bits(), slot));
        assert_eq!(bits(closest_one(leaves.iter().copied(), &RayPre::new(&ray), ray.tmax)), want, "{ray:?}");
        hits += usize::from(want.is_some());
        // Every triangle is there twice: the first copy (the smaller slot) wins the tie.
        if let Some((_, slot)) = want {
            assert!((slot as usize) < bvh.pack_prims.iter().flatten().filter(|&&p| p != u32::MAX).count() / 2);
        }
    }
    assert!(hits > 1000, "{hits}");
}

/// Both kernels, every packet size, against the single-ray form lane by lane.
fn check_kernel(kernel: Simd) {
    let bvh = doubled_sphere();
    let leaves = all_leaves(&bvh);
    let rays = rays(2000);
    let mut start = 0;
    let mut size = 1;
    while start < rays.len() {
        let end = (start + size).min(rays.len());
        let chunk = &rays[start..end];
        let packet = RayPacket::new(chunk);
        let got = closest_packet(kernel, leaves.iter().copied(), &packet);
        for (k, ray) in chunk.iter().enumerate() {
            let want = closest_one(leaves.iter().copied(), &RayPre::new(ray), ray.tmax);
            assert_eq!(bits(got[k]), bits(want), "{kernel:?} lane {k} of {}: {ray:?}", chunk.len());
        }
        assert!(got[chunk.len()..].iter().all(Option::is_none), "inactive lanes hit");
        start = end;
        size = size % LANES + 1;
    }
}

#[test]
fn baseline_packets_match_single_rays() {
    check_kernel(Simd::Baseline);
}

#[test]
fn avx2_packets_match_single_rays() {
    // Runs the AVX2 kernel wherever the CPU has it (CI's x86-64 machines do); elsewhere the
    // request falls back to the baseline, which must give the same hits too.
    check_kernel(Simd::Avx2);
}

#[test]
fn a_packet_lane_is_the_single_ray_preparation() {
    let rays = rays(5);
    let p = RayPacket::new(&rays);
    assert_eq!(p.active, 0b11111);
    for (k, ray) in rays.iter().enumerate() {
        let r = RayPre::new(ray);
        for axis in 0..3 {
            assert_eq!(p.o[axis][k].to_bits(), r.o[axis].to_bits());
            assert_eq!(p.d[axis][k].to_bits(), r.d[axis].to_bits());
            assert_eq!(p.inv[axis][k].to_bits(), r.inv[axis].to_bits());
            assert_eq!(p.o_inv[axis][k].to_bits(), r.o_inv[axis].to_bits());
        }
        assert_eq!(p.tmax[k].to_bits(), ray.tmax.to_bits());
        let lane = p.lane(k);
        assert_eq!(format!("{lane:?}"), format!("{r:?}"));
    }
    assert_eq!(RayPacket::new(&[]).active, 0);
}
