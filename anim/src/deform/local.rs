//! Local volume and cross-sections per joint region: a global volume ratio hides a wrist
//! that collapsed while a belly bulged.
//!
//! **Regions.** Each vertex belongs to its dominant (heaviest) influence; each face to the
//! region most of its vertices belong to (its first vertex's on a three-way tie).
//!
//! **Local volume.** A region is an open patch of the surface, so it encloses nothing by
//! itself. Its volume is taken *relative to an apex on its bone*: the signed volume of the
//! cone that joins the patch to the apex `c`,
//! `V_r = 1/6 sum_{f in r} (p0 - c) . ((p1 - c) x (p2 - c))`,
//! the same signed-tetrahedron sum as the divergence-theorem volume of a closed mesh (Zhang &
//! Chen, ICIP 2001), but over a patch and from a chosen origin. For a closed mesh the regions'
//! cones fill the solid, up to the cones over the cuts between regions. The apex moves rigidly
//! with the region's joint (`c' = M_j c`, `M_j` its skinning matrix), so a region that only
//! follows its joint keeps `V_r` exactly, while a region that collapses toward its bone or
//! swells away from it changes `V_r`; the ratio to the bind pose is reported. The apex is the
//! point of the bone segment nearest the region's bind centroid. Regions whose rest cone is
//! too flat to measure (`|V| < 1e-2 A^(3/2)`, `A` the patch area: the apex lies almost in the
//! patch's plane) are not measured.
//!
//! **Cross-sections.** The bone of joint `j` runs from its origin to the mean of its skinned
//! children's origins (in bind space, `inverse(IBM)` translations), or to the region's
//! centroid for a leaf. The region's vertices are binned into [`SLABS`] slabs perpendicular
//! to the bone by their bind-pose position along it; a slab's radius is the mean distance of
//! its vertices to the bone line. Per frame the bone is moved with the joint and the radius
//! of the same vertices is measured again; the smallest ratio over the slabs is the bone's
//! cross-section ratio. This is the "minimum cross-section radius" of the project's notes
//! (§5.1): it falls to `|1 - 2w|` of the rest radius where LBS blends a 180° twist.

use glam::{DAffine3, DVec3, Vec3};
use rayon::prelude::*;

use crate::mesh::SkinnedMesh;
use crate::skeleton::Skeleton;

/// Slabs along each bone.
pub const SLABS: usize = 8;
/// Fewest vertices a slab needs to be measured.
const MIN_SLAB_VERTICES: usize = 3;

/// One slab of a bone: the vertices whose bind position falls in it.
#[derive(Debug, Clone, PartialEq)]
pub struct Slab {
    /// Centre of the slab along the bone, 0 at the joint, 1 at the bone's end.
    pub t: f64,
    pub vertices: Vec<u32>,
    pub rest_radius: f64,
}

/// The vertices and faces of one joint's region, with its bind-pose measurements.
#[derive(Debug, Clone, PartialEq)]
pub struct JointRegion {
    /// Skin slot and skeleton joint.
    pub slot: usize,
    pub joint: usize,
    pub faces: Vec<u32>,
    /// Apex of the volume cone, bind space.
    pub apex: DVec3,
    /// The bone segment in bind space, when it has a length.
    pub bone: Option<(DVec3, DVec3)>,
    pub rest_volume: f64,
    /// Whether the rest cone is thick enough to measure.
    pub measurable: bool,
    pub slabs: Vec<Slab>,
}

/// The regions of one mesh.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LocalRegions {
    /// Face -> index into `regions` (`u32::MAX`: a face without influences).
    pub face_region: Vec<u32>,
    pub regions: Vec<JointRegion>,
}

/// One frame's measurement of a region.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RegionMeasure {
    /// `V_r / V_r(rest)`; `None` for a region that is not measurable.
    pub volume_ratio: Option<f64>,
    /// Smallest slab radius ratio and where along the bone it is.
    pub min_radius: Option<(f64, f64)>,
}

fn cone_volume(positions: &[Vec3], indices: &[[u32; 3]], faces: &[u32], c: DVec3) -> f64 {
    faces
        .iter()
        .map(|&f| {
            let p = indices[f as usize].map(|i| positions[i as usize].as_dvec3() - c);
            p[0].dot(p[1].cross(p[2]))
        })
        .sum::<f64>()
        / 6.0
}

fn distance_to_line(p: DVec3, a: DVec3, b: DVec3) -> f64 {
    let d = b - a;
    let t = (p - a).dot(d) / d.length_squared();
    (p - (a + d * t)).length()
}

fn mean_radius(positions: &[Vec3], vertices: &[u32], a: DVec3, b: DVec3) -> f64 {
    vertices.iter().map(|&v| distance_to_line(positions[v as usize].as_dvec3(), a, b)).sum::<f64>()
        / vertices.len() as f64
}

impl LocalRegions {
    /// The regions of `mesh` in its bind pose.
    pub fn new(mesh: &SkinnedMesh, skeleton: &Skeleton) -> LocalRegions {
        let slots = mesh.joints.len();
        let vertex_slot: Vec<Option<usize>> = (0..mesh.positions.len()).map(|v| mesh.dominant_slot(v)).collect();
        let origin: Vec<DVec3> = mesh.inverse_bind.iter().map(|m| m.inverse().translation).collect();
        let mut slot_region = vec![u32::MAX; slots];
        let mut regions: Vec<JointRegion> = Vec::new();
        let mut face_region = Vec::with_capacity(mesh.indices.len());
        for (f, t) in mesh.indices.iter().enumerate() {
            let s = t.map(|v| vertex_slot[v as usize]);
            let pick = if s[1] == s[2] && s[1] != s[0] { s[1] } else { s[0] };
            let Some(slot) = pick.or(s[1]).or(s[2]) else {
                face_region.push(u32::MAX);
                continue;
            };
            if slot_region[slot] == u32::MAX {
                slot_region[slot] = regions.len() as u32;
                regions.push(JointRegion {
                    slot,
                    joint: mesh.joints[slot],
                    faces: Vec::new(),
                    apex: DVec3::ZERO,
                    bone: None,
                    rest_volume: 0.0,
                    measurable: false,
                    slabs: Vec::new(),
                });
            }
            regions[slot_region[slot] as usize].faces.push(f as u32);
            face_region.push(slot_region[slot]);
        }
        let mut region_vertices: Vec<Vec<u32>> = vec![Vec::new(); regions.len()];
        for (v, s) in vertex_slot.iter().enumerate() {
            if let Some(s) = s
                && slot_region[*s] != u32::MAX
            {
                region_vertices[slot_region[*s] as usize].push(v as u32);
            }
        }
        for (r, verts) in regions.iter_mut().zip(&region_vertices) {
            let centroid = if verts.is_empty() {
                origin[r.slot]
            } else {
                verts.iter().map(|&v| mesh.positions[v as usize].as_dvec3()).sum::<DVec3>() / verts.len() as f64
            };
            let children: Vec<DVec3> = skeleton
                .children(r.joint)
                .filter_map(|c| mesh.joints.iter().position(|&j| j == c))
                .map(|s| origin[s])
                .collect();
            let a = origin[r.slot];
            let b = if children.is_empty() { centroid } else { children.iter().sum::<DVec3>() / children.len() as f64 };
            let extent =
                verts.iter().map(|&v| (mesh.positions[v as usize].as_dvec3() - centroid).length()).fold(0.0, f64::max);
            r.bone = ((b - a).length() > 1e-3 * extent.max(1e-9)).then_some((a, b));
            r.apex = match r.bone {
                Some((a, b)) => {
                    let d = b - a;
                    a + d * ((centroid - a).dot(d) / d.length_squared()).clamp(0.0, 1.0)
                }
                None => centroid,
            };
            r.rest_volume = cone_volume(&mesh.positions, &mesh.indices, &r.faces, r.apex);
            let area: f64 = r
                .faces
                .iter()
                .map(|&f| {
                    let p = mesh.indices[f as usize].map(|i| mesh.positions[i as usize].as_dvec3());
                    (p[1] - p[0]).cross(p[2] - p[0]).length() * 0.5
                })
                .sum();
            r.measurable = r.faces.len() >= 4 && r.rest_volume.abs() >= 1e-2 * area.powf(1.5) && area > 0.0;
            if let Some((a, b)) = r.bone {
                let d = b - a;
                let mut bins: Vec<Vec<u32>> = vec![Vec::new(); SLABS];
                for &v in verts {
                    let t = (mesh.positions[v as usize].as_dvec3() - a).dot(d) / d.length_squared();
                    if (0.0..1.0).contains(&t) {
                        bins[((t * SLABS as f64) as usize).min(SLABS - 1)].push(v);
                    }
                }
                r.slabs = bins
                    .into_iter()
                    .enumerate()
                    .filter(|(_, vs)| vs.len() >= MIN_SLAB_VERTICES)
                    .map(|(k, vs)| Slab {
                        t: (k as f64 + 0.5) / SLABS as f64,
                        rest_radius: mean_radius(&mesh.positions, &vs, a, b),
                        vertices: vs,
                    })
                    .filter(|s| s.rest_radius > 1e-6 * d.length())
                    .collect();
            }
        }
        LocalRegions { face_region, regions }
    }

    /// Measures every region on skinned `positions`; `palette` are the mesh's skinning
    /// matrices (`world[joint] * inverse_bind`, slot order).
    pub fn measure(&self, positions: &[Vec3], indices: &[[u32; 3]], palette: &[DAffine3]) -> Vec<RegionMeasure> {
        self.regions
            .par_iter()
            .map(|r| {
                let m = &palette[r.slot];
                let volume_ratio = r
                    .measurable
                    .then(|| cone_volume(positions, indices, &r.faces, m.transform_point3(r.apex)) / r.rest_volume);
                let min_radius = r.bone.and_then(|(a, b)| {
                    let (a, b) = (m.transform_point3(a), m.transform_point3(b));
                    if (b - a).length_squared() == 0.0 {
                        return None;
                    }
                    r.slabs
                        .iter()
                        .map(|s| (mean_radius(positions, &s.vertices, a, b) / s.rest_radius, s.t))
                        .min_by(|x, y| x.0.total_cmp(&y.0))
                });
                RegionMeasure { volume_ratio, min_radius }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::deform::testmesh::{Tube, two_bone_pose, two_bone_tube};
    use crate::skinning::{SkinnedVertices, Skinning, skin, skinning_matrices_f64};
    use glam::DQuat;

    #[test]
    fn regions_follow_their_joints_and_rigid_motion_keeps_them() {
        let t = Tube { rings: 17, segments: 12, ..Default::default() };
        let (skeleton, mesh) = two_bone_tube(&t, 0.5);
        let regions = LocalRegions::new(&mesh, &skeleton);
        assert_eq!(regions.regions.len(), 2);
        assert!(regions.regions.iter().all(|r| r.measurable && r.rest_volume > 0.0));
        assert_eq!(regions.regions[0].bone.map(|b| b.1), Some(DVec3::new(1.0, 0.0, 0.0)));
        assert!(!regions.regions[0].slabs.is_empty());
        // Move the whole tube rigidly: every ratio stays 1.
        let m = DAffine3::from_rotation_translation(DQuat::from_rotation_y(0.7), DVec3::new(3.0, -1.0, 2.0));
        let world = vec![m, m * DAffine3::from_translation(DVec3::X)];
        let mut out = SkinnedVertices::default();
        skin(&mesh, &world, Skinning::Lbs, &[], &mut out);
        for r in regions.measure(&out.positions, &mesh.indices, &skinning_matrices_f64(&mesh, &world)) {
            assert!((r.volume_ratio.unwrap() - 1.0).abs() < 1e-5);
            assert!((r.min_radius.unwrap().0 - 1.0).abs() < 1e-5);
        }
        // A 90 degree LBS twist shrinks the joint's ring toward cos 45.
        let world = two_bone_pose(&t, DQuat::from_rotation_x(std::f64::consts::FRAC_PI_2));
        skin(&mesh, &world, Skinning::Lbs, &[], &mut out);
        let ms = regions.measure(&out.positions, &mesh.indices, &skinning_matrices_f64(&mesh, &world));
        assert!(ms[0].min_radius.unwrap().0 < 0.8);
    }
}
