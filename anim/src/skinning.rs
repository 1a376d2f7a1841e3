//! Skinning: moving bind-pose vertices with the posed skeleton.
//!
//! Every method starts from the *skinning matrices* `M_s = world[joint(s)] * inverse_bind[s]`
//! (glTF Specification §3.7.3.3: the inverse bind matrix is applied first, then the joint's
//! global transform). Then, for a vertex `v` with influences `(s_i, w_i)`:
//!
//! * rigid: `v' = M_k v`, `k` the heaviest influence (the lecture's rigid-body skinning);
//! * linear blend (LBS): `v' = (sum_i w_i M_i) v` (Magnenat-Thalmann et al. 1988);
//!
//! Normals use the linear part of the same (blended) matrix, renormalised; this is exact
//! for rotations and uniform scale, which is what rigs use.

use glam::{Affine3A, DAffine3, Mat3A, Vec3, Vec3A};

use crate::mesh::SkinnedMesh;

/// How vertices follow their joints.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Skinning {
    Rigid,
    #[default]
    Lbs,
}

impl Skinning {
    pub fn name(&self) -> &'static str {
        match self {
            Skinning::Rigid => "rigid",
            Skinning::Lbs => "lbs",
        }
    }
}

/// World-space output of skinning one mesh.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SkinnedVertices {
    pub positions: Vec<Vec3>,
    pub normals: Vec<Vec3>,
}

/// The skinning matrices of `mesh` for the given world joint matrices, in `f32`.
pub fn skinning_matrices(mesh: &SkinnedMesh, world: &[DAffine3]) -> Vec<Affine3A> {
    mesh.joints
        .iter()
        .zip(&mesh.inverse_bind)
        .map(|(&j, ibm)| {
            let m = world[j] * *ibm;
            Affine3A::from_cols_array(&m.to_cols_array().map(|x| x as f32))
        })
        .collect()
}

/// Skins `mesh` into `out`. `morph_weights` (one per morph target) are applied to the bind
/// pose first, as glTF requires.
pub fn skin(
    mesh: &SkinnedMesh,
    world: &[DAffine3],
    method: Skinning,
    morph_weights: &[f32],
    out: &mut SkinnedVertices,
) {
    let palette = skinning_matrices(mesh, world);
    let n = mesh.positions.len();
    out.positions.clear();
    out.normals.clear();
    out.positions.reserve(n);
    let has_normals = mesh.normals.is_some();
    if has_normals {
        out.normals.reserve(n);
    }
    let morphing = morph_weights.iter().any(|w| *w != 0.0) && !mesh.morph_targets.is_empty();
    for v in 0..n {
        let (mut p, mut nrm) =
            (Vec3A::from(mesh.positions[v]), mesh.normals.as_ref().map_or(Vec3A::ZERO, |ns| Vec3A::from(ns[v])));
        if morphing {
            for (target, &w) in mesh.morph_targets.iter().zip(morph_weights) {
                p += Vec3A::from(target.positions[v]) * w;
                if let Some(tn) = &target.normals {
                    nrm += Vec3A::from(tn[v]) * w;
                }
            }
        }
        let m = match method {
            Skinning::Rigid => mesh.dominant_slot(v).map_or(Affine3A::IDENTITY, |s| palette[s]),
            Skinning::Lbs => blend(&palette, mesh.influences.of(v)),
        };
        out.positions.push(Vec3::from(m.transform_point3a(p)));
        if has_normals {
            out.normals.push(Vec3::from(m.matrix3.mul_vec3a(nrm).normalize_or_zero()));
        }
    }
}

/// `sum_i w_i M_i` over the influences (identity when there are none).
fn blend(palette: &[Affine3A], influences: impl Iterator<Item = (usize, f32)>) -> Affine3A {
    let mut m3 = Mat3A::ZERO;
    let mut t = Vec3A::ZERO;
    let mut total = 0.0;
    for (s, w) in influences {
        let m = &palette[s];
        m3 += m.matrix3 * w;
        t += m.translation * w;
        total += w;
    }
    if total == 0.0 {
        return Affine3A::IDENTITY;
    }
    Affine3A { matrix3: m3, translation: t }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::Influences;
    use glam::{DQuat, DVec3};

    fn two_joint_mesh() -> SkinnedMesh {
        let (influences, _) = Influences::from_lists(&[vec![(0, 1.0)], vec![(0, 0.5), (1, 0.5)], vec![(1, 1.0)]], 1e-6);
        SkinnedMesh {
            name: "bar".into(),
            positions: vec![Vec3::ZERO, Vec3::new(1.0, 0.0, 0.0), Vec3::new(2.0, 0.0, 0.0)],
            normals: Some(vec![Vec3::Y; 3]),
            indices: vec![[0, 1, 2]],
            influences,
            joints: vec![0, 1],
            inverse_bind: vec![DAffine3::IDENTITY, DAffine3::from_translation(DVec3::new(-1.0, 0.0, 0.0))],
            ..Default::default()
        }
    }

    #[test]
    fn lbs_blends_and_rigid_follows_heaviest() {
        let mesh = two_joint_mesh();
        // Joint 1 at x=1, rotated 90 degrees about z.
        let world = vec![
            DAffine3::IDENTITY,
            DAffine3::from_rotation_translation(DQuat::from_rotation_z(std::f64::consts::FRAC_PI_2), DVec3::X),
        ];
        let mut out = SkinnedVertices::default();
        skin(&mesh, &world, Skinning::Lbs, &[], &mut out);
        assert!((out.positions[2] - Vec3::new(1.0, 1.0, 0.0)).length() < 1e-6);
        assert!((out.positions[1] - Vec3::new(1.0, 0.0, 0.0)).length() < 1e-6);
        assert!((out.normals[2] - Vec3::new(-1.0, 0.0, 0.0)).length() < 1e-6);
        skin(&mesh, &world, Skinning::Rigid, &[], &mut out);
        assert!((out.positions[1] - Vec3::new(1.0, 0.0, 0.0)).length() < 1e-6);
    }

    #[test]
    fn bind_pose_reproduces_the_mesh() {
        let mesh = two_joint_mesh();
        let world = vec![DAffine3::IDENTITY, DAffine3::from_translation(DVec3::X)];
        let mut out = SkinnedVertices::default();
        skin(&mesh, &world, Skinning::Lbs, &[], &mut out);
        assert_eq!(out.positions, mesh.positions);
    }
}
