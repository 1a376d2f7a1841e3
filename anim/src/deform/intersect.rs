//! Interpenetration: triangle pairs of a skinned mesh that cross each other, pairs across
//! two meshes, and faces below a ground plane.
//!
//! Broad phase [`Bvh`], narrow phase the exact test of [`tritri`](super::tritri). Which
//! triangles are *adjacent* is decided on welded vertices: glTF meshes split vertices along
//! UV and normal seams, so two triangles that meet along a seam share positions but not
//! indices. [`Welding`] merges vertices whose bind-pose positions are bit-identical; it is
//! computed once per mesh. Adjacent pairs count only when they meet away from what they
//! share (see [`adjacent_pair_intersects`](super::tritri::adjacent_pair_intersects)).

use std::collections::HashMap;

use glam::Vec3;
use rayon::prelude::*;

use super::bvh::{Aabb, Bvh};
use super::segment::intersection_length;
use super::tritri::{Plane, adjacent_pair_intersects_with, is_degenerate, triangles_intersect_with};

/// Vertex -> welded vertex id (vertices at the same bind position share an id).
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Welding {
    /// Welded id of each vertex, by vertex index.
    pub ids: Vec<u32>,
    /// Number of distinct ids.
    pub unique: usize,
}

impl Welding {
    /// Welds exactly coincident positions (`-0.0` and `0.0` are the same).
    pub fn new(positions: &[Vec3]) -> Welding {
        let mut map: HashMap<[u32; 3], u32> = HashMap::with_capacity(positions.len());
        let ids = positions
            .iter()
            .map(|p| {
                let key = (*p + Vec3::ZERO).to_array().map(f32::to_bits);
                let next = map.len() as u32;
                *map.entry(key).or_insert(next)
            })
            .collect();
        Welding { ids, unique: map.len() }
    }

    /// The triangles with welded vertex ids.
    pub fn triangles(&self, indices: &[[u32; 3]]) -> Vec<[u32; 3]> {
        indices.iter().map(|t| t.map(|v| self.ids[v as usize])).collect()
    }
}

fn triangle(positions: &[Vec3], t: &[u32; 3]) -> [Vec3; 3] {
    t.map(|v| positions[v as usize])
}

/// Boxes of the triangles (corners and planes as in [`MeshBvh`]); degenerate (zero-area) or
/// non-finite triangles get an empty box, so they take part in nothing.
fn boxes(tris: &[([Vec3; 3], Plane)]) -> Vec<Aabb> {
    tris.par_iter()
        .map(
            |(p, _)| {
                if p.iter().all(|v| v.is_finite()) && !is_degenerate(p) { Aabb::of_triangle(p) } else { Aabb::EMPTY }
            },
        )
        .collect()
}

/// A BVH over a mesh's triangles in one pose (the rest pose), kept for the whole job and
/// refit to each frame's positions by [`MeshBvh::refit`]: the tree's shape is computed once
/// (the Morton sort and the splits), a frame only recomputes its boxes, bottom up.
///
/// Refitting finds the same pairs as rebuilding (the traversal visits every overlapping box
/// pair whatever the shape); a shape made for another pose can only cost more node visits.
/// Skinned meshes keep their surface patches compact as joints turn, so the rest pose's tree
/// stays good: on the issue-16 tube (100k triangles) bent 150 degrees, the self traversal of
/// the refit rest tree took 8 ms of one core against 12 ms for a tree rebuilt on the bent pose.
#[derive(Debug, Clone)]
pub struct RestTree {
    bvh: Bvh,
}

impl RestTree {
    /// The tree over `indices` at `positions` (every triangle, degenerate ones included: they
    /// may open up in another pose).
    pub fn new(positions: &[Vec3], indices: &[[u32; 3]]) -> RestTree {
        let boxes: Vec<Aabb> = indices.par_iter().map(|t| Aabb::of_triangle(&triangle(positions, t))).collect();
        RestTree { bvh: Bvh::build_refittable(boxes) }
    }

    /// Number of triangles the tree was built over.
    pub fn len(&self) -> usize {
        self.bvh.len()
    }

    /// Whether the tree was built over no triangles.
    pub fn is_empty(&self) -> bool {
        self.bvh.len() == 0
    }
}

/// A mesh's triangles with their BVH for one frame (built, or a [`RestTree`] refit), used for the self test and
/// against every other mesh.
pub struct MeshBvh<'a> {
    /// The triangles' vertex positions (this frame's skinned positions).
    pub positions: &'a [Vec3],
    /// Triangles as vertex index triples into `positions`.
    pub indices: &'a [[u32; 3]],
    bvh: Bvh,
    /// Per triangle: its corners and its plane, contiguous for the pair tests.
    tris: Vec<([Vec3; 3], Plane)>,
}

impl<'a> MeshBvh<'a> {
    /// Builds the BVH and the per-triangle planes over `indices` (on rayon).
    pub fn new(positions: &'a [Vec3], indices: &'a [[u32; 3]]) -> MeshBvh<'a> {
        let tris = Self::triangles(positions, indices);
        MeshBvh { positions, indices, bvh: Bvh::build(boxes(&tris)), tris }
    }

    /// Like [`MeshBvh::new`], with the BVH's shape taken from `tree` (the mesh's rest pose)
    /// and only its boxes recomputed: the per-frame path of a job. The pairs found are the
    /// same as [`MeshBvh::new`]'s. A tree over another number of triangles (not this mesh's)
    /// is not used: the BVH is then built from scratch.
    pub fn refit(tree: &RestTree, positions: &'a [Vec3], indices: &'a [[u32; 3]]) -> MeshBvh<'a> {
        if tree.len() != indices.len() {
            return MeshBvh::new(positions, indices);
        }
        let tris = Self::triangles(positions, indices);
        let mut bvh = tree.bvh.clone();
        bvh.refit(boxes(&tris));
        MeshBvh { positions, indices, bvh, tris }
    }

    fn triangles(positions: &[Vec3], indices: &[[u32; 3]]) -> Vec<([Vec3; 3], Plane)> {
        indices
            .par_iter()
            .map(|t| {
                let p = triangle(positions, t);
                (p, Plane::new(&p))
            })
            .collect()
    }

    #[inline]
    fn tri(&self, i: u32) -> &([Vec3; 3], Plane) {
        &self.tris[i as usize]
    }

    /// Triangle pairs `(i, j)`, `i < j`, that intersect, adjacency decided on `welded`
    /// triangles (from [`Welding::triangles`]). Sorted.
    pub fn self_intersections(&self, welded: &[[u32; 3]]) -> Vec<(u32, u32)> {
        self.bvh.self_pairs(&|i, j| {
            let (wi, wj) = (&welded[i as usize], &welded[j as usize]);
            let s1 = wi.map(|v| wj.contains(&v));
            let s2 = wj.map(|v| wi.contains(&v));
            let ((ti, pi), (tj, pj)) = (self.tri(i), self.tri(j));
            adjacent_pair_intersects_with(ti, pi, s1, tj, pj, s2)
        })
    }

    /// Total length of the segments where the pairs `(i, j)` cross, `i` here and `j` in
    /// `other` (`self` for self-intersections): the intersection curves' length.
    pub fn curve_length(&self, other: &MeshBvh, pairs: &[(u32, u32)]) -> f64 {
        pairs.par_iter().map(|&(i, j)| intersection_length(&self.tri(i).0, &other.tri(j).0)).sum()
    }

    /// Triangle pairs `(i, j)`, `i` here and `j` in `other`, that intersect. Sorted.
    pub fn intersections_with(&self, other: &MeshBvh) -> Vec<(u32, u32)> {
        self.bvh.pairs_with(&other.bvh, &|i, j| {
            let ((ti, pi), (tj, pj)) = (self.tri(i), other.tri(j));
            triangles_intersect_with(ti, pi, tj, pj)
        })
    }
}

/// Triangle pairs `(i, j)`, `i < j`, of one mesh that intersect (see
/// [`MeshBvh::self_intersections`]).
pub fn self_intersections(positions: &[Vec3], indices: &[[u32; 3]], welded: &[[u32; 3]]) -> Vec<(u32, u32)> {
    MeshBvh::new(positions, indices).self_intersections(welded)
}

/// Triangle pairs `(i, j)`, `i` in mesh `a` and `j` in mesh `b`, that intersect. Sorted.
pub fn mesh_intersections(a: (&[Vec3], &[[u32; 3]]), b: (&[Vec3], &[[u32; 3]])) -> Vec<(u32, u32)> {
    MeshBvh::new(a.0, a.1).intersections_with(&MeshBvh::new(b.0, b.1))
}

/// Faces with a vertex strictly below the plane `y = height` (they pass through the ground).
pub fn below_ground(positions: &[Vec3], indices: &[[u32; 3]], height: f32) -> Vec<u32> {
    (0..indices.len() as u32)
        .into_par_iter()
        .filter(|&i| indices[i as usize].iter().any(|&v| positions[v as usize].y < height))
        .collect()
}

/// The distinct faces of a pair list, sorted: the first members, or the second.
pub fn faces_of(pairs: &[(u32, u32)], second: bool) -> Vec<u32> {
    let mut f: Vec<u32> = pairs.iter().map(|p| if second { p.1 } else { p.0 }).collect();
    f.sort_unstable();
    f.dedup();
    f
}

/// Both members of self-intersection pairs, distinct and sorted.
pub fn faces_of_self(pairs: &[(u32, u32)]) -> Vec<u32> {
    let mut f: Vec<u32> = pairs.iter().flat_map(|p| [p.0, p.1]).collect();
    f.sort_unstable();
    f.dedup();
    f
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::deform::testmesh::{Tube, tube};

    /// Twists the tube about its axis (`twist` radians per unit length), then bends the part
    /// beyond `x = pivot` about the z axis through `(pivot, 0, 0)`, by `bend` radians at the
    /// far end, growing linearly past the pivot (a smooth elbow that folds onto itself).
    fn deform(p: &[Vec3], twist: f32, pivot: f32, bend: f32, length: f32) -> Vec<Vec3> {
        p.iter()
            .map(|v| {
                let (s, c) = (twist * v.x).sin_cos();
                let t = Vec3::new(v.x, c * v.y - s * v.z, s * v.y + c * v.z);
                if t.x <= pivot {
                    return t;
                }
                let a = bend * ((t.x - pivot) / (length - pivot)).min(1.0);
                let (s, c) = a.sin_cos();
                let d = t - Vec3::new(pivot, 0.0, 0.0);
                Vec3::new(pivot + c * d.x - s * d.y, s * d.x + c * d.y, d.z)
            })
            .collect()
    }

    /// The O(n^2) reference: every pair of non-degenerate triangles with overlapping boxes,
    /// judged by the same adjacency rules.
    fn brute_force(p: &[Vec3], t: &[[u32; 3]], welded: &[[u32; 3]]) -> Vec<(u32, u32)> {
        let tris: Vec<([Vec3; 3], Plane)> = t.iter().map(|f| (triangle(p, f), Plane::new(&triangle(p, f)))).collect();
        let b = boxes(&tris);
        let mut out = Vec::new();
        for i in 0..t.len() {
            for j in i + 1..t.len() {
                if !b[i].overlaps(&b[j]) {
                    continue;
                }
                let (wi, wj) = (&welded[i], &welded[j]);
                let (s1, s2) = (wi.map(|v| wj.contains(&v)), wj.map(|v| wi.contains(&v)));
                if adjacent_pair_intersects_with(&tris[i].0, &tris[i].1, s1, &tris[j].0, &tris[j].1, s2) {
                    out.push((i as u32, j as u32));
                }
            }
        }
        out
    }

    #[test]
    fn accelerated_self_intersection_matches_brute_force() {
        let tube_spec = Tube { length: 2.0, radius: 0.25, rings: 12, segments: 14 };
        let (p, t) = tube(&tube_spec);
        let welded = Welding::new(&p).triangles(&t);
        let rest = RestTree::new(&p, &t);
        assert_eq!(rest.len(), t.len());
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut rand = move || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 40) as f32 / (1u64 << 24) as f32
        };
        let mut hit = 0;
        for k in 0..8 {
            let twist = (rand() - 0.5) * 6.0;
            let pivot = 0.6 + rand() * 0.8;
            // Half the poses bend far enough to fold the tube back into itself.
            let bend = if k % 2 == 0 { 2.6 + rand() * 0.5 } else { rand() * 1.5 };
            let q = deform(&p, twist, pivot, bend, tube_spec.length);
            let want = brute_force(&q, &t, &welded);
            let got = self_intersections(&q, &t, &welded);
            assert_eq!(got, want, "pose {k}: twist {twist}, pivot {pivot}, bend {bend}");
            // The rest pose's tree refit to this pose finds the same pairs.
            let refit = MeshBvh::refit(&rest, &q, &t).self_intersections(&welded);
            assert_eq!(refit, want, "refit, pose {k}");
            hit += !want.is_empty() as usize;
        }
        // The reference must have found intersections in some poses, or the test says little.
        assert!(hit >= 2, "only {hit} poses intersect");
    }

    #[test]
    fn a_closed_tube_does_not_intersect_itself() {
        let (p, t) = tube(&Tube { rings: 12, segments: 16, ..Default::default() });
        let w = Welding::new(&p);
        assert!(self_intersections(&p, &t, &w.triangles(&t)).is_empty());
    }

    #[test]
    fn a_plane_through_a_tube_and_seams_welded() {
        let (p, t) = tube(&Tube { rings: 8, segments: 12, ..Default::default() });
        // A separate square across the middle of the tube, as its own mesh.
        let q = [[1.0, -1.0, -1.0], [1.0, 1.0, -1.0], [1.0, 1.0, 1.0], [1.0, -1.0, 1.0]].map(Vec3::from);
        let qi = [[0, 1, 2], [0, 2, 3]];
        let hits = mesh_intersections((&p, &t), (&q, &qi));
        assert!(!hits.is_empty());
        // Refit trees (built in other poses) against each other: the same pairs.
        let (tube_rest, square_rest) = (RestTree::new(&p, &t), RestTree::new(&q.map(|v| v * 3.0), &qi));
        let refit = MeshBvh::refit(&tube_rest, &p, &t).intersections_with(&MeshBvh::refit(&square_rest, &q, &qi));
        assert_eq!(refit, hits);
        // A tree of another mesh is not used for this one.
        assert_eq!(MeshBvh::refit(&square_rest, &p, &t).intersections_with(&MeshBvh::new(&q, &qi)), hits);
        assert_eq!(faces_of(&hits, true), vec![0, 1]);
        // The square moved beyond the tube's end: nothing.
        let far: Vec<Vec3> = q.iter().map(|v| *v + Vec3::new(5.0, 0.0, 0.0)).collect();
        assert!(mesh_intersections((&p, &t), (&far, &qi)).is_empty());
        // Splitting every vertex (a seam everywhere) changes nothing once welded.
        let split: Vec<Vec3> = t.iter().flat_map(|f| f.map(|v| p[v as usize])).collect();
        let si: Vec<[u32; 3]> = (0..t.len() as u32).map(|i| [3 * i, 3 * i + 1, 3 * i + 2]).collect();
        let w = Welding::new(&split);
        assert_eq!(w.unique, p.len());
        assert!(self_intersections(&split, &si, &w.triangles(&si)).is_empty());
        assert_eq!(below_ground(&p, &t, -10.0).len(), 0);
        assert!(!below_ground(&p, &t, 0.0).is_empty());
    }
}
