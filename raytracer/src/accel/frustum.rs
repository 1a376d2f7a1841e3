//! Camera rays of one pixel, traced against the leaves of that pixel's frustum.
//!
//! Through a pinhole, every camera ray of pixel `(x, y)` starts at the eye and passes through
//! the pixel's square on the image plane, so it lies in the pyramid (frustum) bounded by the
//! four planes through the eye and the square's edges. A pixel takes 16 to 1024 samples, and
//! on screen a triangle usually covers a pixel or more, so the frustum touches few leaves.
//! The tree is therefore walked once per pixel with the frustum (Reshetov, Soupikov & Hurley
//! 2005, "Multi-Level Ray Tracing Algorithm", and the frustum traversal of Wald et al.'s
//! packet tracers), collecting the leaves whose boxes it may touch, and each camera ray then
//! tests only those leaves (a slab test of each leaf's box, then its packs). Measured on the
//! Mitsuba reference scene of `tests/peers/mitsuba` (256x256, 32 spp, one thread, two runs
//! each): camera rays alone (`max_depth` 1) 348-352 -> 289-297 ms, the whole frame
//! (`max_depth` 4) 1209-1253 -> 1170-1172 ms, byte-identical EXRs. It applies to one
//! pinhole view (no depth of field, no motion-blur slices) and 4 spp or more.
//!
//! Same hits: a ray's closest hit is the smallest `(t, slot)` over the triangles it hits, and
//! every triangle it hits is in a leaf whose box the frustum touches (the box test below only
//! drops boxes wholly outside one plane, and the square is grown by [`MARGIN`] pixels so that
//! rounding in the rays' directions cannot leave a ray outside it). The leaves are tested with
//! the traversal's own box and triangle tests, so the result is bit-identical to
//! [`WideBvh::closest_within`]: `frustum::tests` checks it ray by ray.
//!
//! A frustum that touches more than [`MAX_PACKS`] packs (a pixel that sees a dense or
//! grazing part of a mesh) is not worth it: the pixel's rays are traced one by one as usual.
//! The limit was 24 packs while each camera ray tested the leaves alone; since they are
//! tested eight rays at a time (`packet`), a pack costs an eighth as much per ray, and 64
//! measured best for the renderer (callgrind, `examples/reference_scene`, one thread,
//! `render_tile`: 64 spp at 64x64 1038.7 M -> 1022.4 M instructions, 16 spp at 128x128
//! 1116.5 M -> 1111.0 M; 128 gave the same counts, as no frustum of that scene holds more
//! than 64 packs). `bench rays` gathers one frustum per 32 camera rays of a scanline
//! (`batch`), whose strips cross more leaves: there 128 packs traced the Embree script's
//! camera rays at 10.4-10.5 Mrays/s against 9.8-9.9 with 64 (one thread, two runs each).
//!
//! [`Frustum::around`] makes a frustum for rays that share an origin but no pixel (the
//! camera rays of a ray file, `batch`).

use glam::{Vec2, Vec3, Vec3A};
use obvhs::ray::Ray;

use super::{
    SceneAccel, TriangleHit,
    packet::{LANES, LeafRef, RayPacket, closest_one, closest_packet},
    wide_bvh::{EMPTY_CHILD, LEAF_BIT, WIDTH, WideBvh, leaf_packs},
    wide_traverse::RayPre,
};
use crate::simd::Simd;

/// Pixels by which the frustum's square is grown on each side.
const MARGIN: f32 = 1.0 / 64.0;
/// Most packs a frustum may collect before the pixel falls back to single-ray traversal.
pub(crate) const MAX_PACKS: usize = 128;

/// A pyramid from `origin` bounded by four planes through it.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Frustum {
    origin: Vec3,
    /// Inward normals: a point `p` is inside when `n . (p - origin) >= 0` for all four.
    normals: [Vec3; 4],
}

impl Frustum {
    /// The frustum of the rays from `origin` through the image-plane square whose corners
    /// have the (not necessarily unit) directions `corners`, in order around the square.
    pub(crate) fn new(origin: Vec3, corners: [Vec3; 4]) -> Option<Frustum> {
        let centre = corners.iter().copied().sum::<Vec3>();
        let mut normals = [Vec3::ZERO; 4];
        for (i, n) in normals.iter_mut().enumerate() {
            let c = corners[i].cross(corners[(i + 1) % 4]);
            *n = if c.dot(centre) < 0.0 { -c } else { c };
            if !n.is_finite() || *n == Vec3::ZERO {
                return None;
            }
        }
        Some(Frustum { origin, normals })
    }

    /// The frustum of pixel `(x, y)`'s camera rays, for a camera whose ray through raster
    /// point `r` has the direction `direction(r)` (affine in `r` up to normalisation).
    pub(crate) fn pixel(origin: Vec3, x: u32, y: u32, direction: impl Fn(Vec2) -> Vec3) -> Option<Frustum> {
        let (x0, y0) = (x as f32 - MARGIN, y as f32 - MARGIN);
        let (x1, y1) = (x as f32 + 1.0 + MARGIN, y as f32 + 1.0 + MARGIN);
        Frustum::new(
            origin,
            [Vec2::new(x0, y0), Vec2::new(x1, y0), Vec2::new(x1, y1), Vec2::new(x0, y1)].map(direction),
        )
    }

    /// A frustum from `origin` holding every direction of `dirs` (unit vectors), for rays
    /// that share an origin but not a pixel (`SceneAccel::closest_hits`): the directions are
    /// projected onto the plane at distance 1 along their mean `m`, to `m + u t + v b` in a
    /// frame `(t, b, m)`, and the frustum is the pyramid over their bounding rectangle, grown
    /// by a thousandth of its size and a millionth of the projections for rounding. Its
    /// planes are written in that frame (the plane `u = u0` has the normal `t - u0 m`, so a
    /// direction's distance to it is `u - u0`), not as cross products of corner directions,
    /// which for a narrow frustum cancel to a few bits. `None` when the directions are
    /// spread too wide (any more than 60 degrees from their mean) or when one fails the
    /// frustum's own plane test, so callers can rely on every ray lying inside.
    pub(crate) fn around(origin: Vec3, dirs: &[Vec3]) -> Option<Frustum> {
        let m = dirs.iter().copied().sum::<Vec3>().try_normalize()?;
        let frame = crate::geometry::Frame::from_normal(m);
        let (mut lo, mut hi) = (Vec2::INFINITY, Vec2::NEG_INFINITY);
        for d in dirs {
            let z = d.dot(m);
            if z < 0.5 {
                return None;
            }
            let q = Vec2::new(d.dot(frame.t), d.dot(frame.b)) / z;
            (lo, hi) = (lo.min(q), hi.max(q));
        }
        let margin = 1e-3 * (hi - lo).max_element() + 1e-6 * (1.0 + lo.abs().max(hi.abs()).max_element());
        let (lo, hi) = (lo - margin, hi + margin);
        let (t, b) = (frame.t, frame.b);
        let normals = [t - lo.x * m, hi.x * m - t, b - lo.y * m, hi.y * m - b];
        let f = Frustum { origin, normals };
        dirs.iter().all(|&d| f.normals.iter().all(|n| n.dot(d) > 0.0)).then_some(f)
    }

    /// False only when the box `[lo, hi]` lies wholly outside one of the planes (its corner
    /// farthest along the plane's normal is behind it, by more than rounding could explain).
    #[cfg(test)]
    fn may_touch(&self, lo: Vec3, hi: Vec3) -> bool {
        let mut bounds = [[0.0; WIDTH]; 6];
        for axis in 0..3 {
            bounds[2 * axis][0] = lo[axis];
            bounds[2 * axis + 1][0] = hi[axis];
        }
        self.touched_children(&bounds) & 1 != 0
    }

    /// Which of a node's eight child boxes (rows `lo x, hi x, lo y, ...` of `bounds`) the
    /// frustum may touch, as a lane mask: a box is out only when it lies wholly outside one
    /// of the planes (its corner farthest along the plane's normal is behind it, by more than
    /// rounding could explain). Eight boxes per plane in plain loops over the rows, which the
    /// compiler turns into vector instructions: box by box this was a third of the time of
    /// `bench rays` on camera rays.
    #[inline]
    fn touched_children(&self, bounds: &[[f32; WIDTH]; 6]) -> u32 {
        let mut inside = [true; WIDTH];
        for n in &self.normals {
            let (mut d, mut scale) = ([0.0f32; WIDTH], [0.0f32; WIDTH]);
            for axis in 0..3 {
                // The far corner's coordinate: the upper bound where the normal points up.
                let row = &bounds[2 * axis + usize::from(n[axis] >= 0.0)];
                let (na, o) = (n[axis], self.origin[axis]);
                for lane in 0..WIDTH {
                    let far = row[lane] - o;
                    d[lane] += na * far;
                    scale[lane] += na.abs() * far.abs();
                }
            }
            for lane in 0..WIDTH {
                // Relative slack for the rounding of `far` and the dot product.
                inside[lane] &= d[lane] >= -1e-5 * scale[lane];
            }
        }
        inside.iter().enumerate().fold(0, |mask, (lane, &i)| mask | (u32::from(i) << lane))
    }
}

/// One leaf a frustum touches: its box and its reference.
#[derive(Debug, Clone, Copy)]
struct Candidate {
    lo: Vec3A,
    hi: Vec3A,
    leaf: u32,
    /// Which tree of the [`SceneAccel`]: 0 static, 1 dynamic.
    layer: u8,
}

/// The leaves of both layers that one pixel's frustum touches.
#[derive(Debug, Default)]
pub(crate) struct PixelLeaves {
    candidates: Vec<Candidate>,
    packs: usize,
    /// Traversal stack of [`PixelLeaves::gather`], kept to reuse its allocation.
    stack: Vec<u32>,
}

impl PixelLeaves {
    /// Collects the leaves `frustum` touches into `self` (cleared first). False when they hold
    /// more than [`MAX_PACKS`] packs: then `self` must not be used for this pixel.
    pub(crate) fn gather(&mut self, accel: &SceneAccel, frustum: &Frustum) -> bool {
        self.candidates.clear();
        self.packs = 0;
        let layers = [accel.layers.static_bvh.as_ref(), accel.layers.dynamic_bvh()];
        for (layer, bvh) in layers.into_iter().enumerate() {
            if let Some(bvh) = bvh
                && !self.gather_tree(bvh, layer as u8, frustum)
            {
                return false;
            }
        }
        // Nearest boxes first, so that rays find their hit early and cull the rest by box.
        let o = Vec3A::from(frustum.origin);
        self.candidates.sort_unstable_by(|a, b| {
            let da = (a.lo.max(o.min(a.hi)) - o).length_squared();
            let db = (b.lo.max(o.min(b.hi)) - o).length_squared();
            da.total_cmp(&db)
        });
        true
    }

    fn gather_tree(&mut self, bvh: &WideBvh, layer: u8, frustum: &Frustum) -> bool {
        let Self { candidates, packs, stack } = self;
        stack.clear();
        stack.push(0u32);
        while let Some(n) = stack.pop() {
            let node = &bvh.nodes[n as usize];
            let touched = frustum.touched_children(&node.bounds);
            for lane in 0..WIDTH {
                let child = node.children[lane];
                if child == EMPTY_CHILD || touched & (1 << lane) == 0 {
                    continue;
                }
                let b = &node.bounds;
                let lo = Vec3::new(b[0][lane], b[2][lane], b[4][lane]);
                let hi = Vec3::new(b[1][lane], b[3][lane], b[5][lane]);
                if child & LEAF_BIT == 0 {
                    stack.push(child);
                    continue;
                }
                *packs += leaf_packs(child).1;
                if *packs > MAX_PACKS {
                    return false;
                }
                candidates.push(Candidate { lo: lo.into(), hi: hi.into(), leaf: child, layer });
            }
        }
        true
    }

    /// Closest hit of `ray` among the gathered leaves: equal to [`SceneAccel::intersect`] of
    /// `ray` when `ray` starts at the frustum's origin and lies inside it.
    pub(crate) fn intersect(&self, accel: &SceneAccel, ray: Ray) -> Option<TriangleHit> {
        closest_one(self.leaf_refs(accel), &RayPre::new(&ray), ray.tmax)
    }

    /// [`Self::intersect`] of every ray of `packet` (each with its own `tmax`), lane by lane
    /// the same hits, traced eight at a time where `kernel` allows (see `packet`).
    pub(crate) fn intersect_packet(
        &self,
        accel: &SceneAccel,
        packet: &RayPacket,
        kernel: Simd,
    ) -> [Option<TriangleHit>; LANES] {
        closest_packet(kernel, self.leaf_refs(accel), packet)
    }

    /// The gathered leaves, nearest first, with the trees they are in.
    fn leaf_refs<'a>(&'a self, accel: &'a SceneAccel) -> impl Iterator<Item = LeafRef<'a>> + Clone {
        let layers = [accel.layers.static_bvh.as_ref(), accel.layers.dynamic_bvh()];
        self.candidates
            .iter()
            .filter_map(move |c| Some(LeafRef { lo: c.lo, hi: c.hi, bvh: layers[c.layer as usize]?, leaf: c.leaf }))
    }
}

#[cfg(test)]
mod tests;
