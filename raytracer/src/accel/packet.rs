//! Eight rays at once: the intersect stage of the wavefront for camera rays.
//!
//! The renderer generates a pixel's camera rays eight samples at a time and traces them as one
//! [`RayPacket`] against the leaves its frustum gathered (`frustum`): one AVX2 instruction
//! tests all eight rays against one leaf box or one triangle, where the single-ray path tests
//! one ray against one box (scalar) or four triangles (SSE). Camera rays of one pixel are the
//! coherent case packets are made for (Wald et al. 2001, "Interactive Rendering with Coherent
//! Ray Tracing"; Embree's `rtcIntersect8`): they share the origin and the leaves, so the
//! lanes rarely diverge.
//!
//! Same hits, bit for bit: every lane runs exactly the arithmetic of the single-ray kernels
//! it replaces (`wide_traverse::box_entry` and `leaf_test`: the same operations in the same
//! order, multiplies and subtractions without FMA, the same comparisons with the same NaN
//! behaviour), visits the candidates in the same order with its own closest distance, and
//! keeps the smallest `(t, slot)`, so each lane's result equals
//! [`PixelLeaves::intersect`](super::frustum::PixelLeaves::intersect) of its ray;
//! `packet::tests` and `frustum::tests` check it ray by ray for both kernels.
//!
//! Kernels ([`Simd`]): AVX2, picked at run time (the crate is built for the x86-64
//! baseline), and for CPUs without it (x86-64-v2 and older, other architectures) the lanes
//! one by one with the single-ray SSE leaf test. `std::arch`, not the `wide` crate: see
//! `simd`.

// The workspace denies unsafe code; this module is an exception like `wide_traverse`: the
// AVX2 kernel is a `#[target_feature]` function called only after `is_x86_feature_detected!`.
#![allow(unsafe_code)]

use glam::Vec3A;
use obvhs::ray::Ray;

use crate::simd::Simd;

use super::{
    TriangleHit,
    wide_bvh::{WideBvh, leaf_packs},
    wide_traverse::{RayPre, box_entry, leaf_test},
};

/// Rays per packet (one AVX2 register of `f32`).
pub(crate) const LANES: usize = 8;

/// Up to [`LANES`] rays prepared for the box and triangle tests, structure of arrays: row
/// `[axis][lane]`. Each lane holds exactly what [`RayPre::new`] computes for its ray.
#[derive(Debug, Clone, Copy)]
#[repr(C, align(32))]
pub(crate) struct RayPacket {
    pub(super) o: [[f32; LANES]; 3],
    pub(super) d: [[f32; LANES]; 3],
    pub(super) inv: [[f32; LANES]; 3],
    pub(super) o_inv: [[f32; LANES]; 3],
    pub(super) tmin: [f32; LANES],
    /// Per lane, the distance to beat (the ray's `tmax`).
    pub(super) tmax: [f32; LANES],
    /// Bit `k` set: lane `k` holds a ray.
    pub(super) active: u32,
}

impl RayPacket {
    /// The packet of `rays` (at most [`LANES`]; unused lanes are inactive).
    pub(crate) fn new(rays: &[Ray]) -> Self {
        assert!(rays.len() <= LANES, "{} rays in a packet of {LANES}", rays.len());
        let mut p = RayPacket {
            o: [[0.0; LANES]; 3],
            d: [[0.0; LANES]; 3],
            inv: [[1.0; LANES]; 3],
            o_inv: [[0.0; LANES]; 3],
            tmin: [0.0; LANES],
            tmax: [f32::NEG_INFINITY; LANES],
            active: (1u32 << rays.len()) - 1,
        };
        for (k, ray) in rays.iter().enumerate() {
            let r = RayPre::new(ray);
            for axis in 0..3 {
                p.o[axis][k] = r.o[axis];
                p.d[axis][k] = r.d[axis];
                p.inv[axis][k] = r.inv[axis];
                p.o_inv[axis][k] = r.o_inv[axis];
            }
            p.tmin[k] = r.tmin;
            p.tmax[k] = ray.tmax;
        }
        p
    }

    /// Lane `k` in single-ray form: what [`RayPre::new`] made of its ray.
    pub(super) fn lane(&self, k: usize) -> RayPre {
        RayPre {
            o: std::array::from_fn(|axis| self.o[axis][k]),
            d: std::array::from_fn(|axis| self.d[axis][k]),
            inv: std::array::from_fn(|axis| self.inv[axis][k]),
            o_inv: std::array::from_fn(|axis| self.o_inv[axis][k]),
            tmin: self.tmin[k],
        }
    }
}

/// A leaf to test: its box and where its packs are.
#[derive(Debug, Clone, Copy)]
pub(super) struct LeafRef<'a> {
    pub(super) lo: Vec3A,
    pub(super) hi: Vec3A,
    pub(super) bvh: &'a WideBvh,
    /// The leaf's child reference in `bvh` (see `wide_bvh::leaf_packs`).
    pub(super) leaf: u32,
}

/// Closest hit of one ray among `leaves`, tested in order, each leaf's box first: the
/// smallest `(t, slot)` with `t` in `[tmin, tmax]`. The single-ray form that every lane of
/// [`closest_packet`] reproduces.
pub(super) fn closest_one<'a>(leaves: impl Iterator<Item = LeafRef<'a>>, r: &RayPre, tmax: f32) -> Option<TriangleHit> {
    let (mut best_t, mut best_prim) = (tmax, u32::MAX);
    for c in leaves {
        if box_entry(c.lo, c.hi, r, best_t).is_none() {
            continue;
        }
        let (first, count) = leaf_packs(c.leaf);
        for (pack, prims) in c.bvh.packs[first..first + count].iter().zip(&c.bvh.pack_prims[first..]) {
            if let Some((t, lane)) = leaf_test(pack, prims, r, best_t) {
                // `t <= best_t`; on a tie the smaller slot wins.
                let prim = prims[lane];
                if t < best_t || prim < best_prim {
                    best_t = t;
                    best_prim = prim;
                }
            }
        }
    }
    (best_prim != u32::MAX).then_some(TriangleHit { t: best_t, slot: best_prim })
}

/// Closest hit of every active lane of `packet` among `leaves` (the same leaves for all
/// lanes, in order): lane `k` of the result is [`closest_one`] of lane `k`'s ray and `tmax`.
pub(super) fn closest_packet<'a, I>(kernel: Simd, leaves: I, packet: &RayPacket) -> [Option<TriangleHit>; LANES]
where
    I: Iterator<Item = LeafRef<'a>> + Clone,
{
    match kernel {
        #[cfg(target_arch = "x86_64")]
        Simd::Avx2 if Simd::Avx2.available() => {
            // SAFETY: the CPU supports AVX2 (checked just above).
            unsafe { closest_avx2(leaves, packet) }
        }
        _ => std::array::from_fn(|k| {
            (packet.active & (1 << k) != 0)
                .then(|| closest_one(leaves.clone(), &packet.lane(k), packet.tmax[k]))
                .flatten()
        }),
    }
}

/// [`closest_packet`] with AVX2: one lane per ray. Each step mirrors the single-ray kernels
/// (see the module documentation); the comments name the line of `box_entry` or
/// `leaf_sse` a step reproduces.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn closest_avx2<'a>(leaves: impl Iterator<Item = LeafRef<'a>>, p: &RayPacket) -> [Option<TriangleHit>; LANES] {
    use std::arch::x86_64::*;

    use super::wide_traverse::ROBUST_EXIT;

    // SAFETY (whole body): AVX2 is enabled for this function; every load reads 8 contiguous
    // f32 of a `[f32; LANES]` row of the 32-byte aligned `RayPacket` (unaligned loads are
    // used anyway), and the pack rows are read by index, not by pointer.
    unsafe {
        // Macros, not closures: a closure would not inherit this function's target features.
        macro_rules! ld {
            ($a:expr) => {
                _mm256_loadu_ps($a.as_ptr())
            };
        }
        macro_rules! dot {
            ($ax:expr, $ay:expr, $az:expr, $b:expr, $j:expr) => {
                _mm256_add_ps(
                    _mm256_add_ps(
                        _mm256_mul_ps($ax, _mm256_set1_ps($b[0][$j])),
                        _mm256_mul_ps($ay, _mm256_set1_ps($b[1][$j])),
                    ),
                    _mm256_mul_ps($az, _mm256_set1_ps($b[2][$j])),
                )
            };
        }
        let o = [ld!(p.o[0]), ld!(p.o[1]), ld!(p.o[2])];
        let d = [ld!(p.d[0]), ld!(p.d[1]), ld!(p.d[2])];
        let inv = [ld!(p.inv[0]), ld!(p.inv[1]), ld!(p.inv[2])];
        let o_inv = [ld!(p.o_inv[0]), ld!(p.o_inv[1]), ld!(p.o_inv[2])];
        let tmin = ld!(p.tmin);
        let active = p.active as i32;
        let mut best_t = ld!(p.tmax);
        // Slots compared as unsigned through the sign flip that makes signed compares order
        // them so (`u32::MAX`, no hit yet, stays the largest).
        let flip = _mm256_set1_epi32(i32::MIN);
        let mut best_prim = _mm256_set1_epi32(-1);
        let lane_bits = _mm256_setr_epi32(1, 2, 4, 8, 16, 32, 64, 128);
        for c in leaves {
            // box_entry: per axis `near = bounds[near] * inv - o_inv` (the lower bound for a
            // positive direction, picked by the sign of `inv`), `tn = max`, `tf = min`.
            let (lo, hi) = (c.lo.to_array(), c.hi.to_array());
            let mut tn = tmin;
            let mut tf = _mm256_set1_ps(f32::INFINITY);
            for axis in 0..3 {
                let (l, h) = (_mm256_set1_ps(lo[axis]), _mm256_set1_ps(hi[axis]));
                let near = _mm256_sub_ps(_mm256_mul_ps(_mm256_blendv_ps(l, h, inv[axis]), inv[axis]), o_inv[axis]);
                let far = _mm256_sub_ps(_mm256_mul_ps(_mm256_blendv_ps(h, l, inv[axis]), inv[axis]), o_inv[axis]);
                // `if near > tn { near } else { tn }` and `if far < tf { far } else { tf }`.
                tn = _mm256_max_ps(near, tn);
                tf = _mm256_min_ps(far, tf);
            }
            // `(tf * ROBUST_EXIT).min(best_t)`: the minimum is `best_t` when the product is NaN.
            let tf = _mm256_min_ps(_mm256_mul_ps(tf, _mm256_set1_ps(ROBUST_EXIT)), best_t);
            let lanes = _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OQ>(tn, tf)) & active;
            if lanes == 0 {
                continue;
            }
            let lane_mask = _mm256_castsi256_ps(_mm256_cmpgt_epi32(
                _mm256_and_si256(_mm256_set1_epi32(lanes), lane_bits),
                _mm256_setzero_si256(),
            ));
            let (first, count) = leaf_packs(c.leaf);
            for (pack, prims) in c.bvh.packs[first..first + count].iter().zip(&c.bvh.pack_prims[first..]) {
                // leaf_sse tests the pack's 4 triangles against `best_t` as it was before the
                // pack and keeps the smallest `(t, slot)`; folding them in one by one keeps
                // the same smallest pair.
                let tmax = best_t;
                for (j, &prim) in prims.iter().enumerate() {
                    let cx = _mm256_sub_ps(_mm256_set1_ps(pack.v0[0][j]), o[0]);
                    let cy = _mm256_sub_ps(_mm256_set1_ps(pack.v0[1][j]), o[1]);
                    let cz = _mm256_sub_ps(_mm256_set1_ps(pack.v0[2][j]), o[2]);
                    let rx = _mm256_sub_ps(_mm256_mul_ps(d[1], cz), _mm256_mul_ps(d[2], cy));
                    let ry = _mm256_sub_ps(_mm256_mul_ps(d[2], cx), _mm256_mul_ps(d[0], cz));
                    let rz = _mm256_sub_ps(_mm256_mul_ps(d[0], cy), _mm256_mul_ps(d[1], cx));
                    let det = dot!(d[0], d[1], d[2], pack.ng, j);
                    let inv_det = _mm256_div_ps(_mm256_set1_ps(1.0), det);
                    let u = _mm256_mul_ps(dot!(rx, ry, rz, pack.e2, j), inv_det);
                    let v = _mm256_mul_ps(dot!(rx, ry, rz, pack.e1, j), inv_det);
                    let w = _mm256_sub_ps(_mm256_sub_ps(_mm256_set1_ps(1.0), u), v);
                    let t = _mm256_mul_ps(dot!(cx, cy, cz, pack.ng, j), inv_det);
                    // `_mm_cmpge_ps` / `_mm_cmple_ps` are ordered, `_mm_cmpneq_ps` unordered.
                    let ok = _mm256_and_ps(
                        _mm256_and_ps(_mm256_cmp_ps::<_CMP_GE_OQ>(t, tmin), _mm256_cmp_ps::<_CMP_LE_OQ>(t, tmax)),
                        _mm256_cmp_ps::<_CMP_NEQ_UQ>(inv_det, _mm256_setzero_ps()),
                    );
                    // ... and the sign bits of u, v and w all clear.
                    let signs = _mm256_srai_epi32::<31>(_mm256_castps_si256(_mm256_or_ps(_mm256_or_ps(u, v), w)));
                    let ok = _mm256_and_ps(_mm256_andnot_ps(_mm256_castsi256_ps(signs), ok), lane_mask);
                    if _mm256_movemask_ps(ok) == 0 {
                        continue;
                    }
                    // Keep `(t, prim)` where it is smaller than `(best_t, best_prim)`.
                    let prim_v = _mm256_set1_epi32(prim as i32);
                    let prim_lt = _mm256_castsi256_ps(_mm256_cmpgt_epi32(
                        _mm256_xor_si256(best_prim, flip),
                        _mm256_xor_si256(prim_v, flip),
                    ));
                    let smaller = _mm256_or_ps(
                        _mm256_cmp_ps::<_CMP_LT_OQ>(t, best_t),
                        _mm256_and_ps(_mm256_cmp_ps::<_CMP_EQ_OQ>(t, best_t), prim_lt),
                    );
                    let take = _mm256_and_ps(ok, smaller);
                    best_t = _mm256_blendv_ps(best_t, t, take);
                    best_prim = _mm256_castps_si256(_mm256_blendv_ps(
                        _mm256_castsi256_ps(best_prim),
                        _mm256_castsi256_ps(prim_v),
                        take,
                    ));
                }
            }
        }
        let mut ts = [0f32; LANES];
        let mut slots = [0u32; LANES];
        _mm256_storeu_ps(ts.as_mut_ptr(), best_t);
        _mm256_storeu_si256(slots.as_mut_ptr().cast(), best_prim);
        std::array::from_fn(|k| (slots[k] != u32::MAX).then_some(TriangleHit { t: ts[k], slot: slots[k] }))
    }
}

#[cfg(test)]
mod tests;
