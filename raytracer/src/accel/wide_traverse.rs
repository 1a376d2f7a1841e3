//! Single-ray closest-hit and occlusion traversal of a [`WideBvh`].
//!
//! Two node kernels share one traversal loop: AVX2+FMA (8 child boxes per instruction,
//! chosen at run time with `is_x86_feature_detected!`, so the crate needs no `-C target-cpu`)
//! and a portable one. Leaves use a 4-lane SSE Möller-Trumbore test (SSE2 is part of the
//! x86_64 baseline) or its scalar twin elsewhere.
//!
//! Box test (Williams et al. 2005 "An Efficient and Robust Ray-Box Intersection Algorithm"):
//! per axis the entry distance is `(near - o) / d`, computed as `near * (1/d) - o * (1/d)`
//! with one FMA, where `near` is the lower bound for a positive direction and the upper one
//! otherwise, picked once per ray. Direction components are clamped away from zero (|d| >=
//! 1e-18) so `1/d` and `o/d` stay finite. The exit distance is scaled by `1 + 2 gamma(3)`
//! (Ize 2013, "Robust BVH Ray Traversal"; pbrt-v4 §6.1.2), which covers the rounding of the
//! slab computation, so a box is never missed by round-off and the node kernel cannot change
//! which triangle is hit: the closest hit is decided by the triangle test alone, which is the
//! same arithmetic in both kernels (no FMA), so renders do not depend on the CPU's features
//! except through ties at bit-identical distances.
//!
//! Closest hit = the smallest `(t, slot)` pair, compared lexicographically: among triangles at
//! bit-identical distances the smaller slot wins, whichever is met first. A triangle's `t`
//! depends only on its pack data and the ray, not on where it sits in the tree, so a refitted
//! tree, a rebuilt one and a scene split into several trees ([`WideBvh::closest_within`]
//! chains them) return the same hit.
//!
//! Children are visited nearest-first: with one hit child we descend directly, with more the
//! hit children are sorted by entry distance, the nearest is visited next and the others are
//! pushed farthest-first with their entry distance, so a popped entry beyond the closest hit
//! found so far is skipped (the usual ordered traversal of Embree's BVH8 kernels). Pushed
//! entries are prefetched (see `prefetch`).

// The workspace denies unsafe code; this module is the exception: the AVX2 kernels are
// `#[target_feature]` functions called only after `is_x86_feature_detected!`, and the
// traversal stack is a `MaybeUninit` array read only below its top.
#![allow(unsafe_code)]

use std::mem::MaybeUninit;

use obvhs::ray::Ray;

use super::wide_bvh::{LEAF_BIT, Node8, PACK, TriPack, WIDTH, WideBvh, leaf_packs};

/// `1 + 2 gamma(3)` with `gamma(n) = n eps / (1 - n eps)`, eps = 2^-24 (pbrt-v4 §6.8.1).
pub(super) const ROBUST_EXIT: f32 = 1.0 + 2.0 * (3.0 * f32::EPSILON * 0.5) / (1.0 - 3.0 * f32::EPSILON * 0.5);

/// A ray prepared for the box tests.
#[derive(Debug, Clone, Copy)]
#[repr(C, align(16))]
pub(super) struct RayPre {
    pub(super) o: [f32; 3],
    pub(super) d: [f32; 3],
    pub(super) inv: [f32; 3],
    pub(super) o_inv: [f32; 3],
    pub(super) tmin: f32,
}

impl RayPre {
    #[inline(always)]
    pub(super) fn new(ray: &Ray) -> Self {
        let o = ray.origin.to_array();
        let d = ray.direction.to_array();
        let inv = d.map(|c| {
            let c = if c.abs() < 1e-18 { 1e-18f32.copysign(c) } else { c };
            1.0 / c
        });
        let o_inv = [o[0] * inv[0], o[1] * inv[1], o[2] * inv[2]];
        Self { o, d, inv, o_inv, tmin: ray.tmin }
    }

    /// Row of `Node8::bounds` holding the entry plane along `axis` (`2 axis` or `2 axis + 1`).
    /// Derived from the sign of `inv` where it is used rather than stored: stored, the struct
    /// was assembled on the stack from narrow stores and reloaded as one vector, a
    /// store-forwarding stall that `perf` put at 6-9 % of closest-hit traversal. Measured
    /// (`tests/peers/embree` rays, one thread, 7 pairs): +2.5-5 % incoherent, +4.5 % camera.
    #[inline(always)]
    fn near(&self, axis: usize) -> usize {
        2 * axis + usize::from(self.inv[axis] < 0.0)
    }

    #[inline(always)]
    fn far(&self, axis: usize) -> usize {
        self.near(axis) ^ 1
    }
}

/// The node kernel this CPU runs: `avx2+fma` or `scalar` (part of [`crate::render_platform`]).
pub(crate) fn kernel_name() -> &'static str {
    if have_avx2() { "avx2+fma" } else { "scalar" }
}

/// Whether the AVX2 node kernel can run here.
#[inline(always)]
fn have_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

impl WideBvh {
    /// Closest hit of `ray` in `[tmin, tmax]`: `(t, slot)`.
    #[cfg(test)]
    pub(crate) fn closest(&self, ray: &Ray) -> Option<(f32, u32)> {
        self.closest_within(ray, None)
    }

    /// The smaller of `best` (a hit found elsewhere, e.g. in another tree, with `t <=
    /// ray.tmax`) and the closest hit of `ray` in this tree, by `(t, slot)`.
    pub(crate) fn closest_within(&self, ray: &Ray, best: Option<(f32, u32)>) -> Option<(f32, u32)> {
        let best = best.unwrap_or((ray.tmax, u32::MAX));
        #[cfg(target_arch = "x86_64")]
        if have_avx2() {
            // SAFETY: the CPU supports AVX2 and FMA (checked just above).
            return unsafe { closest_avx2(self, ray, best) };
        }
        self.with_stack(|stack| traverse::<false, false>(self, &RayPre::new(ray), best, stack))
    }

    /// True when some triangle intersects `ray` in `[tmin, tmax]`.
    pub(crate) fn occluded(&self, ray: &Ray) -> bool {
        #[cfg(target_arch = "x86_64")]
        if have_avx2() {
            // SAFETY: as in `closest`.
            return unsafe { occluded_avx2(self, ray) };
        }
        self.with_stack(|stack| traverse::<false, true>(self, &RayPre::new(ray), (ray.tmax, u32::MAX), stack)).is_some()
    }

    /// Runs `f` with a traversal stack of at least `max_stack` entries: on the call stack
    /// (left uninitialised: zeroing 1.5 KB per ray measurably slowed tracing) for ordinary
    /// trees, on the heap for pathologically deep ones.
    #[inline(always)]
    fn with_stack<R>(&self, f: impl FnOnce(&mut [MaybeUninit<(u32, f32)>]) -> R) -> R {
        const INLINE: usize = 192;
        if self.max_stack <= INLINE {
            let mut stack = [const { MaybeUninit::<(u32, f32)>::uninit() }; INLINE];
            f(&mut stack)
        } else {
            f(&mut vec![MaybeUninit::uninit(); self.max_stack])
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn closest_avx2(bvh: &WideBvh, ray: &Ray, best: (f32, u32)) -> Option<(f32, u32)> {
    bvh.with_stack(|stack| traverse::<true, false>(bvh, &RayPre::new(ray), best, stack))
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn occluded_avx2(bvh: &WideBvh, ray: &Ray) -> bool {
    bvh.with_stack(|stack| traverse::<true, true>(bvh, &RayPre::new(ray), (ray.tmax, u32::MAX), stack)).is_some()
}

/// The traversal loop. `AVX`: use the AVX2 node kernel (only instantiated inside functions
/// compiled with AVX2 and FMA). `ANY`: stop at the first hit (occlusion). `best`: the
/// `(t, slot)` to beat (`(tmax, u32::MAX)` when nothing was found yet).
#[inline(always)]
fn traverse<const AVX: bool, const ANY: bool>(
    bvh: &WideBvh,
    r: &RayPre,
    best: (f32, u32),
    stack: &mut [MaybeUninit<(u32, f32)>],
) -> Option<(f32, u32)> {
    let (mut best_t, mut best_prim) = best;
    let mut sp = 0usize;
    let mut cur = 0u32;
    loop {
        if cur & LEAF_BIT == 0 {
            let node = &bvh.nodes[cur as usize];
            let (mask, tn) = if AVX {
                #[cfg(target_arch = "x86_64")]
                {
                    // SAFETY: `AVX` is only true in callers compiled with AVX2 and FMA, which
                    // run only after the feature check.
                    unsafe { node_avx2(node, r, best_t) }
                }
                #[cfg(not(target_arch = "x86_64"))]
                node_portable(node, r, best_t)
            } else {
                node_portable(node, r, best_t)
            };
            if mask != 0 {
                let first = mask.trailing_zeros() as usize;
                let rest = mask & (mask - 1);
                if rest == 0 {
                    cur = node.children[first];
                    continue;
                }
                if rest & (rest - 1) == 0 {
                    // Two hits (the most common case after one): no sort needed.
                    let second = rest.trailing_zeros() as usize;
                    let (a, b) = ((node.children[first], tn[first]), (node.children[second], tn[second]));
                    let (near, far) = if ANY || a.1 <= b.1 { (a, b) } else { (b, a) };
                    prefetch(bvh, far.0);
                    stack[sp] = MaybeUninit::new(far);
                    sp += 1;
                    cur = near.0;
                    continue;
                }
                // Several hits: sort them by entry distance (insertion sort on <= 8 items).
                let mut refs = [0u32; WIDTH];
                let mut dist = [0f32; WIDTH];
                let mut n = 0;
                let mut m = mask;
                while m != 0 {
                    let lane = m.trailing_zeros() as usize;
                    m &= m - 1;
                    let (c, t) = (node.children[lane], tn[lane]);
                    let mut j = n;
                    if !ANY {
                        while j > 0 && dist[j - 1] > t {
                            refs[j] = refs[j - 1];
                            dist[j] = dist[j - 1];
                            j -= 1;
                        }
                    }
                    refs[j] = c;
                    dist[j] = t;
                    n += 1;
                }
                for k in (1..n).rev() {
                    prefetch(bvh, refs[k]);
                    stack[sp] = MaybeUninit::new((refs[k], dist[k]));
                    sp += 1;
                }
                cur = refs[0];
                continue;
            }
        } else {
            let (first, count) = leaf_packs(cur);
            for (pack, prims) in bvh.packs[first..first + count].iter().zip(&bvh.pack_prims[first..]) {
                if let Some((t, lane)) = leaf_test(pack, prims, r, best_t) {
                    // `t <= best_t`; on a tie the smaller slot wins.
                    let prim = prims[lane];
                    if ANY {
                        return Some((t, prim));
                    }
                    if t < best_t || prim < best_prim {
                        best_t = t;
                        best_prim = prim;
                    }
                }
            }
        }
        // Pop the next entry that may still hold something closer than the best hit.
        loop {
            if sp == 0 {
                return (best_prim != u32::MAX).then_some((best_t, best_prim));
            }
            sp -= 1;
            // SAFETY: entries below `sp` were all written by the push above.
            let (c, t) = unsafe { stack[sp].assume_init() };
            if t <= best_t {
                cur = c;
                break;
            }
        }
    }
}

/// Asks the memory system for the node or leaf `child`, which was just pushed and will be
/// visited later unless a closer hit culls it. The tree (~1 MB of nodes and ~4 MB of leaf
/// packs for 80k triangles) does not fit the L2 cache, so a popped entry usually waits on
/// memory; fetching it while the nearer subtree is traversed hides part of that wait.
/// Measured with `tests/peers/embree` (1M incoherent rays, icosphere(6), one thread, per CPU
/// second, same run): 2.73-2.88 without, 2.91-3.01 Mrays/s with (+4-7 %).
#[inline(always)]
fn prefetch(bvh: &WideBvh, child: u32) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};
        // A node is 4 cache lines, a pack 3.
        let (ptr, lines) = if child & LEAF_BIT == 0 {
            (bvh.nodes.as_ptr().wrapping_add(child as usize) as *const i8, 4)
        } else {
            (bvh.packs.as_ptr().wrapping_add(leaf_packs(child).0) as *const i8, 3)
        };
        for l in 0..lines {
            // SAFETY: a prefetch is only a hint; it never faults, whatever the address.
            unsafe { _mm_prefetch::<_MM_HINT_T0>(ptr.wrapping_add(64 * l)) };
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (bvh, child);
}

/// Hit mask and entry distances of the 8 children, portable version.
#[inline(always)]
fn node_portable(node: &Node8, r: &RayPre, tmax: f32) -> (u32, [f32; WIDTH]) {
    let mut mask = 0u32;
    let mut tn_out = [0f32; WIDTH];
    for (lane, tn_lane) in tn_out.iter_mut().enumerate() {
        let mut tn = r.tmin;
        let mut tf = f32::INFINITY;
        for axis in 0..3 {
            let near = node.bounds[r.near(axis)][lane] * r.inv[axis] - r.o_inv[axis];
            let far = node.bounds[r.far(axis)][lane] * r.inv[axis] - r.o_inv[axis];
            tn = if near > tn { near } else { tn };
            tf = if far < tf { far } else { tf };
        }
        let tf = (tf * ROBUST_EXIT).min(tmax);
        *tn_lane = tn;
        mask |= u32::from(tn <= tf) << lane;
    }
    (mask, tn_out)
}

/// Entry distance of `r` into the box `[lo, hi]` when it enters it before `tmax`: one lane
/// of [`node_portable`] (the same conservative slab test, for `frustum`'s leaf boxes).
#[inline(always)]
pub(super) fn box_entry(lo: glam::Vec3A, hi: glam::Vec3A, r: &RayPre, tmax: f32) -> Option<f32> {
    let bounds = [lo.x, hi.x, lo.y, hi.y, lo.z, hi.z];
    let mut tn = r.tmin;
    let mut tf = f32::INFINITY;
    for axis in 0..3 {
        let near = bounds[r.near(axis)] * r.inv[axis] - r.o_inv[axis];
        let far = bounds[r.far(axis)] * r.inv[axis] - r.o_inv[axis];
        tn = if near > tn { near } else { tn };
        tf = if far < tf { far } else { tf };
    }
    let tf = (tf * ROBUST_EXIT).min(tmax);
    (tn <= tf).then_some(tn)
}

/// Hit mask and entry distances of the 8 children with AVX2 + FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
unsafe fn node_avx2(node: &Node8, r: &RayPre, tmax: f32) -> (u32, [f32; WIDTH]) {
    use std::arch::x86_64::*;
    // SAFETY (whole body): `Node8` is 64-byte aligned and each bounds row is 8 contiguous
    // f32 at a 32-byte multiple, so the aligned loads are in bounds and aligned. (No closures
    // here: they would not inherit the function's target features.)
    unsafe {
        let b = &node.bounds;
        let inv = [_mm256_set1_ps(r.inv[0]), _mm256_set1_ps(r.inv[1]), _mm256_set1_ps(r.inv[2])];
        let oi = [_mm256_set1_ps(r.o_inv[0]), _mm256_set1_ps(r.o_inv[1]), _mm256_set1_ps(r.o_inv[2])];
        let nx = _mm256_fmsub_ps(_mm256_load_ps(b[r.near(0)].as_ptr()), inv[0], oi[0]);
        let ny = _mm256_fmsub_ps(_mm256_load_ps(b[r.near(1)].as_ptr()), inv[1], oi[1]);
        let nz = _mm256_fmsub_ps(_mm256_load_ps(b[r.near(2)].as_ptr()), inv[2], oi[2]);
        let fx = _mm256_fmsub_ps(_mm256_load_ps(b[r.far(0)].as_ptr()), inv[0], oi[0]);
        let fy = _mm256_fmsub_ps(_mm256_load_ps(b[r.far(1)].as_ptr()), inv[1], oi[1]);
        let fz = _mm256_fmsub_ps(_mm256_load_ps(b[r.far(2)].as_ptr()), inv[2], oi[2]);
        let tn = _mm256_max_ps(_mm256_max_ps(nx, ny), _mm256_max_ps(nz, _mm256_set1_ps(r.tmin)));
        let tf = _mm256_mul_ps(_mm256_min_ps(_mm256_min_ps(fx, fy), fz), _mm256_set1_ps(ROBUST_EXIT));
        let tf = _mm256_min_ps(tf, _mm256_set1_ps(tmax));
        let mask = _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OQ>(tn, tf)) as u32;
        let mut out = [0f32; WIDTH];
        _mm256_storeu_ps(out.as_mut_ptr(), tn);
        (mask, out)
    }
}

/// Closest of the pack's 4 triangles hit in `[tmin, tmax]`: `(t, lane)`, the smallest
/// `(t, prims[lane])`.
///
/// Möller & Trumbore 1997 in the form of obvhs' `RtTriangle::intersect`: with
/// `c = v0 - o`, `r = d x c`, `1/det = 1 / (ng . d)`, barycentrics `u = (r . e2) / det`,
/// `v = (r . e1) / det`, `w = 1 - u - v`, all non-negative (sign bits clear), and
/// `t = (ng . c) / det`.
#[inline(always)]
pub(super) fn leaf_test(p: &TriPack, prims: &[u32; PACK], r: &RayPre, tmax: f32) -> Option<(f32, usize)> {
    #[cfg(target_arch = "x86_64")]
    {
        leaf_sse(p, prims, r, tmax)
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        leaf_scalar(p, prims, r, tmax)
    }
}

#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn leaf_sse(p: &TriPack, prims: &[u32; PACK], r: &RayPre, tmax: f32) -> Option<(f32, usize)> {
    use std::arch::x86_64::*;
    // SAFETY (whole body): SSE2 is part of the x86_64 baseline; `TriPack` is 16-byte aligned
    // and every row is 4 contiguous f32 at a 16-byte multiple.
    unsafe {
        let ld = |a: &[f32; PACK]| _mm_load_ps(a.as_ptr());
        let s = _mm_set1_ps;
        let (mul, add, sub) = (|a, b| _mm_mul_ps(a, b), |a, b| _mm_add_ps(a, b), |a, b| _mm_sub_ps(a, b));
        let (dx, dy, dz) = (s(r.d[0]), s(r.d[1]), s(r.d[2]));
        let cx = sub(ld(&p.v0[0]), s(r.o[0]));
        let cy = sub(ld(&p.v0[1]), s(r.o[1]));
        let cz = sub(ld(&p.v0[2]), s(r.o[2]));
        let rx = sub(mul(dy, cz), mul(dz, cy));
        let ry = sub(mul(dz, cx), mul(dx, cz));
        let rz = sub(mul(dx, cy), mul(dy, cx));
        let dot =
            |ax, ay, az, b: &[[f32; PACK]; 3]| add(add(mul(ax, ld(&b[0])), mul(ay, ld(&b[1]))), mul(az, ld(&b[2])));
        let det = dot(dx, dy, dz, &p.ng);
        let inv_det = _mm_div_ps(s(1.0), det);
        let u = mul(dot(rx, ry, rz, &p.e2), inv_det);
        let v = mul(dot(rx, ry, rz, &p.e1), inv_det);
        let w = sub(sub(s(1.0), u), v);
        let t = mul(dot(cx, cy, cz, &p.ng), inv_det);
        let signs = _mm_movemask_ps(_mm_or_ps(_mm_or_ps(u, v), w));
        let ok = _mm_and_ps(
            _mm_and_ps(_mm_cmpge_ps(t, s(r.tmin)), _mm_cmple_ps(t, s(tmax))),
            _mm_cmpneq_ps(inv_det, _mm_setzero_ps()),
        );
        let valid = (_mm_movemask_ps(ok) & !signs) as u32;
        if valid == 0 {
            return None;
        }
        let mut ts = [0f32; PACK];
        _mm_storeu_ps(ts.as_mut_ptr(), t);
        pick_closest(&ts, prims, valid)
    }
}

/// Scalar twin of `leaf_sse`, same operation order.
#[cfg(any(test, not(target_arch = "x86_64")))]
fn leaf_scalar(p: &TriPack, prims: &[u32; PACK], r: &RayPre, tmax: f32) -> Option<(f32, usize)> {
    let mut ts = [0f32; PACK];
    let mut valid = 0u32;
    for l in 0..PACK {
        let c = [p.v0[0][l] - r.o[0], p.v0[1][l] - r.o[1], p.v0[2][l] - r.o[2]];
        let d = r.d;
        let rv = [d[1] * c[2] - d[2] * c[1], d[2] * c[0] - d[0] * c[2], d[0] * c[1] - d[1] * c[0]];
        let dot = |a: [f32; 3], b: &[[f32; PACK]; 3]| a[0] * b[0][l] + a[1] * b[1][l] + a[2] * b[2][l];
        let inv_det = 1.0 / dot(d, &p.ng);
        let u = dot(rv, &p.e2) * inv_det;
        let v = dot(rv, &p.e1) * inv_det;
        let w = 1.0 - u - v;
        let t = dot(c, &p.ng) * inv_det;
        let signs = (u.to_bits() | v.to_bits() | w.to_bits()) >> 31;
        if signs == 0 && t >= r.tmin && t <= tmax && inv_det != 0.0 {
            valid |= 1 << l;
        }
        ts[l] = t;
    }
    if valid == 0 { None } else { pick_closest(&ts, prims, valid) }
}

/// The lane in `valid` with the smallest `(t, prims[lane])`.
#[inline(always)]
fn pick_closest(ts: &[f32; PACK], prims: &[u32; PACK], valid: u32) -> Option<(f32, usize)> {
    let mut best: Option<(f32, usize)> = None;
    for (l, &t) in ts.iter().enumerate() {
        if valid & (1 << l) != 0 && best.is_none_or(|(bt, bl)| t < bt || (t == bt && prims[l] < prims[bl])) {
            best = Some((t, l));
        }
    }
    best
}

#[cfg(test)]
mod tests;
