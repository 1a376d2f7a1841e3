//! Mesh volume by the divergence theorem.
//!
//! For a closed, consistently oriented triangle mesh, the enclosed volume is
//! `V = 1/6 * sum over triangles of p0 . (p1 x p2)` (the signed volumes of the tetrahedra
//! the triangles span with the origin; see e.g. Zhang & Chen, "Efficient feature extraction
//! for 2D/3D objects in mesh representation", ICIP 2001). It is positive for outward
//! winding. Computed in f64 and relative to the first vertex to keep cancellation small.

use std::collections::HashMap;

use glam::{DVec3, Vec3};

/// Signed enclosed volume of a closed triangle mesh.
pub fn signed_volume(positions: &[Vec3], indices: &[[u32; 3]]) -> f64 {
    let Some(origin) = positions.first().map(|p| p.as_dvec3()) else { return 0.0 };
    let mut sum = 0.0;
    for t in indices {
        let p: [DVec3; 3] = t.map(|i| positions[i as usize].as_dvec3() - origin);
        sum += p[0].dot(p[1].cross(p[2]));
    }
    sum / 6.0
}

/// Signed volume of the faces `faces` of a mesh (a closed part of it), relative to the first
/// face's first vertex.
pub fn signed_volume_of(positions: &[Vec3], indices: &[[u32; 3]], faces: &[u32]) -> f64 {
    let Some(&f0) = faces.first() else { return 0.0 };
    let origin = positions[indices[f0 as usize][0] as usize].as_dvec3();
    let sum: f64 = faces
        .iter()
        .map(|&f| {
            let p: [DVec3; 3] = indices[f as usize].map(|i| positions[i as usize].as_dvec3() - origin);
            p[0].dot(p[1].cross(p[2]))
        })
        .sum();
    sum / 6.0
}

/// The connected parts of a mesh, split into closed ones (whose volume is defined) and open
/// ones.
///
/// A part is *closed and consistently oriented* when every undirected edge is used as often
/// in one direction as in the other: then the faces' 2-chain has no boundary and the
/// divergence-theorem sum does not depend on the origin. A watertight manifold part has each
/// edge once in each direction. Parts are found on welded triangles, so seams of split
/// vertices do not open a mesh.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Parts {
    /// Faces of each closed part.
    pub closed: Vec<Vec<u32>>,
    /// Number of open parts.
    pub open: usize,
    /// Edges used by exactly one face, over the whole mesh.
    pub boundary_edges: usize,
    /// Face -> connected part (numbered in order of each part's first face).
    pub face_part: Vec<u32>,
}

impl Parts {
    /// Finds the connected parts of the welded triangles and which of them are closed.
    pub fn new(welded: &[[u32; 3]]) -> Parts {
        // Union-find over welded vertex ids.
        let n = welded.iter().flatten().map(|&v| v as usize + 1).max().unwrap_or(0);
        let mut parent: Vec<u32> = (0..n as u32).collect();
        fn find(parent: &mut [u32], mut x: u32) -> u32 {
            while parent[x as usize] != x {
                parent[x as usize] = parent[parent[x as usize] as usize];
                x = parent[x as usize];
            }
            x
        }
        for t in welded {
            for k in 1..3 {
                let (a, b) = (find(&mut parent, t[0]), find(&mut parent, t[k]));
                if a != b {
                    parent[a.max(b) as usize] = a.min(b);
                }
            }
        }
        // Per edge: (uses, direction balance).
        let mut edges: HashMap<(u32, u32), (u32, i32)> = HashMap::with_capacity(welded.len() * 3 / 2);
        for t in welded {
            for e in 0..3 {
                let (a, b) = (t[e], t[(e + 1) % 3]);
                let entry = edges.entry((a.min(b), a.max(b))).or_insert((0, 0));
                entry.0 += 1;
                entry.1 += if a < b { 1 } else { -1 };
            }
        }
        let mut open_roots: HashMap<u32, ()> = HashMap::new();
        let mut boundary_edges = 0;
        for (&(a, _), &(uses, balance)) in &edges {
            if uses == 1 {
                boundary_edges += 1;
            }
            if balance != 0 {
                open_roots.insert(find(&mut parent, a), ());
            }
        }
        let mut by_root: HashMap<u32, Vec<u32>> = HashMap::new();
        let mut part_of_root: HashMap<u32, u32> = HashMap::new();
        let mut face_part = Vec::with_capacity(welded.len());
        for (f, t) in welded.iter().enumerate() {
            let root = find(&mut parent, t[0]);
            by_root.entry(root).or_default().push(f as u32);
            let next = part_of_root.len() as u32;
            face_part.push(*part_of_root.entry(root).or_insert(next));
        }
        let mut closed: Vec<Vec<u32>> =
            by_root.iter().filter(|(r, _)| !open_roots.contains_key(r)).map(|(_, f)| f.clone()).collect();
        closed.sort();
        let open = by_root.len() - closed.len();
        Parts { closed, open, boundary_edges, face_part }
    }

    /// Whether the mesh is closed: it has at least one part and no open ones.
    pub fn is_closed(&self) -> bool {
        self.open == 0 && !self.closed.is_empty()
    }

    /// Summed signed volume of the closed parts.
    pub fn closed_volume(&self, positions: &[Vec3], indices: &[[u32; 3]]) -> f64 {
        self.closed.iter().map(|f| signed_volume_of(positions, indices, f)).sum()
    }

    /// The volume the closed parts of the bind-pose mesh `positions` would have if each face
    /// were scaled by `face_scale[f]` (the determinant of its joint's skinning matrix), that
    /// is the volume a skin without blending artifacts keeps when the rig scales its joints
    /// (bind matrices that size instanced parts, squash and stretch). Each face contributes
    /// its tetrahedron with the part's first vertex, times its scale: exact when a part's
    /// faces share one scale, and equal to [`Parts::closed_volume`] when every scale is 1.
    pub fn scaled_closed_volume(&self, positions: &[Vec3], indices: &[[u32; 3]], face_scale: &[f64]) -> f64 {
        let mut total = 0.0;
        for faces in &self.closed {
            let Some(&f0) = faces.first() else { continue };
            let origin = positions[indices[f0 as usize][0] as usize].as_dvec3();
            let sum: f64 = faces
                .iter()
                .map(|&f| {
                    let p: [DVec3; 3] = indices[f as usize].map(|i| positions[i as usize].as_dvec3() - origin);
                    face_scale.get(f as usize).copied().unwrap_or(1.0) * p[0].dot(p[1].cross(p[2]))
                })
                .sum();
            total += sum / 6.0;
        }
        total
    }
}

/// Number of edges used by exactly one triangle: 0 for a closed (watertight) mesh.
pub fn boundary_edge_count(indices: &[[u32; 3]]) -> usize {
    let mut edges: HashMap<(u32, u32), u32> = HashMap::with_capacity(indices.len() * 3 / 2);
    for t in indices {
        for e in 0..3 {
            let (a, b) = (t[e], t[(e + 1) % 3]);
            *edges.entry((a.min(b), a.max(b))).or_insert(0) += 1;
        }
    }
    edges.values().filter(|&&c| c == 1).count()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cube() -> (Vec<Vec3>, Vec<[u32; 3]>) {
        let p: Vec<Vec3> =
            (0..8).map(|i| Vec3::new((i & 1) as f32, ((i >> 1) & 1) as f32, ((i >> 2) & 1) as f32) * 2.0).collect();
        let quads = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]];
        let t = quads.iter().flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]]).collect();
        (p, t)
    }

    #[test]
    fn cube_volume_and_closedness() {
        let (p, t) = cube();
        assert!((signed_volume(&p, &t) - 8.0).abs() < 1e-9);
        assert_eq!(boundary_edge_count(&t), 0);
        assert_eq!(boundary_edge_count(&t[1..]), 3);
        let flipped: Vec<[u32; 3]> = t.iter().map(|x| [x[0], x[2], x[1]]).collect();
        assert!((signed_volume(&p, &flipped) + 8.0).abs() < 1e-9);
    }

    #[test]
    fn parts_split_closed_from_open() {
        let (p, t) = cube();
        // A second cube, shifted, and an open square of it.
        let mut p2 = p.clone();
        p2.extend(p.iter().map(|v| *v + Vec3::splat(5.0)));
        let mut t2 = t.clone();
        t2.extend(t.iter().map(|f| f.map(|i| i + 8)));
        let open: Vec<[u32; 3]> = t.iter().take(10).map(|f| f.map(|i| i + 16)).collect();
        p2.extend(p.iter().map(|v| *v - Vec3::splat(5.0)));
        t2.extend(open);
        let parts = Parts::new(&t2);
        assert_eq!(parts.closed.len(), 2);
        assert_eq!(parts.open, 1);
        assert_eq!(parts.boundary_edges, 4);
        assert!(!parts.is_closed());
        assert_eq!((parts.face_part[0], parts.face_part[12], parts.face_part[24]), (0, 1, 2));
        assert!((parts.closed_volume(&p2, &t2) - 16.0).abs() < 1e-9);
        assert!((signed_volume_of(&p2, &t2, &parts.closed[1]) - 8.0).abs() < 1e-9);
        // A face flipped in a closed cube unbalances its edges.
        let mut bad = t.clone();
        bad[0] = [bad[0][0], bad[0][2], bad[0][1]];
        assert_eq!(Parts::new(&bad).open, 1);
    }
}
