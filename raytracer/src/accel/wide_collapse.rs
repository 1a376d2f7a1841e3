//! Which binary nodes become the children, inner nodes and leaves of the 8-wide tree: the
//! SAH-optimal collapse of Ylitie, Karras & Laine 2017 ("Efficient Incoherent Ray Traversal on
//! GPUs Through Compressed Wide BVHs", §3.1), by dynamic programming over the binary tree.
//!
//! For a binary node `n` with surface area `A(n)` and `p(n)` triangles, let `C(n, i)` be the
//! least SAH cost (in the units of `wide_bvh`: area-weighted node and pack tests) of `n`'s
//! subtree spread over at most `i` children of a wide node:
//!
//! * `C_leaf(n) = A(n) * C_PACK * ceil(p(n) / 4)` when `p(n) <= MAX_LEAF_TRIANGLES`, else
//!   infinite: all its triangles in one leaf of 4-triangle packs;
//! * `C_inner(n) = A(n) * C_NODE + D(n, 8)`: a wide node of its own, whose up to 8 children
//!   are spread over `n`'s two binary children;
//! * `D(n, i) = min over 1 <= k < i of C(left, k) + C(right, i - k)`;
//! * `C(n, 1) = min(C_leaf(n), C_inner(n))` and `C(n, i) = min(C(n, 1), D(n, i))`.
//!
//! The root is always a wide node (its children are `D(root, 8)`'s). The binary tree comes
//! from obvhs with one triangle per leaf, so leaf sizes are the collapse's choice: small
//! sibling leaves merge into full packs, and a subtree is opened only where the extra node
//! test pays for itself. The greedy collapse this replaced ("open the child with the largest
//! area until there are 8") kept obvhs' leaves of 1-4 triangles and filled, on a
//! 81,920-triangle icosphere, 4.35 of 8 lanes per node and 3.13 of 4 per pack.
//!
//! Everything is a pure function of the binary tree (ties go to the smaller `k` and to a
//! single child), so the wide tree stays thread-count independent.

use obvhs::bvh2::Bvh2;

use super::wide_layout::{C_NODE, C_PACK, PACK, WIDTH};

/// Largest leaf the collapse may make (four packs). Larger leaves would rarely win on SAH,
/// and this bounds the work of one leaf visit.
pub(crate) const MAX_LEAF_TRIANGLES: u32 = 4 * PACK as u32;

/// A child of a planned wide node: binary node `node`'s subtree, as a leaf or as a wide node.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct PlannedChild {
    /// Index into the binary tree's nodes.
    pub(crate) node: usize,
    /// `true`: every triangle below `node` goes into one leaf; `false`: `node` becomes a wide
    /// node whose children [`Collapse::children`] gives.
    pub(crate) leaf: bool,
}

/// The solved dynamic programme over one binary tree.
pub(crate) struct Collapse<'a> {
    bvh2: &'a Bvh2,
    /// Per binary node: `C(n, i)` for `i = 1..=8` at index `i - 1`.
    cost: Vec<[f32; WIDTH]>,
    /// Per binary node and `i >= 2`: the `k` of `D(n, i)`'s minimum, or 0 when `C(n, i)` keeps
    /// the whole subtree as one child; at `i = 1` the `k` of `D(n, 8)` (`n`'s own wide node).
    split: Vec<[u8; WIDTH]>,
    /// Per binary node: `C(n, 1)` is a leaf (rather than a wide node).
    leaf: Vec<bool>,
}

impl<'a> Collapse<'a> {
    /// Solves the programme bottom-up over `bvh2` (at least one node).
    pub(crate) fn solve(bvh2: &'a Bvh2) -> Collapse<'a> {
        let nodes = &bvh2.nodes;
        let n = nodes.len();
        let mut c =
            Collapse { bvh2, cost: vec![[f32::INFINITY; WIDTH]; n], split: vec![[0; WIDTH]; n], leaf: vec![false; n] };
        let mut prims = vec![0u32; n];
        for index in post_order(bvh2) {
            let node = &nodes[index];
            let area = node.aabb.half_area();
            let leaf_cost = |p: u32| {
                if p <= MAX_LEAF_TRIANGLES { area * C_PACK * p.div_ceil(PACK as u32) as f32 } else { f32::INFINITY }
            };
            if node.prim_count > 0 {
                // A binary leaf: only a leaf (obvhs was asked for one triangle per leaf, so it
                // always fits).
                prims[index] = node.prim_count;
                c.leaf[index] = true;
                c.cost[index] = [leaf_cost(node.prim_count); WIDTH];
                continue;
            }
            let (l, r) = (node.first_index as usize, node.first_index as usize + 1);
            prims[index] = prims[l] + prims[r];
            // D(n, i) for i = 2..=8 and its best k.
            let mut dist = [f32::INFINITY; WIDTH];
            let mut best_k = [0u8; WIDTH];
            for i in 2..=WIDTH {
                for k in 1..i {
                    let v = c.cost[l][k - 1] + c.cost[r][i - k - 1];
                    if v < dist[i - 1] {
                        dist[i - 1] = v;
                        best_k[i - 1] = k as u8;
                    }
                }
            }
            let inner = area * C_NODE + dist[WIDTH - 1];
            let as_leaf = leaf_cost(prims[index]);
            let single = if as_leaf <= inner { as_leaf } else { inner };
            c.leaf[index] = as_leaf <= inner;
            let mut cost = [single; WIDTH];
            // `split[n][0]` (unused otherwise: `C(n, 1)` never splits) keeps the `k` of
            // `D(n, 8)`, the split of `n`'s own wide node, even where one child is cheaper.
            let mut split = [0u8; WIDTH];
            split[0] = best_k[WIDTH - 1];
            for i in 2..=WIDTH {
                if dist[i - 1] < single {
                    cost[i - 1] = dist[i - 1];
                    split[i - 1] = best_k[i - 1];
                }
            }
            c.cost[index] = cost;
            c.split[index] = split;
        }
        c
    }

    /// The children of the wide node made from binary node `node` (the root, or a child
    /// planned with `leaf == false`): at most 8, in left-to-right order of the binary tree.
    pub(crate) fn children(&self, node: usize) -> Vec<PlannedChild> {
        let b = &self.bvh2.nodes[node];
        let mut out = Vec::with_capacity(WIDTH);
        if b.prim_count > 0 {
            // A root that is itself a binary leaf: the single child of the root.
            out.push(PlannedChild { node, leaf: true });
            return out;
        }
        let k = self.split[node][0] as usize;
        let (l, r) = (b.first_index as usize, b.first_index as usize + 1);
        self.roots(l, k, &mut out);
        self.roots(r, WIDTH - k, &mut out);
        out
    }

    /// Appends the at most `i` children that `C(node, i)` spreads `node`'s subtree over.
    fn roots(&self, node: usize, i: usize, out: &mut Vec<PlannedChild>) {
        let k = if i > 1 { self.split[node][i - 1] as usize } else { 0 };
        if k == 0 {
            out.push(PlannedChild { node, leaf: self.leaf[node] });
            return;
        }
        let b = &self.bvh2.nodes[node];
        self.roots(b.first_index as usize, k, out);
        self.roots(b.first_index as usize + 1, i - k, out);
    }

    /// The input triangle indices below binary node `node`, left to right.
    pub(crate) fn triangles(&self, node: usize, out: &mut Vec<u32>) {
        let mut stack = vec![node];
        while let Some(n) = stack.pop() {
            let b = &self.bvh2.nodes[n];
            if b.prim_count > 0 {
                let range = b.first_index as usize..(b.first_index + b.prim_count) as usize;
                out.extend_from_slice(&self.bvh2.primitive_indices[range]);
            } else {
                // Right pushed first so the left subtree comes out first.
                stack.push(b.first_index as usize + 1);
                stack.push(b.first_index as usize);
            }
        }
    }

    /// SAH cost of the planned tree: `C_NODE` for the root plus the children's costs over
    /// the root's area (what `WideBvh::sah_cost` measures on the result).
    #[cfg(test)]
    pub(crate) fn sah_cost(&self) -> f32 {
        let root = &self.bvh2.nodes[0];
        let sum: f32 = self.children(0).iter().map(|c| self.cost[c.node][0]).sum();
        C_NODE + sum / root.aabb.half_area()
    }
}

/// The binary nodes children first (an explicit stack: trees can be deep).
fn post_order(bvh2: &Bvh2) -> Vec<usize> {
    let mut order = Vec::with_capacity(bvh2.nodes.len());
    let mut stack = vec![(0usize, false)];
    while let Some((n, expanded)) = stack.pop() {
        let b = &bvh2.nodes[n];
        if expanded || b.prim_count > 0 {
            order.push(n);
        } else {
            stack.push((n, true));
            stack.push((b.first_index as usize + 1, false));
            stack.push((b.first_index as usize, false));
        }
    }
    order
}

#[cfg(test)]
pub(super) mod tests;
