//! Local volume and cross-sections per joint region: a global volume ratio hides a wrist
//! that collapsed while a belly bulged.
//!
//! **Regions.** Each vertex belongs to its dominant (heaviest) influence; a face to the
//! region of its vertices' deepest joint (so region cuts follow mesh edges).
//!
//! **Local volume.** A region is an open patch of the surface and encloses nothing by itself.
//! It is cut into [`SLABS`] slabs along its bone (each face in the lowest slab of its bind-pose
//! vertices, so that a cut follows mesh edges), and
//! every slab is closed at its cuts ([`ClosedCells`]): the slabs' volumes, and so the
//! regions', add up to the mesh's volume on every frame, junctions of three or more slabs
//! included. Per region the check reports the whole region's ratio to the bind pose and its
//! most changed slab: a twist that collapses a narrow blend zone loses much of one slab
//! while the region as a whole loses little. Slabs too flat to measure (`V < 1e-2 A^(3/2)`,
//! `A` their area, caps included: a sheet, not a solid), too small (under a quarter of an
//! even share of their region's volume), not exactly closed (open edges of the mesh) or
//! closed in part by cones to a junction network's apex (see [`ClosedCells::coned`]: their
//! volume holds a share of the body's interior that moves with junctions elsewhere; on Fox
//! and CesiumMan such cells read 40% to 130% on a walk) are folded into the region's ratio
//! but not judged alone, and a region with such a cell is not judged.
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

use super::cells::{ClosedCells, NO_CELL};
use super::intersect::Welding;
use crate::mesh::SkinnedMesh;
use crate::skeleton::Skeleton;

/// Slabs along each bone (for cross-sections and for local volume).
pub const SLABS: usize = 8;
/// Fewest vertices a slab needs for its cross-section to be measured.
const MIN_SLAB_VERTICES: usize = 3;
/// Fewest faces a volume slab needs to be judged alone.
const MIN_CELL_FACES: usize = 8;

/// One slab of a bone: the vertices whose bind position falls in it.
#[derive(Debug, Clone, PartialEq)]
pub struct Slab {
    /// Centre of the slab along the bone, 0 at the joint, 1 at the bone's end.
    pub t: f64,
    /// Region vertices whose bind position falls in this slab.
    pub vertices: Vec<u32>,
    /// Bind-pose mean distance of those vertices to the bone line (rig units).
    pub rest_radius: f64,
}

/// One closed volume slab of a region.
#[derive(Debug, Clone, PartialEq)]
pub struct VolumeSlab {
    /// Index into the mesh's closed cells.
    pub cell: u32,
    /// Centre of the slab along the bone (0.5 for a region without a bone).
    pub t: f64,
    /// Bind-pose volume of the slab closed at its cuts (rig units cubed).
    pub rest_volume: f64,
    /// Whether the slab is judged on its own (thick and large enough).
    pub judged: bool,
}

/// The vertices and faces of one joint's region, with its bind-pose measurements.
#[derive(Debug, Clone, PartialEq)]
pub struct JointRegion {
    /// Skin slot of the region's joint (an index into the mesh's `joints`).
    pub slot: usize,
    /// Skeleton index of the region's joint.
    pub joint: usize,
    /// Indices of the mesh faces in the region.
    pub faces: Vec<u32>,
    /// The bone segment in bind space, when it has a length.
    pub bone: Option<(DVec3, DVec3)>,
    /// Bind-pose volume of the region closed at its cuts (the sum of its slabs').
    pub rest_volume: f64,
    /// Whether the region is thick enough to measure.
    pub measurable: bool,
    /// The region's closed volume slabs along its bone.
    pub volume_slabs: Vec<VolumeSlab>,
    /// The cross-section slabs along the bone (only those with enough vertices).
    pub slabs: Vec<Slab>,
}

/// The regions of one mesh.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LocalRegions {
    /// Face -> index into `regions` (`u32::MAX`: a face without influences).
    pub face_region: Vec<u32>,
    /// Face -> closed cell (a volume slab of its region), [`NO_CELL`] without influences.
    pub face_cell: Vec<u32>,
    /// Cell -> (region, index into the region's `volume_slabs`).
    pub cell_slab: Vec<(u32, u32)>,
    /// The closed cells (volume slabs of every region) the mesh's faces are partitioned into.
    pub cells: ClosedCells,
    /// The regions, one per joint that some face belongs to, in order of their first face.
    pub regions: Vec<JointRegion>,
}

/// One frame's measurement of a region.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RegionMeasure {
    /// `V_r / V_r(rest)` of the whole region closed at its cuts; `None` when not measurable.
    pub volume_ratio: Option<f64>,
    /// The judged slab whose volume changed most: its ratio and where along the bone it is.
    pub worst_slab: Option<(f64, f64)>,
    /// Smallest slab radius ratio and where along the bone it is.
    pub min_radius: Option<(f64, f64)>,
}

impl RegionMeasure {
    /// The ratio the local volume check judges: the worst slab's, else the region's.
    pub fn judged_ratio(&self) -> Option<(f64, Option<f64>)> {
        match (self.worst_slab, self.volume_ratio) {
            (Some((s, t)), Some(r)) if (s - 1.0).abs() >= (r - 1.0).abs() => Some((s, Some(t))),
            (Some((s, t)), None) => Some((s, Some(t))),
            (_, Some(r)) => Some((r, None)),
            (None, None) => None,
        }
    }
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

/// Thick enough to hold a volume: `V >= 1e-2 A^(3/2)` (a sphere has 0.094).
fn thick(volume: f64, area: f64) -> bool {
    area > 0.0 && volume >= 1e-2 * area.powf(1.5)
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
            // A face whose vertices belong to several regions goes to the one of the deepest
            // joint (the largest index: children come after parents), so the cut between a
            // parent's region and its child's follows mesh edges instead of zigzagging.
            let pick = t.iter().filter_map(|&v| vertex_slot[v as usize]).max_by_key(|&s| mesh.joints[s]);
            let Some(slot) = pick else {
                face_region.push(u32::MAX);
                continue;
            };
            if slot_region[slot] == u32::MAX {
                slot_region[slot] = regions.len() as u32;
                regions.push(JointRegion {
                    slot,
                    joint: mesh.joints[slot],
                    faces: Vec::new(),
                    bone: None,
                    rest_volume: 0.0,
                    measurable: false,
                    volume_slabs: Vec::new(),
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
        let bind = |v: u32| mesh.positions[v as usize].as_dvec3();
        // Bones, cross-section slabs, and each face's volume slab along its region's bone.
        let mut face_cell = vec![NO_CELL; mesh.indices.len()];
        let mut cell_slab: Vec<(u32, u32)> = Vec::new();
        for (ri, (r, verts)) in regions.iter_mut().zip(&region_vertices).enumerate() {
            let centroid = if verts.is_empty() {
                origin[r.slot]
            } else {
                verts.iter().map(|&v| bind(v)).sum::<DVec3>() / verts.len() as f64
            };
            let children: Vec<DVec3> = skeleton
                .children(r.joint)
                .filter_map(|c| mesh.joints.iter().position(|&j| j == c))
                .map(|s| origin[s])
                .collect();
            let a = origin[r.slot];
            let b = if children.is_empty() { centroid } else { children.iter().sum::<DVec3>() / children.len() as f64 };
            let extent = verts.iter().map(|&v| (bind(v) - centroid).length()).fold(0.0, f64::max);
            r.bone = ((b - a).length() > 1e-3 * extent.max(1e-9)).then_some((a, b));
            let slab_of = |p: DVec3| match r.bone {
                Some((a, b)) => {
                    let d = b - a;
                    let t = (p - a).dot(d) / d.length_squared();
                    (t * SLABS as f64).floor().clamp(0.0, SLABS as f64 - 1.0) as usize
                }
                None => 0,
            };
            let mut slab_cell = [NO_CELL; SLABS];
            for &f in &r.faces {
                // The lowest slab of the face's vertices: on a mesh of rings the cut then runs
                // along one ring instead of zigzagging between two.
                let k = mesh.indices[f as usize].iter().map(|&v| slab_of(bind(v))).min().unwrap_or(0);
                if slab_cell[k] == NO_CELL {
                    slab_cell[k] = cell_slab.len() as u32;
                    cell_slab.push((ri as u32, 0));
                    let t = if r.bone.is_some() { (k as f64 + 0.5) / SLABS as f64 } else { 0.5 };
                    r.volume_slabs.push(VolumeSlab { cell: slab_cell[k], t, rest_volume: 0.0, judged: false });
                }
                face_cell[f as usize] = slab_cell[k];
            }
            r.volume_slabs.sort_by(|x, y| x.t.total_cmp(&y.t));
            for (i, s) in r.volume_slabs.iter().enumerate() {
                cell_slab[s.cell as usize].1 = i as u32;
            }
            if let Some((a, b)) = r.bone {
                let d = b - a;
                let mut bins: Vec<Vec<u32>> = vec![Vec::new(); SLABS];
                for &v in verts {
                    let t = (bind(v) - a).dot(d) / d.length_squared();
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
        let welded = Welding::new(&mesh.positions).triangles(&mesh.indices);
        let cells = ClosedCells::new(&mesh.indices, &welded, &face_cell, cell_slab.len());
        let volumes = cells.volumes(&mesh.positions, &mesh.indices);
        let areas = cells.areas(&mesh.positions, &mesh.indices);
        // A cell measures itself when its caps close it exactly and none of them is a cone
        // to a junction network's apex (whose share moves with junctions elsewhere).
        let closed: Vec<bool> = cells.exactly_closed().iter().zip(cells.coned()).map(|(&c, k)| c && !k).collect();
        for r in &mut regions {
            r.rest_volume = r.volume_slabs.iter().map(|s| volumes[s.cell as usize]).sum();
            let area: f64 = r.volume_slabs.iter().map(|s| areas[s.cell as usize]).sum();
            // Only a region whose cells measure themselves has a volume that means something
            // (see `cells`: open mesh edges, cones to a junction network's apex).
            r.measurable = r.faces.len() >= 4
                && thick(r.rest_volume, area)
                && r.volume_slabs.iter().all(|s| closed[s.cell as usize]);
            let share = r.rest_volume / r.volume_slabs.len().max(1) as f64;
            for s in &mut r.volume_slabs {
                let c = s.cell as usize;
                s.rest_volume = volumes[c];
                s.judged = r.measurable
                    && closed[c]
                    && cells.cells[c].faces.len() >= MIN_CELL_FACES
                    && thick(volumes[c], areas[c])
                    && volumes[c] >= 0.25 * share;
            }
        }
        LocalRegions { face_region, face_cell, cell_slab, cells, regions }
    }

    /// Each region's volume scale under `palette`: the determinant of its joint's skinning
    /// matrix. A rig may scale a joint on purpose (bind matrices that size instanced copies of
    /// one mesh, squash and stretch); the volume a skin keeps then is `det * V(bind)`, and
    /// only a departure from that is a skinning artifact. 1 for rotations and translations.
    pub fn region_scales(&self, palette: &[DAffine3]) -> Vec<f64> {
        self.regions.iter().map(|r| palette.get(r.slot).map_or(1.0, |m| m.matrix3.determinant())).collect()
    }

    /// Each face's volume scale (its region's, see [`LocalRegions::region_scales`]; 1 for a
    /// face without influences).
    pub fn face_scales(&self, palette: &[DAffine3]) -> Vec<f64> {
        let scales = self.region_scales(palette);
        self.face_region.iter().map(|&r| scales.get(r as usize).copied().unwrap_or(1.0)).collect()
    }

    /// Each closed cell's volume ratio to the bind pose, scaled by its region's volume scale
    /// (`None` for cells not judged).
    pub fn cell_ratios(&self, volumes: &[f64], palette: &[DAffine3]) -> Vec<Option<f64>> {
        let scales = self.region_scales(palette);
        self.cell_slab
            .iter()
            .zip(volumes)
            .map(|(&(r, s), v)| {
                let slab = &self.regions[r as usize].volume_slabs[s as usize];
                slab.judged.then(|| v / (slab.rest_volume * scales[r as usize]))
            })
            .collect()
    }

    /// Each face's volume ratio for display: its slab's when judged, else its region's.
    pub fn face_ratios(&self, volumes: &[f64], measures: &[RegionMeasure], palette: &[DAffine3]) -> Vec<Option<f64>> {
        let cells = self.cell_ratios(volumes, palette);
        self.face_cell
            .iter()
            .zip(&self.face_region)
            .map(|(&c, &r)| {
                cells
                    .get(c as usize)
                    .copied()
                    .flatten()
                    .or_else(|| measures.get(r as usize).and_then(|m| m.volume_ratio))
            })
            .collect()
    }

    /// The closed cells' volumes on skinned `positions`.
    pub fn cell_volumes(&self, positions: &[Vec3], indices: &[[u32; 3]]) -> Vec<f64> {
        self.cells.volumes(positions, indices)
    }

    /// Measures every region on skinned `positions`; `palette` are the mesh's skinning
    /// matrices (`world[joint] * inverse_bind`, slot order).
    pub fn measure(&self, positions: &[Vec3], indices: &[[u32; 3]], palette: &[DAffine3]) -> Vec<RegionMeasure> {
        let volumes = self.cell_volumes(positions, indices);
        self.measure_with(positions, &volumes, palette)
    }

    /// [`LocalRegions::measure`] with the cells' volumes already computed.
    pub fn measure_with(&self, positions: &[Vec3], volumes: &[f64], palette: &[DAffine3]) -> Vec<RegionMeasure> {
        self.regions
            .par_iter()
            .map(|r| {
                let m = &palette[r.slot];
                // Volumes against what the joint's own scale leaves (`region_scales`), radii
                // against its cube root (a uniform scale's effect on a length).
                let scale = m.matrix3.determinant();
                let length_scale = scale.abs().cbrt();
                let volume_ratio = r.measurable.then(|| {
                    r.volume_slabs.iter().map(|s| volumes[s.cell as usize]).sum::<f64>() / (r.rest_volume * scale)
                });
                let worst_slab = r
                    .volume_slabs
                    .iter()
                    .filter(|s| s.judged)
                    .map(|s| (volumes[s.cell as usize] / (s.rest_volume * scale), s.t))
                    .max_by(|x, y| (x.0 - 1.0).abs().total_cmp(&(y.0 - 1.0).abs()));
                let min_radius = r.bone.and_then(|(a, b)| {
                    let (a, b) = (m.transform_point3(a), m.transform_point3(b));
                    if (b - a).length_squared() == 0.0 {
                        return None;
                    }
                    r.slabs
                        .iter()
                        .map(|s| (mean_radius(positions, &s.vertices, a, b) / (s.rest_radius * length_scale), s.t))
                        .min_by(|x, y| x.0.total_cmp(&y.0))
                });
                RegionMeasure { volume_ratio, worst_slab, min_radius }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::deform::testmesh::{Tube, two_bone_pose, two_bone_tube};
    use crate::deform::volume::signed_volume;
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

    fn twisted(blend: f32, method: Skinning, degrees: f64) -> (LocalRegions, Vec<RegionMeasure>, f64) {
        let t = Tube { rings: 161, segments: 24, ..Default::default() };
        let (skeleton, mesh) = two_bone_tube(&t, blend);
        let regions = LocalRegions::new(&mesh, &skeleton);
        let world = two_bone_pose(&t, DQuat::from_rotation_x(degrees.to_radians()));
        let mut out = SkinnedVertices::default();
        skin(&mesh, &world, method, &[], &mut out);
        let ms = regions.measure(&out.positions, &mesh.indices, &skinning_matrices_f64(&mesh, &world));
        let global = signed_volume(&out.positions, &mesh.indices) / signed_volume(&mesh.positions, &mesh.indices);
        (regions, ms, global)
    }

    #[test]
    fn region_volumes_add_up_to_the_mesh() {
        for (blend, method, degrees) in
            [(0.6, Skinning::Lbs, 0.0f64), (0.6, Skinning::Lbs, 170.0), (0.2, Skinning::Dqs, 120.0)]
        {
            let t = Tube { rings: 81, segments: 24, ..Default::default() };
            let (skeleton, mesh) = two_bone_tube(&t, blend);
            let regions = LocalRegions::new(&mesh, &skeleton);
            let rest: f64 = regions.regions.iter().map(|r| r.rest_volume).sum();
            let whole = signed_volume(&mesh.positions, &mesh.indices);
            assert!((rest - whole).abs() < 1e-9 * whole, "{rest} vs {whole}");
            let world = two_bone_pose(&t, DQuat::from_rotation_x(degrees.to_radians()));
            let mut out = SkinnedVertices::default();
            skin(&mesh, &world, method, &[], &mut out);
            let cells = regions.cell_volumes(&out.positions, &mesh.indices);
            let now = signed_volume(&out.positions, &mesh.indices);
            assert!((cells.iter().sum::<f64>() - now).abs() < 1e-6 * whole, "{method:?} {degrees}");
        }
    }

    /// The candy wrapper (Kavan et al. 2008, Fig. 2): a 170 degree twist under LBS, blended
    /// over a wide (30% of the tube) and a narrow (10%) zone, fails the 10% local volume
    /// limit; DQS passes it. (Rings 1/160 of the tube apart, so the narrow zone twists them
    /// ~11 degrees apart: DQS keeps the vertices' radius, but the triangles between rings
    /// twisted far apart are chords that cut inside the tube and do lose volume, ~6% for
    /// 28 degrees.)
    #[test]
    fn lbs_twist_fails_the_local_check_and_dqs_passes() {
        for blend in [0.6, 0.2] {
            let (_, lbs, global) = twisted(blend, Skinning::Lbs, 170.0);
            let worst = lbs.iter().filter_map(|m| m.judged_ratio()).map(|(r, _)| r).fold(1.0, f64::min);
            assert!(worst < 0.9, "blend {blend}: LBS worst slab {worst} (global {global}): {lbs:?}");
            let (_, dqs, _) = twisted(blend, Skinning::Dqs, 170.0);
            eprintln!("blend {blend}: LBS {lbs:?}\n  DQS {dqs:?}");
            for m in &dqs {
                let (r, _) = m.judged_ratio().unwrap();
                assert!((r - 1.0).abs() < 0.05, "blend {blend}: DQS {m:?}");
                assert!((m.volume_ratio.unwrap() - 1.0).abs() < 0.01, "blend {blend}: DQS {m:?}");
            }
        }
        // The wide zone: the whole mesh loses volume, and so do both regions as wholes.
        let (_, lbs, global) = twisted(0.6, Skinning::Lbs, 170.0);
        assert!(global < 0.9, "{global}");
        assert!(lbs.iter().all(|m| m.volume_ratio.unwrap() < 0.92), "{lbs:?}");
    }
}
