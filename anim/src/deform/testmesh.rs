//! Procedural test subjects for the deformation checks: a capped tube on two bones, the
//! setting of the candy-wrapper and elbow experiments (Kavan et al. 2008, Fig. 2; the
//! measurements in the project's animation notes §5.1). Used by tests, benches and the
//! `export_deformed` example: test support, not API, so it exists only in test builds and
//! with the `test-fixtures` feature, which only dev-dependencies switch on.

use glam::{DAffine3, DQuat, DVec3, Vec3};

use crate::joint::JointKind;
use crate::mesh::{Influences, SkinnedMesh};
use crate::skeleton::{Joint, Skeleton};
use crate::transform::Transform;

/// A closed tube along +x from `0` to `length`, capped by a fan at each end.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tube {
    /// Length along +x, from 0.
    pub length: f32,
    /// Tube radius.
    pub radius: f32,
    /// Rings of vertices along the length (at least 2).
    pub rings: usize,
    /// Vertices around each ring (at least 3).
    pub segments: usize,
}

impl Default for Tube {
    fn default() -> Self {
        Tube { length: 2.0, radius: 0.25, rings: 33, segments: 24 }
    }
}

/// Positions and outward-wound triangles of the tube; the two cap centres are the last two
/// vertices.
pub fn tube(t: &Tube) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let (rings, segs) = (t.rings.max(2), t.segments.max(3));
    let mut p = Vec::with_capacity(rings * segs + 2);
    for r in 0..rings {
        let x = t.length * r as f32 / (rings - 1) as f32;
        for s in 0..segs {
            let a = std::f32::consts::TAU * s as f32 / segs as f32;
            p.push(Vec3::new(x, t.radius * a.cos(), t.radius * a.sin()));
        }
    }
    let (c0, c1) = (p.len() as u32, p.len() as u32 + 1);
    p.push(Vec3::ZERO);
    p.push(Vec3::new(t.length, 0.0, 0.0));
    let id = |r: usize, s: usize| (r * segs + s % segs) as u32;
    let mut tris = Vec::with_capacity(2 * segs * rings);
    for r in 0..rings - 1 {
        for s in 0..segs {
            // The angle grows from +y toward +z, so (r,s), (r+1,s+1), (r+1,s) faces outward:
            // at s = 0 its edges (dx, 0, r da) x (dx, 0, 0) = (0, r da dx, 0) point along +y.
            tris.push([id(r, s), id(r + 1, s + 1), id(r + 1, s)]);
            tris.push([id(r, s), id(r, s + 1), id(r + 1, s + 1)]);
        }
    }
    for s in 0..segs {
        tris.push([c0, id(0, s + 1), id(0, s)]);
        tris.push([c1, id(rings - 1, s), id(rings - 1, s + 1)]);
    }
    (p, tris)
}

/// A tube on two bones: joint `root` at the origin, joint `elbow` at `x = length / 2`
/// (rotating about local `axis`), weights ramping linearly from the root to the elbow over
/// `blend` (rig units) centred on the elbow.
pub fn two_bone_tube(t: &Tube, blend: f32) -> (Skeleton, SkinnedMesh) {
    let (positions, indices) = tube(t);
    let half = t.length * 0.5;
    let lists: Vec<Vec<(u16, f32)>> = positions
        .iter()
        .map(|p| {
            let w = ((p.x - (half - blend * 0.5)) / blend.max(1e-6)).clamp(0.0, 1.0);
            vec![(0, 1.0 - w), (1, w)]
        })
        .collect();
    let (influences, _) = Influences::from_lists(&lists, 1e-4);
    let joints = vec![
        Joint { name: "root".into(), parent: None, rest: Transform::IDENTITY, kind: JointKind::Free },
        Joint {
            name: "elbow".into(),
            parent: Some(0),
            rest: Transform::from_translation(DVec3::new(half as f64, 0.0, 0.0)),
            kind: JointKind::Ball { twist_axis: DVec3::X, swing_limit: Some(2.0), twist_limits: None },
        },
    ];
    let skeleton = Skeleton::new(joints).expect("a valid two-joint skeleton");
    let normals = positions
        .iter()
        .enumerate()
        .map(|(i, p)| if i + 2 >= positions.len() { Vec3::X } else { Vec3::new(0.0, p.y, p.z).normalize() })
        .collect();
    let mesh = SkinnedMesh {
        name: "tube".into(),
        positions,
        normals: Some(normals),
        indices,
        influences,
        joints: vec![0, 1],
        inverse_bind: vec![DAffine3::IDENTITY, DAffine3::from_translation(DVec3::new(-half as f64, 0.0, 0.0))],
        base_color: [0.8, 0.6, 0.5],
        ..Default::default()
    };
    (skeleton, mesh)
}

/// World matrices of the two-bone tube with the elbow rotated by `rotation`.
pub fn two_bone_pose(t: &Tube, rotation: DQuat) -> Vec<DAffine3> {
    let half = t.length as f64 * 0.5;
    vec![DAffine3::IDENTITY, DAffine3::from_rotation_translation(rotation, DVec3::new(half, 0.0, 0.0))]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::deform::volume::{boundary_edge_count, signed_volume};

    #[test]
    fn the_tube_is_closed_and_outward() {
        let t = Tube::default();
        let (p, i) = tube(&t);
        assert_eq!(boundary_edge_count(&i), 0);
        let v = signed_volume(&p, &i);
        // A prism with a regular 24-gon section: (n/2) r^2 sin(2 pi / n) * length.
        let want = 12.0 * 0.0625 * (std::f64::consts::TAU / 24.0).sin() * 2.0;
        assert!((v - want).abs() < 1e-5, "{v} vs {want}");
        let (_, mesh) = two_bone_tube(&t, 0.5);
        assert!(mesh.validate().is_ok());
    }
}
