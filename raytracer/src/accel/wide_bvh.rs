//! An 8-wide BVH with structure-of-arrays child bounds and 4-triangle leaf packs, collapsed
//! from a binary obvhs BVH, and traversed by our own SIMD kernels (`wide_traverse`).
//!
//! Why not obvhs' own traversal: obvhs 0.4 traces one ray at a time through its compressed
//! CWBVH (Ylitie et al. 2017) with SSE2 and a per-primitive closure, which measured at under
//! half of Embree's rate for incoherent rays on this class of machine
//! (`shared/notes/raytracing.md` §3). CWBVH's quantised child boxes are designed for GPU
//! memory bandwidth; on a CPU the dequantisation and the child-ordering bookkeeping cost more
//! than they save. The layout here is the one CPU tracers converge on (Embree's BVH8 with
//! Triangle4 leaves, Wald et al. 2014 "Embree: A Kernel Framework for Efficient CPU Ray
//! Tracing"; tinybvh's BVH8_CPU): one node holds the uncompressed `f32` boxes of 8 children as
//! six 8-lane arrays, so one AVX2 pass of 6 FMAs and a few min/max intersects a ray with all
//! 8 children, and leaves hold triangles four at a time in SoA form for an SSE Möller-Trumbore
//! test.
//!
//! Build: obvhs' PLOC (Meister & Bittner 2018) + reinsertion (Meister et al. 2021) gives a
//! good binary tree with one triangle per leaf; `wide_collapse` then decides by dynamic
//! programming which binary nodes become wide nodes and which subtrees become leaves of up
//! to four packs, minimising the SAH cost below (Ylitie et al. 2017). The collapse is
//! serial and deterministic, and the binary build is thread-count independent (see
//! `accel`), so the wide tree is too.
//!
//! Refit ([`WideBvh::refit`]): for a mesh that deformed but kept its triangles, the packs are
//! rewritten from the new vertices and every child box is recomputed bottom-up (a child node
//! always has a larger index than its parent, so one reverse sweep over `nodes` sees every
//! child before its parent). The tree keeps its shape, so its quality decays as the mesh moves
//! away from the pose it was built for; [`WideBvh::sah_cost`] measures that decay with the
//! surface area heuristic (Goldsmith & Salmon 1987; MacDonald & Booth 1990): the expected
//! cost of a random ray that hits the root box is
//! `sum over boxes of area(box) / area(root) * cost(box)`, with cost `C_NODE` for entering a
//! box of an inner child (one 8-box node test) and `C_PACK` per 4-triangle pack for a leaf.
//!
//! Degenerate triangles: every triangle of the input gets a lane, but one whose normal
//! `(v0 - v1) x (v2 - v0)` cannot be normalised (zero area, or so small that it underflows)
//! gets NaN vertices like an unused lane, so it is never hit and no NaN normal reaches
//! shading. A refit re-decides this per triangle, so a triangle that was degenerate at build
//! time and opens up later is traced from that frame on: a refit never misses a triangle.

use std::time::Duration;

use super::wide_collapse::Collapse;
pub(crate) use super::wide_layout::{C_NODE, C_PACK, PACK, WIDTH};
use crate::RenderError;
use glam::Vec3A;
use obvhs::{BvhBuildParams, bvh2::builder::build_bvh2_from_tris, triangle::Triangle};

/// Set in a child reference when it names a leaf.
pub(crate) const LEAF_BIT: u32 = 1 << 31;
/// Bits of a leaf reference holding its first pack index.
const PACK_INDEX_BITS: u32 = 28;
/// Most packs a leaf may have (the 3 bits above the pack index store `count - 1`).
const MAX_LEAF_PACKS: usize = 8;
/// Reference stored in unused child lanes (their boxes are empty, so they are never entered).
pub(crate) const EMPTY_CHILD: u32 = u32::MAX;

/// One node: the boxes of up to 8 children, SoA. `bounds[2 * axis]` holds the lower and
/// `bounds[2 * axis + 1]` the upper bound of every child along `axis`. Empty lanes have the
/// box `[+inf, -inf]`, which no ray enters.
///
/// Full `f32` bounds (224 bytes a node, 256 with its alignment), not quantised ones
/// (Ylitie, Karras & Laine 2017, "Efficient Incoherent Ray Traversal on GPUs"; Embree's
/// compressed BVH8: about half the bytes, a dequantising multiply-add more per box side):
/// the traversal is not bound by memory. On `tests/peers/embree`'s incoherent rays, one
/// thread, kinetrace traced 0.74 of Embree's rate on the 81,920-triangle icosphere (6 MB of
/// nodes and packs) and 0.72 on a 5,120-triangle one whose tree fits in L2: the gap is
/// instructions, which quantising adds.
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C, align(64))]
pub(crate) struct Node8 {
    pub(crate) bounds: [[f32; WIDTH]; 6],
    /// Inner child: its node index. Leaf: `LEAF_BIT | (count - 1) << 28 | first pack`.
    pub(crate) children: [u32; WIDTH],
}

impl Node8 {
    const EMPTY: Node8 = Node8 {
        bounds: [
            [f32::INFINITY; WIDTH],
            [f32::NEG_INFINITY; WIDTH],
            [f32::INFINITY; WIDTH],
            [f32::NEG_INFINITY; WIDTH],
            [f32::INFINITY; WIDTH],
            [f32::NEG_INFINITY; WIDTH],
        ],
        children: [EMPTY_CHILD; WIDTH],
    };
}

/// Four triangles in SoA form for a 4-lane Möller-Trumbore test in obvhs' `RtTriangle`
/// convention: `e1 = v0 - v1`, `e2 = v2 - v0`, `ng = e1 x e2`. Unused lanes have NaN
/// vertices, so their `t` is NaN and fails every comparison. Exactly three cache lines
/// (the triangle ids live in [`WideBvh::pack_prims`], read only for the final hit: with
/// them inline a pack straddled four or five lines, and leaf loads are where traversal
/// waits on memory).
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C, align(64))]
pub(crate) struct TriPack {
    pub(crate) v0: [[f32; PACK]; 3],
    pub(crate) e1: [[f32; PACK]; 3],
    pub(crate) e2: [[f32; PACK]; 3],
    pub(crate) ng: [[f32; PACK]; 3],
}

/// The wide BVH over a triangle list.
#[derive(Debug, Clone)]
pub(crate) struct WideBvh {
    /// `nodes[0]` is the root.
    pub(crate) nodes: Vec<Node8>,
    pub(crate) packs: Vec<TriPack>,
    /// Slot of each lane's triangle (the id given to [`WideBvh::build`]), per pack
    /// (`u32::MAX` in unused lanes).
    pub(crate) pack_prims: Vec<[u32; PACK]>,
    /// Most stack entries a traversal can need: 7 per level below the root, plus one.
    pub(crate) max_stack: usize,
}

/// Decodes a leaf reference into `(first pack, pack count)`.
#[inline(always)]
pub(crate) fn leaf_packs(child: u32) -> (usize, usize) {
    let first = (child & ((1 << PACK_INDEX_BITS) - 1)) as usize;
    let count = ((child >> PACK_INDEX_BITS) & 0b111) as usize + 1;
    (first, count)
}

impl WideBvh {
    /// Builds the tree over `tris` (non-empty); lanes store `slots[i]` as the id of `tris[i]`
    /// (ids must be below `u32::MAX`). `Err` names a size limit.
    pub(crate) fn build(tris: &[Triangle], slots: &[u32]) -> Result<WideBvh, RenderError> {
        assert_eq!(tris.len(), slots.len(), "one slot per triangle");
        let params = BvhBuildParams { max_prims_per_leaf: 1, ..BvhBuildParams::medium_build() };
        let bvh2 = build_bvh2_from_tris(tris, params, &mut Duration::default());
        let plan = Collapse::solve(&bvh2);
        let b2 = &bvh2.nodes;
        let mut nodes = vec![Node8::EMPTY];
        let mut packs: Vec<TriPack> = Vec::with_capacity(tris.len().div_ceil(PACK) + 16);
        let mut pack_prims: Vec<[u32; PACK]> = Vec::with_capacity(packs.capacity());
        let mut ids = Vec::new();
        // Work list of (binary node, wide node to fill, depth); a child node always gets a
        // larger index than its parent (the refit relies on it).
        let mut work = vec![(0usize, 0usize, 1usize)];
        let mut max_depth = 1;
        while let Some((src, dst, depth)) = work.pop() {
            max_depth = max_depth.max(depth);
            let mut node = Node8::EMPTY;
            for (lane, kid) in plan.children(src).into_iter().enumerate() {
                let n = &b2[kid.node];
                for axis in 0..3 {
                    node.bounds[2 * axis][lane] = n.aabb.min[axis];
                    node.bounds[2 * axis + 1][lane] = n.aabb.max[axis];
                }
                node.children[lane] = if kid.leaf {
                    ids.clear();
                    plan.triangles(kid.node, &mut ids);
                    leaf_ref(&ids, tris, slots, &mut packs, &mut pack_prims)?
                } else {
                    let index = nodes.len();
                    if index as u32 >= LEAF_BIT {
                        return Err(RenderError::scene("too many BVH nodes"));
                    }
                    nodes.push(Node8::EMPTY);
                    work.push((kid.node, index, depth + 1));
                    index as u32
                };
            }
            nodes[dst] = node;
        }
        Ok(WideBvh { nodes, packs, pack_prims, max_stack: 7 * max_depth + 1 })
    }

    /// Every stored number as bits (NaN padding included), for bitwise comparisons in tests.
    #[cfg(test)]
    pub(crate) fn to_bits(&self) -> Vec<u32> {
        let mut out = Vec::new();
        for n in &self.nodes {
            out.extend(n.bounds.iter().flatten().map(|v| v.to_bits()));
            out.extend(n.children);
        }
        for p in &self.packs {
            for rows in [&p.v0, &p.e1, &p.e2, &p.ng] {
                out.extend(rows.iter().flatten().map(|v| v.to_bits()));
            }
        }
        out.extend(self.pack_prims.iter().flatten());
        out
    }
}

/// Packs the triangles `ids` of a binary leaf and returns the leaf reference.
fn leaf_ref(
    ids: &[u32],
    tris: &[Triangle],
    slots: &[u32],
    packs: &mut Vec<TriPack>,
    pack_prims: &mut Vec<[u32; PACK]>,
) -> Result<u32, RenderError> {
    let first = packs.len();
    let count = ids.len().div_ceil(PACK);
    if count == 0 || count > MAX_LEAF_PACKS {
        return Err(RenderError::scene(format!("BVH leaf with {} triangles", ids.len())));
    }
    if first + count >= 1 << PACK_INDEX_BITS {
        return Err(RenderError::scene("too many triangles for the BVH leaf encoding"));
    }
    for chunk in ids.chunks(PACK) {
        let mut p = TriPack::EMPTY;
        let mut prim = [u32::MAX; PACK];
        for (lane, &id) in chunk.iter().enumerate() {
            p.set_lane(lane, &tris[id as usize]);
            prim[lane] = slots[id as usize];
        }
        packs.push(p);
        pack_prims.push(prim);
    }
    Ok(LEAF_BIT | ((count as u32 - 1) << PACK_INDEX_BITS) | first as u32)
}

/// Whether a triangle can be hit: its normal `(v1 - v0) x (v2 - v0)`, and the `e1 x e2` that
/// the intersection test and the shading normal use, both normalise to finite unit vectors.
pub(crate) fn is_live(t: &Triangle) -> bool {
    let a = (t.v1 - t.v0).cross(t.v2 - t.v0);
    let ng = (t.v0 - t.v1).cross(t.v2 - t.v0);
    a.length_squared() != 0.0 && a.try_normalize().is_some() && ng.try_normalize().is_some()
}

impl TriPack {
    /// All lanes unused.
    const EMPTY: TriPack =
        TriPack { v0: [[f32::NAN; PACK]; 3], e1: [[0.0; PACK]; 3], e2: [[0.0; PACK]; 3], ng: [[0.0; PACK]; 3] };

    /// Stores `t` in `lane`; a triangle that is not [`is_live`] is stored as an unused lane.
    #[inline]
    fn set_lane(&mut self, lane: usize, t: &Triangle) {
        let live = is_live(t);
        let (e1, e2) = (t.v0 - t.v1, t.v2 - t.v0);
        let ng = e1.cross(e2);
        for axis in 0..3 {
            self.v0[axis][lane] = if live { t.v0[axis] } else { f32::NAN };
            self.e1[axis][lane] = if live { e1[axis] } else { 0.0 };
            self.e2[axis][lane] = if live { e2[axis] } else { 0.0 };
            self.ng[axis][lane] = if live { ng[axis] } else { 0.0 };
        }
    }
}

/// Half the surface area of the box `[lo, hi]`, 0 for an empty box.
#[inline]
fn half_area(lo: Vec3A, hi: Vec3A) -> f32 {
    let e = (hi - lo).max(Vec3A::ZERO);
    e.x * e.y + e.y * e.z + e.z * e.x
}

impl Node8 {
    /// Box of `lane` as `(lo, hi)`.
    #[inline]
    fn lane_box(&self, lane: usize) -> (Vec3A, Vec3A) {
        let b = &self.bounds;
        (Vec3A::new(b[0][lane], b[2][lane], b[4][lane]), Vec3A::new(b[1][lane], b[3][lane], b[5][lane]))
    }

    /// Union of the boxes of all lanes (empty lanes are `[+inf, -inf]` and drop out).
    #[inline]
    fn union(&self) -> (Vec3A, Vec3A) {
        let b = &self.bounds;
        let lo = |r: &[f32; WIDTH]| r.iter().copied().fold(f32::INFINITY, f32::min);
        let hi = |r: &[f32; WIDTH]| r.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        (Vec3A::new(lo(&b[0]), lo(&b[2]), lo(&b[4])), Vec3A::new(hi(&b[1]), hi(&b[3]), hi(&b[5])))
    }

    #[inline]
    fn set_lane_box(&mut self, lane: usize, lo: Vec3A, hi: Vec3A) {
        for axis in 0..3 {
            self.bounds[2 * axis][lane] = lo[axis];
            self.bounds[2 * axis + 1][lane] = hi[axis];
        }
    }
}

impl WideBvh {
    /// Moves the tree onto new vertex positions of the same triangles: `tris[slot]` is the
    /// triangle with id `slot` (the ids given to [`WideBvh::build`] index into `tris`).
    /// Rewrites every pack and recomputes every child box bottom-up; returns
    /// [`WideBvh::sah_cost`] of the result (computed in the same sweep).
    pub(crate) fn refit(&mut self, tris: &[Triangle]) -> f32 {
        let mut weighted = 0.0f64;
        for n in (0..self.nodes.len()).rev() {
            let mut node = self.nodes[n];
            for lane in 0..WIDTH {
                let c = node.children[lane];
                if c == EMPTY_CHILD {
                    continue;
                }
                let (lo, hi, cost) = if c & LEAF_BIT != 0 {
                    let (first, count) = leaf_packs(c);
                    let (mut lo, mut hi) = (Vec3A::INFINITY, Vec3A::NEG_INFINITY);
                    for k in first..first + count {
                        for (l, &slot) in self.pack_prims[k].iter().enumerate() {
                            if slot == u32::MAX {
                                continue;
                            }
                            let t = &tris[slot as usize];
                            self.packs[k].set_lane(l, t);
                            lo = lo.min(t.v0).min(t.v1).min(t.v2);
                            hi = hi.max(t.v0).max(t.v1).max(t.v2);
                        }
                    }
                    (lo, hi, C_PACK * count as f32)
                } else {
                    let (lo, hi) = self.nodes[c as usize].union();
                    (lo, hi, C_NODE)
                };
                node.set_lane_box(lane, lo, hi);
                weighted += f64::from(half_area(lo, hi) * cost);
            }
            self.nodes[n] = node;
        }
        let (lo, hi) = self.nodes[0].union();
        normalised_sah(weighted, half_area(lo, hi))
    }

    /// SAH cost of the tree (see the module docs): expected node and pack tests of a ray
    /// that hits the root box, in units of one test.
    pub(crate) fn sah_cost(&self) -> f32 {
        let mut weighted = 0.0f64;
        for node in &self.nodes {
            for lane in 0..WIDTH {
                let c = node.children[lane];
                if c == EMPTY_CHILD {
                    continue;
                }
                let (lo, hi) = node.lane_box(lane);
                let cost = if c & LEAF_BIT != 0 { C_PACK * leaf_packs(c).1 as f32 } else { C_NODE };
                weighted += f64::from(half_area(lo, hi) * cost);
            }
        }
        let (lo, hi) = self.nodes[0].union();
        normalised_sah(weighted, half_area(lo, hi))
    }
}

/// `C_NODE` for the root plus `weighted / root_area`; a flat root box (all triangles in one
/// axis-aligned plane or a point) has no meaningful ratio and counts only the root.
fn normalised_sah(weighted: f64, root_area: f32) -> f32 {
    if root_area > 0.0 && root_area.is_finite() {
        (f64::from(C_NODE) + weighted / f64::from(root_area)) as f32
    } else {
        C_NODE
    }
}

#[cfg(test)]
mod tests;
