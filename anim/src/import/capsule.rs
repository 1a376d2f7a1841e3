//! A generated skin for rigs that have none: one closed capsule per bone, skinned to the
//! bone's joint with smooth weights where bones meet.
//!
//! Weights along a bone of length `L`, at axial position `s` (clamped to [0, L]) with blend
//! length `b`: the parent joint gets `0.5 (1 - smoothstep(0, b, s))`, the joint at the bone's
//! end gets `0.5 smoothstep(L - b, L, s)`, the bone's own joint the rest. At a joint the two
//! capsules that meet there both weigh parent and child 50/50, so the skin bends smoothly.

use glam::{DAffine3, DVec3, Vec3};

use crate::fk::forward_kinematics;
use crate::mesh::{Influences, SkinnedMesh};
use crate::skeleton::Skeleton;

/// A bone: a segment from `joint`'s origin to `end` (in `joint`'s local frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bone {
    /// The joint the bone belongs to; its capsule is skinned mostly to it.
    pub joint: usize,
    /// The bone's end point in `joint`'s local frame (rig units).
    pub end: DVec3,
    /// Radius of the capsule, rig units.
    pub radius: f64,
    /// The joint sitting at the bone's end, if any (its child along the bone).
    pub end_joint: Option<usize>,
}

/// Tessellation and weighting of the generated capsules.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CapsuleOptions {
    /// Vertices around the bone axis.
    pub segments: u32,
    /// Latitude rings per hemispherical cap.
    pub cap_rings: u32,
    /// Rings along the cylinder (more rings bend more smoothly).
    pub body_rings: u32,
    /// Blend length as a fraction of the bone length (at most 0.5); 0 makes every capsule
    /// rigid to its bone.
    pub blend: f64,
}

impl Default for CapsuleOptions {
    fn default() -> Self {
        CapsuleOptions { segments: 16, cap_rings: 4, body_rings: 12, blend: 0.3 }
    }
}

fn smoothstep(e0: f64, e1: f64, x: f64) -> f64 {
    if e1 <= e0 {
        return if x >= e1 { 1.0 } else { 0.0 };
    }
    let t = ((x - e0) / (e1 - e0)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// Builds one skinned mesh holding a capsule per bone, in the skeleton's rest pose.
/// Bones shorter than 1e-9 are skipped.
pub fn capsule_mesh(name: &str, skeleton: &Skeleton, bones: &[Bone], options: &CapsuleOptions) -> SkinnedMesh {
    let mut rest_world = Vec::new();
    forward_kinematics(skeleton, &skeleton.rest_pose(), DAffine3::IDENTITY, &mut rest_world);
    let mut mesh = SkinnedMesh {
        name: name.to_string(),
        joints: (0..skeleton.len()).collect(),
        inverse_bind: rest_world.iter().map(|m| m.inverse()).collect(),
        normals: Some(Vec::new()),
        base_color: [0.8, 0.8, 0.8],
        ..Default::default()
    };
    let mut lists: Vec<Vec<(u16, f32)>> = Vec::new();
    let seg = options.segments.max(3) as usize;
    let blend = options.blend.clamp(0.0, 0.5);

    for bone in bones {
        let start = rest_world[bone.joint].translation;
        let end = rest_world[bone.joint].transform_point3(bone.end);
        let axis = end - start;
        let length = axis.length();
        if length < 1e-9 {
            continue;
        }
        let a = axis / length;
        let (u, w) = a.any_orthonormal_pair();
        let parent = skeleton.joint(bone.joint).parent;
        let b = blend * length;

        // Profile from the start pole to the end pole: (axial position, radius scale, axial normal).
        let mut profile: Vec<(f64, f64, f64)> = Vec::new();
        let cap = options.cap_rings.max(1) as usize;
        for i in 1..=cap {
            let phi = -std::f64::consts::FRAC_PI_2 + std::f64::consts::FRAC_PI_2 * i as f64 / cap as f64;
            profile.push((bone.radius * phi.sin(), phi.cos(), phi.sin()));
        }
        let body = options.body_rings.max(1) as usize;
        for i in 1..body {
            profile.push((length * i as f64 / body as f64, 1.0, 0.0));
        }
        for i in 0..cap {
            let phi = std::f64::consts::FRAC_PI_2 * i as f64 / cap as f64;
            profile.push((length + bone.radius * phi.sin(), phi.cos(), phi.sin()));
        }

        let weights_at = |s: f64| -> Vec<(u16, f32)> {
            let s = s.clamp(0.0, length);
            let mut list = Vec::with_capacity(3);
            // `blend` 0: rigid, the whole capsule follows its bone.
            let rigid = b <= 0.0;
            let wp = if parent.is_some() && !rigid { 0.5 * (1.0 - smoothstep(0.0, b, s)) } else { 0.0 };
            let we = if bone.end_joint.is_some() && !rigid { 0.5 * smoothstep(length - b, length, s) } else { 0.0 };
            list.push((bone.joint as u16, (1.0 - wp - we) as f32));
            if let (Some(p), true) = (parent, wp > 0.0) {
                list.push((p as u16, wp as f32));
            }
            if let (Some(e), true) = (bone.end_joint, we > 0.0) {
                list.push((e as u16, we as f32));
            }
            list
        };

        let base = mesh.positions.len() as u32;
        let normals = mesh.normals.as_mut().expect("capsule meshes have normals");
        // Start pole.
        mesh.positions.push(to_f32(start - a * bone.radius));
        normals.push(to_f32(-a));
        lists.push(weights_at(0.0));
        for &(s, rs, na) in &profile {
            for k in 0..seg {
                let theta = std::f64::consts::TAU * k as f64 / seg as f64;
                let radial = u * theta.cos() + w * theta.sin();
                mesh.positions.push(to_f32(start + a * s + radial * (bone.radius * rs)));
                normals.push(to_f32((radial * rs + a * na).normalize()));
                lists.push(weights_at(s));
            }
        }
        // End pole.
        mesh.positions.push(to_f32(end + a * bone.radius));
        normals.push(to_f32(a));
        lists.push(weights_at(length));

        let ring = |r: usize, k: usize| base + 1 + (r * seg + k % seg) as u32;
        let rings = profile.len();
        let last = base + 1 + (rings * seg) as u32;
        // Winding: counter-clockwise seen from outside (u, w, a is right-handed).
        for k in 0..seg {
            mesh.indices.push([base, ring(0, k + 1), ring(0, k)]);
            for r in 0..rings - 1 {
                mesh.indices.push([ring(r, k), ring(r, k + 1), ring(r + 1, k + 1)]);
                mesh.indices.push([ring(r, k), ring(r + 1, k + 1), ring(r + 1, k)]);
            }
            mesh.indices.push([ring(rings - 1, k), ring(rings - 1, k + 1), last]);
        }
    }
    let (influences, _) = Influences::from_lists(&lists, 1e-5);
    mesh.influences = influences;
    mesh
}

fn to_f32(v: DVec3) -> Vec3 {
    v.as_vec3()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::joint::JointKind;
    use crate::skeleton::Joint;
    use crate::transform::Transform;

    fn chain() -> Skeleton {
        Skeleton::new(vec![
            Joint { name: "a".into(), parent: None, rest: Transform::IDENTITY, kind: JointKind::Fixed },
            Joint {
                name: "b".into(),
                parent: Some(0),
                rest: Transform::from_translation(DVec3::Y),
                kind: JointKind::Fixed,
            },
        ])
        .unwrap()
    }

    /// Signed volume by the divergence theorem: sum over triangles of p0 . (p1 x p2) / 6.
    fn volume(mesh: &SkinnedMesh) -> f64 {
        mesh.indices
            .iter()
            .map(|t| {
                let p = t.map(|i| mesh.positions[i as usize].as_dvec3());
                p[0].dot(p[1].cross(p[2])) / 6.0
            })
            .sum()
    }

    #[test]
    fn capsule_is_closed_outward_and_close_to_the_analytic_volume() {
        let s = chain();
        let bones = [Bone { joint: 0, end: DVec3::Y, radius: 0.2, end_joint: Some(1) }];
        let opts = CapsuleOptions { segments: 64, cap_rings: 16, body_rings: 4, blend: 0.3 };
        let mesh = capsule_mesh("body", &s, &bones, &opts);
        mesh.validate().unwrap();
        let r: f64 = 0.2;
        let analytic = std::f64::consts::PI * r * r * 1.0 + 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
        let v = volume(&mesh);
        assert!(v > 0.0, "triangles must wind outward");
        assert!((v - analytic).abs() / analytic < 0.02, "volume {v} vs {analytic}");
        // Every edge is shared by exactly two triangles.
        let mut edges = std::collections::HashMap::new();
        for t in &mesh.indices {
            for e in 0..3 {
                let (a, b) = (t[e], t[(e + 1) % 3]);
                *edges.entry((a.min(b), a.max(b))).or_insert(0) += 1;
            }
        }
        assert!(edges.values().all(|&c| c == 2));
    }

    #[test]
    fn weights_blend_toward_the_end_joint_and_sum_to_one() {
        let s = chain();
        let bones = [Bone { joint: 0, end: DVec3::Y, radius: 0.1, end_joint: Some(1) }];
        let mesh = capsule_mesh("body", &s, &bones, &CapsuleOptions::default());
        let last = mesh.positions.len() - 1;
        let w: Vec<_> = mesh.influences.of(last).collect();
        assert_eq!(w.len(), 2);
        assert!((w[0].1 - 0.5).abs() < 1e-6 && (w[1].1 - 0.5).abs() < 1e-6);
        for v in 0..mesh.positions.len() {
            let sum: f32 = mesh.influences.of(v).map(|(_, w)| w).sum();
            assert!((sum - 1.0).abs() < 1e-5);
        }
        assert_eq!(mesh.influences.of(0).count(), 1, "the root's start has nothing to blend with");
    }

    #[test]
    fn zero_blend_makes_rigid_capsules() {
        let s = chain();
        let bones = [Bone { joint: 0, end: DVec3::Y, radius: 0.1, end_joint: Some(1) }];
        let mesh = capsule_mesh("body", &s, &bones, &CapsuleOptions { blend: 0.0, ..CapsuleOptions::default() });
        for v in 0..mesh.positions.len() {
            let w: Vec<_> = mesh.influences.of(v).collect();
            assert_eq!(w.len(), 1, "vertex {v}: {w:?}");
            assert_eq!(w[0], (0, 1.0), "vertex {v}");
        }
    }
}
