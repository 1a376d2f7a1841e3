//! Tracing many independent rays at once (closest hit), for `kinetrace bench rays` and any
//! caller with a ray stream.
//!
//! Incoherent rays make every traversal touch different nodes and leaves, so a stream in
//! random order misses the caches on nearly every node (the BVH of 80k triangles, ~6 MB, is
//! larger than L2). Reordering rays so that neighbours in the stream start near each other
//! and point alike (Pharr et al. 1997, "Rendering Complex Scenes with Memory-Coherent Ray
//! Tracing"; Aila & Karras 2010, "Architecture Considerations for Tracing Incoherent Rays",
//! sort by origin and direction) lets consecutive rays reuse the same cache lines. The key is
//! a 6-D Morton code with 3 bits per coordinate (origin in the stream's origin bounds,
//! direction in [-1, 1]^3), 2^18 buckets, sorted with one counting sort (two passes over the
//! rays). Measured (icosphere(6), 2^20 rays from a sphere of radius 3 into the ball of
//! radius 0.9, per CPU second on a loaded 2-core VM): 2.0 Mrays/s in file order, 3.4 sorted;
//! 2 bits per coordinate gave 3.2, 8 bits (a full sort) 3.55.
//!
//! Camera rays (rays that share an origin) are then traced the way the renderer traces a
//! pixel's camera rays: 32 consecutive sorted rays (mostly a run of one scanline) get one
//! frustum around their directions, its leaves are gathered once, and the rays test only
//! those, eight at a time as a packet (`frustum`, `packet`; the same hits bit for bit).
//! Measured on the Embree script's 2^20 camera rays, one thread: 7.3 Mrays/s one by one,
//! 5.7 with a frustum per 8 rays (the gather cost more than it saved), 8.5 per 32 rays,
//! 9.5 with the gather's box tests eight boxes at a time, 10.4 with 128 packs per frustum
//! allowed and each packet's own frustum tried where the group's holds too many.
//!
//! Sorted chunks are traced in parallel with rayon on the current pool and results are put
//! back in the rays' own order, so the output does not depend on the thread count.

use glam::{Vec3, Vec3A};
use obvhs::ray::Ray;
use rayon::prelude::*;

use super::{
    frustum::{Frustum, PixelLeaves},
    packet::{LANES, RayPacket},
};
use crate::{SceneAccel, simd::Simd};

/// Rays per parallel task.
const CHUNK: usize = 4096;
/// Rays per frustum (`closest_of`).
const GROUP: usize = 64;
/// Bits per coordinate of the sort key.
const KEY_BITS: u32 = 3;

impl SceneAccel {
    /// Closest triangle hit distance of every ray, `f32::INFINITY` on a miss. Each ray is
    /// `[ox, oy, oz, dx, dy, dz]` with a finite origin, a unit direction and `t` in
    /// `[0, inf)`. Only the BVH's triangles count (the ground plane and lights are not part
    /// of a `SceneAccel`).
    pub fn closest_hits(&self, rays: &[[f32; 6]]) -> Vec<f32> {
        let mut out = Vec::with_capacity(rays.len());
        // Blocks keep indices within u32 and the sort's memory bounded.
        for block in rays.chunks(1 << 26) {
            out.extend(self.closest_hits_block(block));
        }
        out
    }

    fn closest_hits_block(&self, rays: &[[f32; 6]]) -> Vec<f32> {
        let mut out = vec![f32::INFINITY; rays.len()];
        if self.triangle_count() == 0 {
            return out;
        }
        let order = coherent_order(rays);
        // Gather the rays in sorted order first: reading them by index inside the traversal
        // loop would add a dependent cache miss per ray (measured: it ate the whole gain).
        let sorted_rays: Vec<[f32; 6]> = order.par_iter().map(|&i| rays[i as usize]).collect();
        // Rays are traced eight at a time, in sorted order: eight that share an origin (camera
        // rays) are traced as the renderer traces a pixel's camera rays, against the leaves
        // of a frustum around them, as one packet (`frustum`, `packet`); others one by one.
        let kernel = Simd::detect();
        let mut sorted = vec![f32::INFINITY; rays.len()];
        sorted
            .par_chunks_mut(GROUP)
            .zip(sorted_rays.par_chunks(GROUP))
            .with_min_len(CHUNK / GROUP)
            .for_each_init(PixelLeaves::default, |leaves, (out, rays)| self.closest_of(rays, leaves, kernel, out));
        for (&i, t) in order.iter().zip(sorted) {
            out[i as usize] = t;
        }
        out
    }
}

impl SceneAccel {
    /// The closest hit distances of up to [`GROUP`] rays into `out`. Rays that share an
    /// origin (camera rays) are traced as the renderer traces a pixel's camera rays: as
    /// packets of [`LANES`] against the leaves of a frustum around them (`frustum`,
    /// `packet`), the same hits bit for bit. Where the frustum of the whole group holds too
    /// many leaves (it spans a row's end and the next row's start, or a grazing view), each
    /// packet's own frustum is tried, and where that too fails, its rays are traced one by
    /// one.
    fn closest_of(&self, rays: &[[f32; 6]], leaves: &mut PixelLeaves, kernel: Simd, out: &mut [f32]) {
        let shared = rays.len() > 1 && rays.iter().all(|r| r[..3] == rays[0][..3]);
        if shared && self.closest_in_frustum(rays, leaves, kernel, out) {
            return;
        }
        for (rays, out) in rays.chunks(LANES).zip(out.chunks_mut(LANES)) {
            if !(shared && self.closest_in_frustum(rays, leaves, kernel, out)) {
                for (t, r) in out.iter_mut().zip(rays) {
                    *t = self.intersect(bench_ray(r)).map_or(f32::INFINITY, |h| h.t);
                }
            }
        }
    }

    /// The closest hit distances of `rays` (at most [`GROUP`], all from one origin) as
    /// packets against the leaves of a frustum around them; false, with `out` untouched,
    /// when the frustum would hold too many leaves.
    fn closest_in_frustum(&self, rays: &[[f32; 6]], leaves: &mut PixelLeaves, kernel: Simd, out: &mut [f32]) -> bool {
        let origin = Vec3::new(rays[0][0], rays[0][1], rays[0][2]);
        let mut dirs = [Vec3::ZERO; GROUP];
        for (d, r) in dirs.iter_mut().zip(rays) {
            *d = Vec3::new(r[3], r[4], r[5]);
        }
        let Some(frustum) = Frustum::around(origin, &dirs[..rays.len()]) else { return false };
        if !leaves.gather(self, &frustum) {
            return false;
        }
        for (rays, out) in rays.chunks(LANES).zip(out.chunks_mut(LANES)) {
            let batch: [Ray; LANES] = std::array::from_fn(|k| bench_ray(&rays[k.min(rays.len() - 1)]));
            let hits = leaves.intersect_packet(self, &RayPacket::new(&batch[..rays.len()]), kernel);
            for (t, h) in out.iter_mut().zip(hits) {
                *t = h.map_or(f32::INFINITY, |h| h.t);
            }
        }
        true
    }
}

/// The ray `[ox, oy, oz, dx, dy, dz]` over `t` in `[0, inf)`.
fn bench_ray(r: &[f32; 6]) -> Ray {
    Ray::new(Vec3A::new(r[0], r[1], r[2]), Vec3A::new(r[3], r[4], r[5]), 0.0, f32::INFINITY)
}

/// Ray indices ordered by the 6-D Morton code of (origin, direction).
fn coherent_order(rays: &[[f32; 6]]) -> Vec<u32> {
    let (lo, hi) = rays.iter().fold((Vec3A::INFINITY, Vec3A::NEG_INFINITY), |(lo, hi), r| {
        let o = Vec3A::new(r[0], r[1], r[2]);
        (lo.min(o), hi.max(o))
    });
    let cells = (1u32 << KEY_BITS) as f32;
    let scale = (hi - lo).max(Vec3A::splat(1e-30)).recip() * cells;
    let cell = |v: f32| (v.max(0.0) as u32).min((1 << KEY_BITS) - 1);
    let keys: Vec<u32> = rays
        .par_iter()
        .map(|r| {
            let o = (Vec3A::new(r[0], r[1], r[2]) - lo) * scale;
            let d = (Vec3A::new(r[3], r[4], r[5]) + 1.0) * (0.5 * cells);
            let c = [cell(o.x), cell(o.y), cell(o.z), cell(d.x), cell(d.y), cell(d.z)];
            let mut k = 0u32;
            for b in (0..KEY_BITS).rev() {
                for v in c {
                    k = (k << 1) | ((v >> b) & 1);
                }
            }
            k
        })
        .collect();
    // Counting sort (stable, so equal keys keep file order).
    let mut start = vec![0u32; 1 << (6 * KEY_BITS)];
    for &k in &keys {
        start[k as usize] += 1;
    }
    let mut sum = 0u32;
    for s in start.iter_mut() {
        let c = *s;
        *s = sum;
        sum += c;
    }
    let mut order = vec![0u32; rays.len()];
    for (i, &k) in keys.iter().enumerate() {
        let slot = &mut start[k as usize];
        order[*slot as usize] = i as u32;
        *slot += 1;
    }
    order
}

#[cfg(test)]
mod tests;
