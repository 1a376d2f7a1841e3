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
//! Sorted chunks are traced in parallel with rayon on the current pool and results are put
//! back in the rays' own order, so the output does not depend on the thread count.

use glam::Vec3A;
use obvhs::ray::Ray;
use rayon::prelude::*;

use crate::SceneAccel;

/// Rays per parallel task.
const CHUNK: usize = 4096;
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
        // An indexed parallel iterator collects straight into the output vector (a
        // `flat_map_iter` over chunks collects into per-task vectors and concatenates them).
        let sorted: Vec<f32> = sorted_rays
            .par_iter()
            .with_min_len(CHUNK)
            .map(|r| {
                let o = Vec3A::new(r[0], r[1], r[2]);
                let ray = Ray::new(o, Vec3A::new(r[3], r[4], r[5]), 0.0, f32::INFINITY);
                self.intersect(ray).map_or(f32::INFINITY, |h| h.t)
            })
            .collect();
        for (&i, t) in order.iter().zip(sorted) {
            out[i as usize] = t;
        }
        out
    }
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
