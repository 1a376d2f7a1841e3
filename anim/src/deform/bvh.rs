//! A bounding volume hierarchy over triangle boxes, and its self-overlap and tree-tree
//! overlap traversals: the broad phase of the intersection check. A job builds each mesh's
//! tree once, over the rest pose, and refits it every frame ([`Bvh::refit`]).
//!
//! Build: the linear BVH of Lauterbach, Garland, Sengupta, Luebke & Manocha, "Fast BVH
//! Construction on GPUs" (Eurographics 2009): sort the boxes by the 30-bit Morton code of
//! their centres, then split each range where the highest differing code bit changes
//! (found by binary search, as in Karras, "Maximizing Parallelism in the Construction of
//! BVHs, Octrees, and k-d Trees", HPG 2012); ranges of equal codes split in the middle.
//! The sort is the only `O(n log n)` step and runs on rayon, and large ranges build their two
//! halves on rayon as separate node lists that are then spliced. Refitting keeps the shape
//! and recomputes the boxes bottom up in `O(n)`; for skinned meshes the rest pose's shape
//! stays good (patches of the surface stay compact as joints turn), and the sort, a rebuild's
//! main cost, is paid once per job.
//! We write this instead of using obvhs because the check needs a tree-against-itself
//! traversal (obvhs 0.4 offers box queries, which would visit every pair from both sides).
//!
//! Traversal: the classic simultaneous descent (e.g. Ericson, "Real-Time Collision
//! Detection", §6.3.2): `self(n) = self(left) + self(right) + cross(left, right)`, and
//! `cross(a, b)` descends the larger node while the boxes overlap. The top levels fork with
//! `rayon::join`; every candidate pair is visited exactly once, as `(i, j)` with `i` in the
//! first operand.

use glam::Vec3;
use rayon::prelude::*;

/// An axis-aligned box.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aabb {
    /// Smallest corner (componentwise minimum).
    pub min: Vec3,
    /// Largest corner (componentwise maximum).
    pub max: Vec3,
}

impl Aabb {
    /// The empty box: `min` at +infinity, `max` at -infinity, so any union replaces it.
    pub const EMPTY: Aabb = Aabb { min: Vec3::splat(f32::INFINITY), max: Vec3::splat(f32::NEG_INFINITY) };

    /// The tightest box around a triangle's corners.
    pub fn of_triangle(p: &[Vec3; 3]) -> Aabb {
        Aabb { min: p[0].min(p[1]).min(p[2]), max: p[0].max(p[1]).max(p[2]) }
    }

    /// The smallest box holding both boxes.
    #[inline]
    pub fn union(&self, o: &Aabb) -> Aabb {
        Aabb { min: self.min.min(o.min), max: self.max.max(o.max) }
    }

    /// Closed boxes overlap (touching counts, like the exact test that follows).
    #[inline]
    pub fn overlaps(&self, o: &Aabb) -> bool {
        self.min.cmple(o.max).all() && o.min.cmple(self.max).all()
    }

    fn half_area(&self) -> f32 {
        let d = (self.max - self.min).max(Vec3::ZERO);
        d.x * d.y + d.y * d.z + d.z * d.x
    }
}

/// Leaves hold at most this many primitives.
const LEAF: usize = 4;
/// Subtrees with fewer primitives than this are traversed on one thread.
const PARALLEL_CUTOFF: u32 = 2048;

#[derive(Debug, Clone, Copy)]
struct Node {
    aabb: Aabb,
    /// Leaf: first primitive in `Bvh::prims`; inner: index of the left child (right = +1).
    first: u32,
    /// Leaf: number of primitives; inner: 0.
    count: u32,
    /// Primitives below this node.
    size: u32,
}

/// A BVH over a list of boxes (primitive `i` is box `i`).
#[derive(Debug, Clone)]
pub struct Bvh {
    nodes: Vec<Node>,
    prims: Vec<u32>,
    boxes: Vec<Aabb>,
}

/// Spreads the low 10 bits of `v` to every third bit.
fn expand_bits(mut v: u32) -> u32 {
    v &= 0x3ff;
    v = (v | (v << 16)) & 0x030000FF;
    v = (v | (v << 8)) & 0x0300F00F;
    v = (v | (v << 4)) & 0x030C30C3;
    v = (v | (v << 2)) & 0x09249249;
    v
}

impl Bvh {
    /// Builds the tree. Boxes with non-finite corners are left out (they overlap nothing).
    pub fn build(boxes: Vec<Aabb>) -> Bvh {
        let finite: Vec<u32> = (0..boxes.len() as u32)
            .filter(|&i| boxes[i as usize].min.is_finite() && boxes[i as usize].max.is_finite())
            .collect();
        let mut bvh = Bvh { nodes: Vec::new(), prims: Vec::new(), boxes };
        if finite.is_empty() {
            return bvh;
        }
        let centre = |i: u32| (bvh.boxes[i as usize].min + bvh.boxes[i as usize].max) * 0.5;
        let (lo, hi) = finite.iter().fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(lo, hi), &i| {
            let c = centre(i);
            (lo.min(c), hi.max(c))
        });
        let scale = (hi - lo).max(Vec3::splat(f32::MIN_POSITIVE)).recip() * 1023.0;
        let mut keyed: Vec<(u32, u32)> = finite
            .par_iter()
            .map(|&i| {
                let q = ((centre(i) - lo) * scale).clamp(Vec3::ZERO, Vec3::splat(1023.0)).as_uvec3();
                ((expand_bits(q.x) << 2) | (expand_bits(q.y) << 1) | expand_bits(q.z), i)
            })
            .collect();
        keyed.par_sort_unstable();
        let codes: Vec<u32> = keyed.iter().map(|k| k.0).collect();
        bvh.prims = keyed.iter().map(|k| k.1).collect();
        bvh.nodes = Self::build_range(&bvh.prims, &bvh.boxes, 0, bvh.prims.len(), &codes);
        bvh
    }

    /// Builds a tree over every primitive, non-finite boxes included (placed at the
    /// corner of the finite centres' bounds), for [`Bvh::refit`]: the tree of a mesh's rest
    /// pose, whose boxes are replaced each frame.
    pub fn build_refittable(boxes: Vec<Aabb>) -> Bvh {
        let centre = |b: &Aabb| (b.min + b.max) * 0.5;
        let finite = |b: &Aabb| b.min.is_finite() && b.max.is_finite();
        let lo = boxes.iter().filter(|b| finite(b)).map(centre).fold(Vec3::INFINITY, Vec3::min);
        let lo = if lo.is_finite() { lo } else { Vec3::ZERO };
        let placed: Vec<Aabb> = boxes.iter().map(|b| if finite(b) { *b } else { Aabb { min: lo, max: lo } }).collect();
        let mut bvh = Bvh::build(placed);
        bvh.refit(boxes);
        bvh
    }

    /// Replaces the primitives' boxes (same count, same order) and recomputes every node's
    /// box, keeping the tree's shape: `O(n)` instead of a rebuild's sort. Pairs found are
    /// the same whatever the shape (every overlapping pair is visited once); a shape built for
    /// other positions only makes the traversal visit more nodes. Primitives left out when
    /// the tree was built stay out.
    pub fn refit(&mut self, boxes: Vec<Aabb>) {
        assert_eq!(boxes.len(), self.boxes.len(), "refit with a different number of boxes");
        self.boxes = boxes;
        // Children always come after their parent (both build orders push them later), so
        // one backward sweep sees the children's new boxes before the parent's.
        for n in (0..self.nodes.len()).rev() {
            let node = self.nodes[n];
            let aabb = if node.count > 0 {
                self.leaf(&node).iter().fold(Aabb::EMPTY, |a, &p| a.union(&self.boxes[p as usize]))
            } else {
                self.nodes[node.first as usize].aabb.union(&self.nodes[node.first as usize + 1].aabb)
            };
            self.nodes[n].aabb = aabb;
        }
    }

    /// Builds the subtree over `prims[lo..hi]` as its own node list, root first and child
    /// pointers relative to that list. Ranges of at least [`PARALLEL_CUTOFF`] primitives
    /// build their halves on two threads and splice them: the layout
    /// `[root, left root, right root, rest of left, rest of right]` keeps siblings adjacent.
    fn build_range(prims: &[u32], boxes: &[Aabb], lo: usize, hi: usize, codes: &[u32]) -> Vec<Node> {
        if hi - lo <= LEAF {
            let aabb = prims[lo..hi].iter().fold(Aabb::EMPTY, |a, &p| a.union(&boxes[p as usize]));
            return vec![Node { aabb, first: lo as u32, count: (hi - lo) as u32, size: (hi - lo) as u32 }];
        }
        let (a, b) = (codes[lo], codes[hi - 1]);
        let split = if a == b {
            (lo + hi) / 2
        } else {
            let bit = 31 - (a ^ b).leading_zeros();
            // First index in the range whose code has `bit` set (codes share the higher bits).
            lo + codes[lo..hi].partition_point(|c| c & (1 << bit) == 0)
        };
        if hi - lo < PARALLEL_CUTOFF as usize {
            let mut nodes = Vec::with_capacity(2 * (hi - lo) / LEAF + 2);
            nodes.push(Node { aabb: Aabb::EMPTY, first: 0, count: 0, size: 0 });
            Self::build_into(&mut nodes, 0, prims, boxes, lo, hi, codes);
            return nodes;
        }
        let (l, r) = rayon::join(
            || Self::build_range(prims, boxes, lo, split, codes),
            || Self::build_range(prims, boxes, split, hi, codes),
        );
        let mut nodes = Vec::with_capacity(1 + l.len() + r.len());
        let aabb = l[0].aabb.union(&r[0].aabb);
        nodes.push(Node { aabb, first: 1, count: 0, size: (hi - lo) as u32 });
        // Old index k of `l` moves to 1 (k = 0) or k + 2; of `r` to 2 or k + |l| + 1.
        // Inner nodes' child pointers are never 0 (the root), so all of them shift.
        let shift = |n: &Node, off: u32| -> Node { if n.count > 0 { *n } else { Node { first: n.first + off, ..*n } } };
        let ll = l.len() as u32;
        nodes.push(shift(&l[0], 2));
        nodes.push(shift(&r[0], ll + 1));
        nodes.extend(l[1..].iter().map(|n| shift(n, 2)));
        nodes.extend(r[1..].iter().map(|n| shift(n, ll + 1)));
        nodes
    }

    fn build_into(
        nodes: &mut Vec<Node>,
        node: usize,
        prims: &[u32],
        boxes: &[Aabb],
        lo: usize,
        hi: usize,
        codes: &[u32],
    ) {
        if hi - lo <= LEAF {
            let aabb = prims[lo..hi].iter().fold(Aabb::EMPTY, |a, &p| a.union(&boxes[p as usize]));
            nodes[node] = Node { aabb, first: lo as u32, count: (hi - lo) as u32, size: (hi - lo) as u32 };
            return;
        }
        let (a, b) = (codes[lo], codes[hi - 1]);
        let split = if a == b {
            (lo + hi) / 2
        } else {
            let bit = 31 - (a ^ b).leading_zeros();
            lo + codes[lo..hi].partition_point(|c| c & (1 << bit) == 0)
        };
        let left = nodes.len();
        nodes.push(Node { aabb: Aabb::EMPTY, first: 0, count: 0, size: 0 });
        nodes.push(Node { aabb: Aabb::EMPTY, first: 0, count: 0, size: 0 });
        Self::build_into(nodes, left, prims, boxes, lo, split, codes);
        Self::build_into(nodes, left + 1, prims, boxes, split, hi, codes);
        let aabb = nodes[left].aabb.union(&nodes[left + 1].aabb);
        nodes[node] = Node { aabb, first: left as u32, count: 0, size: (hi - lo) as u32 };
    }

    /// Number of primitives (boxes) the tree was built over, left-out ones included.
    pub fn len(&self) -> usize {
        self.boxes.len()
    }

    /// Whether the tree has no nodes (built over no boxes).
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    fn leaf(&self, n: &Node) -> &[u32] {
        &self.prims[n.first as usize..(n.first + n.count) as usize]
    }

    /// Every pair `(i, j)`, `i < j`, of overlapping boxes for which `test(i, j)` holds.
    pub fn self_pairs<F: Fn(u32, u32) -> bool + Sync>(&self, test: &F) -> Vec<(u32, u32)> {
        if self.nodes.is_empty() {
            return Vec::new();
        }
        let mut out = Vec::new();
        self.self_node(0, test, &mut out);
        for p in &mut out {
            if p.0 > p.1 {
                *p = (p.1, p.0);
            }
        }
        out.sort_unstable();
        out
    }

    /// Appends the pairs below node `n` to `out`. Results are collected into one vector per
    /// sequential subtree (forks get their own and are appended), not one per node.
    fn self_node<F: Fn(u32, u32) -> bool + Sync>(&self, n: usize, test: &F, out: &mut Vec<(u32, u32)>) {
        let node = &self.nodes[n];
        if node.count > 0 {
            let prims = self.leaf(node);
            for (k, &i) in prims.iter().enumerate() {
                let bi = &self.boxes[i as usize];
                for &j in &prims[k + 1..] {
                    if bi.overlaps(&self.boxes[j as usize]) && test(i, j) {
                        out.push((i, j));
                    }
                }
            }
            return;
        }
        let (l, r) = (node.first as usize, node.first as usize + 1);
        if node.size >= PARALLEL_CUTOFF {
            let (a, (b, c)) = rayon::join(
                || self.collect(|o| self.self_node(l, test, o)),
                || {
                    rayon::join(
                        || self.collect(|o| self.self_node(r, test, o)),
                        || self.collect(|o| self.cross(self, l, r, test, o)),
                    )
                },
            );
            out.extend(a);
            out.extend(b);
            out.extend(c);
        } else {
            self.self_node(l, test, out);
            self.self_node(r, test, out);
            self.cross(self, l, r, test, out);
        }
    }

    fn collect(&self, f: impl FnOnce(&mut Vec<(u32, u32)>)) -> Vec<(u32, u32)> {
        let mut v = Vec::new();
        f(&mut v);
        v
    }

    /// Every pair `(i, j)`, `i` a box of `self` and `j` of `other`, that overlaps and passes
    /// `test`.
    pub fn pairs_with<F: Fn(u32, u32) -> bool + Sync>(&self, other: &Bvh, test: &F) -> Vec<(u32, u32)> {
        if self.nodes.is_empty() || other.nodes.is_empty() {
            return Vec::new();
        }
        let mut out = Vec::new();
        self.cross(other, 0, 0, test, &mut out);
        out.sort_unstable();
        out
    }

    fn cross<F: Fn(u32, u32) -> bool + Sync>(
        &self,
        other: &Bvh,
        a: usize,
        b: usize,
        test: &F,
        out: &mut Vec<(u32, u32)>,
    ) {
        let (na, nb) = (&self.nodes[a], &other.nodes[b]);
        if !na.aabb.overlaps(&nb.aabb) {
            return;
        }
        if na.count > 0 && nb.count > 0 {
            let lb = other.leaf(nb);
            for &i in self.leaf(na) {
                let bi = &self.boxes[i as usize];
                if !bi.overlaps(&nb.aabb) {
                    continue;
                }
                for &j in lb {
                    if bi.overlaps(&other.boxes[j as usize]) && test(i, j) {
                        out.push((i, j));
                    }
                }
            }
            return;
        }
        let descend_a = nb.count > 0 || (na.count == 0 && na.aabb.half_area() >= nb.aabb.half_area());
        let ((a1, b1), (a2, b2)) = if descend_a {
            let l = na.first as usize;
            ((l, b), (l + 1, b))
        } else {
            let l = nb.first as usize;
            ((a, l), (a, l + 1))
        };
        if na.size + nb.size >= PARALLEL_CUTOFF {
            let (x, y) = rayon::join(
                || self.collect(|o| self.cross(other, a1, b1, test, o)),
                || self.collect(|o| self.cross(other, a2, b2, test, o)),
            );
            out.extend(x);
            out.extend(y);
        } else {
            self.cross(other, a1, b1, test, out);
            self.cross(other, a2, b2, test, out);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn boxes(n: usize) -> Vec<Aabb> {
        // A jittered line of unit boxes: box i overlaps i-1 and i+1 only.
        (0..n)
            .map(|i| {
                let x = i as f32 * 0.9 + ((i * 7919) % 13) as f32 * 0.001;
                Aabb { min: Vec3::new(x, 0.0, 0.0), max: Vec3::new(x + 1.0, 1.0, 1.0) }
            })
            .collect()
    }

    #[test]
    fn self_pairs_match_brute_force() {
        let b = boxes(3000);
        let bvh = Bvh::build(b.clone());
        let got = bvh.self_pairs(&|_, _| true);
        let mut want = Vec::new();
        for i in 0..b.len() {
            for j in i + 1..b.len() {
                if b[i].overlaps(&b[j]) {
                    want.push((i as u32, j as u32));
                }
            }
        }
        assert_eq!(got, want);
        let filtered = bvh.self_pairs(&|i, j| (i + j) % 3 == 0);
        assert_eq!(filtered.len(), want.iter().filter(|p| (p.0 + p.1) % 3 == 0).count());
    }

    #[test]
    fn tree_against_tree() {
        let a = boxes(500);
        let b: Vec<Aabb> = boxes(200)
            .iter()
            .map(|x| Aabb { min: x.min + Vec3::new(100.5, 0.5, 0.0), max: x.max + Vec3::new(100.5, 0.5, 0.0) })
            .collect();
        let got = Bvh::build(a.clone()).pairs_with(&Bvh::build(b.clone()), &|_, _| true);
        let mut want = Vec::new();
        for (i, x) in a.iter().enumerate() {
            for (j, y) in b.iter().enumerate() {
                if x.overlaps(y) {
                    want.push((i as u32, j as u32));
                }
            }
        }
        assert!(!want.is_empty());
        assert_eq!(got, want);
        assert!(Bvh::build(Vec::new()).self_pairs(&|_, _| true).is_empty());
    }
}
