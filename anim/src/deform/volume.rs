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
}
