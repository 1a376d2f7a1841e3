//! Skinning: moving bind-pose vertices with the posed skeleton.
//!
//! Every method starts from the *skinning matrices* `M_s = world[joint(s)] * inverse_bind[s]`
//! (glTF Specification §3.7.3.3: the inverse bind matrix is applied first, then the joint's
//! global transform). Then, for a vertex `v` with influences `(s_i, w_i)`:
//!
//! * rigid: `v' = M_k v`, `k` the heaviest influence (the lecture's rigid-body skinning);
//! * linear blend (LBS): `v' = (sum_i w_i M_i) v` (Magnenat-Thalmann et al. 1988);
//! * dual quaternion (DQS): see [`dqs`] (Kavan et al. 2008, with two-phase scale).
//!
//! Rigid and LBS transform normals by the linear part of the same (blended) matrix,
//! renormalised: exact for rotations and uniform scale, which is what rigs use. DQS rotates
//! them with the blended rotation (and the inverse blended stretch). The meshes carry no
//! tangents, so there are none to skin.
//!
//! The vertex loop is flat over the CSR influences and runs on rayon in chunks of
//! [`CHUNK`] vertices; each output vertex depends only on its own inputs, so the result is
//! the same for any number of threads.

pub mod dqs;

use glam::{Affine3A, DAffine3, Mat3A, Vec3, Vec3A};
use rayon::prelude::*;

use crate::mesh::{MorphTerm, SkinnedMesh};
use dqs::{Antipodes, JointDq};

/// Vertices per parallel work item.
pub const CHUNK: usize = 2048;

/// How vertices follow their joints (defined beside the meshes, which may name the method
/// their file asks for).
pub use crate::mesh::Skinning;

/// World-space output of skinning one mesh.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SkinnedVertices {
    /// Skinned vertex positions, world space, one per mesh vertex.
    pub positions: Vec<Vec3>,
    /// Skinned unit normals, one per vertex; empty when the mesh has no normals.
    pub normals: Vec<Vec3>,
}

/// The skinning matrices of `mesh` for the given world joint matrices, in `f64`.
pub fn skinning_matrices_f64(mesh: &SkinnedMesh, world: &[DAffine3]) -> Vec<DAffine3> {
    mesh.joints.iter().zip(&mesh.inverse_bind).map(|(&j, ibm)| world[j] * *ibm).collect()
}

/// The skinning matrices of `mesh` for the given world joint matrices, in `f32`.
pub fn skinning_matrices(mesh: &SkinnedMesh, world: &[DAffine3]) -> Vec<Affine3A> {
    skinning_matrices_f64(mesh, world)
        .iter()
        .map(|m| Affine3A::from_cols_array(&m.to_cols_array().map(|x| x as f32)))
        .collect()
}

/// The per-joint data one method needs.
enum Palette {
    Matrices(Vec<Affine3A>),
    /// Dual quaternions; the flag says whether any joint has scale or shear; the antipodal
    /// alignment table when it is cheaper than the per-influence test.
    Dual(Vec<JointDq>, bool, Option<Antipodes>),
}

/// Stretch entries closer to the identity than this are treated as rigid (f32 noise).
const RIGID_TOLERANCE: f32 = 1e-5;

/// Skins `mesh` into `out`. `morph_weights` (one per morph target) are applied to the bind
/// pose first, as glTF requires.
pub fn skin(
    mesh: &SkinnedMesh,
    world: &[DAffine3],
    method: Skinning,
    morph_weights: &[f32],
    out: &mut SkinnedVertices,
) {
    let palette = match method {
        Skinning::Rigid | Skinning::Lbs => Palette::Matrices(skinning_matrices(mesh, world)),
        Skinning::Dqs => {
            let m64 = skinning_matrices_f64(mesh, world);
            let dq: Vec<JointDq> = m64
                .iter()
                .map(|m| {
                    // A singular skinning matrix (a joint scaled to zero) has no rotation:
                    // keep its translation and collapse through the stretch.
                    JointDq::from_affine(m).unwrap_or_else(|| {
                        let mut j = JointDq::from_affine(&DAffine3::from_translation(m.translation))
                            .expect("a translation is never singular");
                        j.stretch = Mat3A::from_cols_array(&m.matrix3.to_cols_array().map(|x| x as f32));
                        j
                    })
                })
                .collect();
            let scaled = dq.iter().any(|j| !j.is_rigid(RIGID_TOLERANCE));
            // `J^2` dot products once, against one per influence of every vertex.
            let table = (dq.len() * dq.len() <= mesh.influences.joint.len()).then(|| Antipodes::new(&dq));
            Palette::Dual(dq, scaled, table)
        }
    };
    let n = mesh.positions.len();
    let has_normals = mesh.normals.is_some();
    out.positions.clear();
    out.positions.resize(n, Vec3::ZERO);
    out.normals.clear();
    if has_normals {
        out.normals.resize(n, Vec3::ZERO);
    }
    let morphing = morph_weights.iter().any(|w| *w != 0.0) && !mesh.morph_targets.is_empty();
    // Each target's sub-shapes at its weight (the target itself times the weight, unless it
    // has in-between shapes), worked out once for all vertices.
    let terms: Vec<MorphTerm<'_>> = if morphing {
        mesh.morph_targets.iter().zip(morph_weights).flat_map(|(target, &w)| target.terms(w)).collect()
    } else {
        Vec::new()
    };
    let vertex = |v: usize| -> (Vec3, Vec3) {
        let (mut p, mut nrm) =
            (Vec3A::from(mesh.positions[v]), mesh.normals.as_ref().map_or(Vec3A::ZERO, |ns| Vec3A::from(ns[v])));
        for &(positions, normals, w) in &terms {
            p += Vec3A::from(positions[v]) * w;
            if let Some(tn) = normals {
                nrm += Vec3A::from(tn[v]) * w;
            }
        }
        let inf = &mesh.influences;
        let (a, b) = (inf.offsets[v] as usize, inf.offsets[v + 1] as usize);
        let (slots, weights) = (&inf.joint[a..b], &inf.weight[a..b]);
        match &palette {
            Palette::Matrices(m) => {
                let m = match method {
                    Skinning::Rigid => mesh.dominant_slot(v).map_or(Affine3A::IDENTITY, |s| m[s]),
                    _ => blend(m, slots, weights),
                };
                let n = if has_normals { m.matrix3.mul_vec3a(nrm).normalize_or_zero() } else { Vec3A::ZERO };
                (Vec3::from(m.transform_point3a(p)), Vec3::from(n))
            }
            Palette::Dual(dq, scaled, table) => {
                let (p, n) =
                    dqs::blend_aligned(dq, table.as_ref(), slots, weights, *scaled).transform(p, nrm, has_normals);
                (Vec3::from(p), Vec3::from(n))
            }
        }
    };
    if has_normals {
        out.positions.par_chunks_mut(CHUNK).zip(out.normals.par_chunks_mut(CHUNK)).enumerate().for_each(
            |(c, (ps, ns))| {
                for (k, (p, nn)) in ps.iter_mut().zip(ns.iter_mut()).enumerate() {
                    (*p, *nn) = vertex(c * CHUNK + k);
                }
            },
        );
    } else {
        out.positions.par_chunks_mut(CHUNK).enumerate().for_each(|(c, ps)| {
            for (k, p) in ps.iter_mut().enumerate() {
                *p = vertex(c * CHUNK + k).0;
            }
        });
    }
}

/// `sum_i w_i M_i` over the influences (identity when there are none).
#[inline]
fn blend(palette: &[Affine3A], slots: &[u16], weights: &[f32]) -> Affine3A {
    let mut m3 = Mat3A::ZERO;
    let mut t = Vec3A::ZERO;
    let mut total = 0.0;
    for (&s, &w) in slots.iter().zip(weights) {
        let m = &palette[s as usize];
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

    #[test]
    fn dqs_identity_and_single_influence_match_lbs() {
        let mesh = two_joint_mesh();
        let world = vec![DAffine3::IDENTITY, DAffine3::from_translation(DVec3::X)];
        let mut out = SkinnedVertices::default();
        skin(&mesh, &world, Skinning::Dqs, &[], &mut out);
        for (a, b) in out.positions.iter().zip(&mesh.positions) {
            assert!((*a - *b).length() < 1e-6);
        }
        // Pure rotation: the single-influence vertices land where LBS puts them.
        let world = vec![
            DAffine3::from_quat(DQuat::from_rotation_y(0.4)),
            DAffine3::from_rotation_translation(DQuat::from_rotation_z(1.2), DVec3::X),
        ];
        let mut lbs = SkinnedVertices::default();
        skin(&mesh, &world, Skinning::Lbs, &[], &mut lbs);
        skin(&mesh, &world, Skinning::Dqs, &[], &mut out);
        for v in [0, 2] {
            assert!((out.positions[v] - lbs.positions[v]).length() < 1e-5, "vertex {v}");
            assert!((out.normals[v] - lbs.normals[v]).length() < 1e-5, "normal {v}");
        }
        // Both joints fix the elbow point when only the elbow turns: so does their blend.
        let world =
            vec![DAffine3::IDENTITY, DAffine3::from_rotation_translation(DQuat::from_rotation_z(1.2), DVec3::X)];
        skin(&mesh, &world, Skinning::Dqs, &[], &mut out);
        assert!((out.positions[1] - Vec3::X).length() < 1e-6);
    }

    #[test]
    fn dqs_with_scaled_joint_applies_the_stretch() {
        let mesh = two_joint_mesh();
        // Joint 1 scaled 2x about its pivot at x = 1.
        let world = vec![
            DAffine3::IDENTITY,
            DAffine3::from_scale_rotation_translation(DVec3::splat(2.0), DQuat::IDENTITY, DVec3::X),
        ];
        let mut out = SkinnedVertices::default();
        skin(&mesh, &world, Skinning::Dqs, &[], &mut out);
        assert!((out.positions[2] - Vec3::new(3.0, 0.0, 0.0)).length() < 1e-5);
        // Half weight: stretch (1 + 2) / 2 = 1.5 and half the translation -1/2, as LBS does.
        assert!((out.positions[1] - Vec3::new(1.0, 0.0, 0.0)).length() < 1e-5);
        assert!((out.normals[2] - Vec3::Y).length() < 1e-5);
    }

    #[test]
    fn parallel_chunks_cover_every_vertex() {
        let n = CHUNK * 2 + 17;
        let lists: Vec<Vec<(u16, f32)>> =
            (0..n).map(|i| vec![(0, 1.0 - (i % 7) as f32 / 7.0), (1, (i % 7) as f32 / 7.0)]).collect();
        let (influences, _) = Influences::from_lists(&lists, 1e-3);
        let mesh = SkinnedMesh {
            positions: (0..n).map(|i| Vec3::new(i as f32 * 1e-3, 1.0, 0.0)).collect(),
            normals: None,
            influences,
            joints: vec![0, 1],
            inverse_bind: vec![DAffine3::IDENTITY; 2],
            ..Default::default()
        };
        let world = vec![DAffine3::IDENTITY, DAffine3::from_translation(DVec3::Z)];
        let mut out = SkinnedVertices::default();
        for method in [Skinning::Lbs, Skinning::Dqs] {
            skin(&mesh, &world, method, &[], &mut out);
            assert_eq!(out.positions.len(), n);
            for (i, p) in out.positions.iter().enumerate() {
                let w1 = mesh.influences.of(i).nth(1).map_or(0.0, |x| x.1);
                assert!((p.z - w1).abs() < 1e-5, "{method:?} vertex {i}");
            }
        }
    }
}
