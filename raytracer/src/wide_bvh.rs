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
//! Build: obvhs' PLOC (Meister & Bittner 2018) + reinsertion (Meister et al. 2021) + SAH leaf
//! collapse gives a good binary tree; each inner node of the wide tree then takes the children
//! of the binary node and repeatedly replaces the inner child with the largest surface area by
//! its two children until there are 8 or only leaves remain (the greedy "open the largest
//! node" collapse of Wald, Benthin & Boulos 2008 "Getting Rid of Packets"). The collapse is
//! serial and deterministic, and the binary build is thread-count independent (see `accel`),
//! so the wide tree is too.

use std::time::Duration;

use obvhs::{BvhBuildParams, bvh2::builder::build_bvh2_from_tris, triangle::Triangle};

/// Children per node.
pub(crate) const WIDTH: usize = 8;
/// Triangles per leaf pack.
pub(crate) const PACK: usize = 4;
/// Set in a child reference when it names a leaf.
pub(crate) const LEAF_BIT: u32 = 1 << 31;
/// Bits of a leaf reference holding its first pack index.
const PACK_INDEX_BITS: u32 = 28;
/// Most packs a leaf may have (the 3 bits above the pack index store `count - 1`).
const MAX_LEAF_PACKS: usize = 8;
/// Reference stored in unused child lanes (their boxes are empty, so they are never entered).
pub(crate) const EMPTY_CHILD: u32 = u32::MAX;

/// Largest triangle count per binary leaf asked of obvhs' leaf collapse.
const MAX_PRIMS_PER_LEAF: u32 = PACK as u32;

/// One node: the boxes of up to 8 children, SoA. `bounds[2 * axis]` holds the lower and
/// `bounds[2 * axis + 1]` the upper bound of every child along `axis`. Empty lanes have the
/// box `[+inf, -inf]`, which no ray enters.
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
    /// Index in the build input of each lane's triangle, per pack (`u32::MAX` in unused lanes).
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
    /// Builds the tree over `tris` (non-empty, non-degenerate). `Err` names a size limit.
    pub(crate) fn build(tris: &[Triangle]) -> Result<WideBvh, String> {
        let params = BvhBuildParams { max_prims_per_leaf: MAX_PRIMS_PER_LEAF, ..BvhBuildParams::medium_build() };
        let bvh2 = build_bvh2_from_tris(tris, params, &mut Duration::default());
        let b2 = &bvh2.nodes;
        let mut nodes = vec![Node8::EMPTY];
        let mut packs: Vec<TriPack> = Vec::with_capacity(tris.len().div_ceil(PACK) + 16);
        let mut pack_prims: Vec<[u32; PACK]> = Vec::with_capacity(packs.capacity());
        // Work list of (binary node, wide node to fill, depth).
        let mut work = vec![(0usize, 0usize, 1usize)];
        let mut max_depth = 1;
        while let Some((src, dst, depth)) = work.pop() {
            max_depth = max_depth.max(depth);
            // Children of the new wide node: open the largest inner child until 8 (a root
            // that is itself a leaf becomes the single child of the root).
            let mut kids: Vec<usize> = if b2[src].prim_count > 0 {
                vec![src]
            } else {
                vec![b2[src].first_index as usize, b2[src].first_index as usize + 1]
            };
            while kids.len() < WIDTH {
                let best = kids
                    .iter()
                    .enumerate()
                    .filter(|&(_, &k)| b2[k].prim_count == 0)
                    .max_by(|a, b| b2[*a.1].aabb.half_area().total_cmp(&b2[*b.1].aabb.half_area()))
                    .map(|(i, _)| i);
                let Some(i) = best else { break };
                let k = kids.swap_remove(i);
                kids.push(b2[k].first_index as usize);
                kids.push(b2[k].first_index as usize + 1);
            }
            let mut node = Node8::EMPTY;
            for (lane, &k) in kids.iter().enumerate() {
                let n = &b2[k];
                for axis in 0..3 {
                    node.bounds[2 * axis][lane] = n.aabb.min[axis];
                    node.bounds[2 * axis + 1][lane] = n.aabb.max[axis];
                }
                node.children[lane] = if n.prim_count > 0 {
                    let ids = &bvh2.primitive_indices[n.first_index as usize..(n.first_index + n.prim_count) as usize];
                    leaf_ref(ids, tris, &mut packs, &mut pack_prims)?
                } else {
                    let index = nodes.len();
                    if index as u32 >= LEAF_BIT {
                        return Err("too many BVH nodes".into());
                    }
                    nodes.push(Node8::EMPTY);
                    work.push((k, index, depth + 1));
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
    packs: &mut Vec<TriPack>,
    pack_prims: &mut Vec<[u32; PACK]>,
) -> Result<u32, String> {
    let first = packs.len();
    let count = ids.len().div_ceil(PACK);
    if count == 0 || count > MAX_LEAF_PACKS {
        return Err(format!("BVH leaf with {} triangles", ids.len()));
    }
    if first + count >= 1 << PACK_INDEX_BITS {
        return Err("too many triangles for the BVH leaf encoding".into());
    }
    for chunk in ids.chunks(PACK) {
        let mut p =
            TriPack { v0: [[f32::NAN; PACK]; 3], e1: [[0.0; PACK]; 3], e2: [[0.0; PACK]; 3], ng: [[0.0; PACK]; 3] };
        let mut prim = [u32::MAX; PACK];
        for (lane, &id) in chunk.iter().enumerate() {
            let t = &tris[id as usize];
            let (e1, e2) = (t.v0 - t.v1, t.v2 - t.v0);
            let ng = e1.cross(e2);
            for axis in 0..3 {
                p.v0[axis][lane] = t.v0[axis];
                p.e1[axis][lane] = e1[axis];
                p.e2[axis][lane] = e2[axis];
                p.ng[axis][lane] = ng[axis];
            }
            prim[lane] = id;
        }
        packs.push(p);
        pack_prims.push(prim);
    }
    Ok(LEAF_BIT | ((count as u32 - 1) << PACK_INDEX_BITS) | first as u32)
}

#[cfg(test)]
mod tests {
    use glam::Vec3A;

    use super::*;

    fn grid(n: usize) -> Vec<Triangle> {
        let mut tris = Vec::new();
        for i in 0..n {
            for j in 0..n {
                let (x, z) = (i as f32, j as f32);
                let v = |dx: f32, dz: f32| Vec3A::new(x + dx, (x * 0.3).sin() * (z * 0.2).cos(), z + dz);
                tris.push(Triangle { v0: v(0.0, 0.0), v1: v(1.0, 0.0), v2: v(1.0, 1.0) });
                tris.push(Triangle { v0: v(0.0, 0.0), v1: v(1.0, 1.0), v2: v(0.0, 1.0) });
            }
        }
        tris
    }

    #[test]
    fn every_triangle_is_in_exactly_one_lane_and_inside_its_boxes() {
        for n in [1, 3, 40] {
            let tris = grid(n);
            let bvh = WideBvh::build(&tris).unwrap();
            let mut seen = vec![0u32; tris.len()];
            // Walk the tree, checking each child box contains everything below it.
            let mut stack = vec![(0u32, [Vec3A::splat(f32::NEG_INFINITY), Vec3A::splat(f32::INFINITY)])];
            while let Some((node, [plo, phi])) = stack.pop() {
                let nd = &bvh.nodes[node as usize];
                for lane in 0..WIDTH {
                    let c = nd.children[lane];
                    if c == EMPTY_CHILD {
                        assert!(nd.bounds[0][lane] > nd.bounds[1][lane]);
                        continue;
                    }
                    let lo = Vec3A::new(nd.bounds[0][lane], nd.bounds[2][lane], nd.bounds[4][lane]);
                    let hi = Vec3A::new(nd.bounds[1][lane], nd.bounds[3][lane], nd.bounds[5][lane]);
                    assert!(lo.cmpge(plo).all() && hi.cmple(phi).all());
                    if c & LEAF_BIT != 0 {
                        let (first, count) = leaf_packs(c);
                        for (p, prim) in bvh.packs[first..first + count].iter().zip(&bvh.pack_prims[first..]) {
                            for (l, &id) in prim.iter().enumerate() {
                                if id == u32::MAX {
                                    assert!(p.v0[0][l].is_nan());
                                    continue;
                                }
                                seen[id as usize] += 1;
                                let t = &tris[id as usize];
                                for v in [t.v0, t.v1, t.v2] {
                                    assert!(v.cmpge(lo).all() && v.cmple(hi).all());
                                }
                            }
                        }
                    } else {
                        stack.push((c, [lo, hi]));
                    }
                }
            }
            assert!(seen.iter().all(|&s| s == 1), "n = {n}");
            assert!(bvh.max_stack >= 8);
        }
    }
}
