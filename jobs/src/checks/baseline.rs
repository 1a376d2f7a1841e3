//! What the checks compare a frame against: the rig's rest pose, measured once per job.

use std::collections::{BTreeSet, HashMap, HashSet};

use anim::deform::{LocalRegions, MeshBvh, Parts, RestTree, Welding};
use anim::skinning::{SkinnedVertices, Skinning, skin};
use anim::{Pose, Rig, forward_kinematics};
use glam::DAffine3;

use super::{list, mesh_label};

/// Rest-pose facts about one mesh.
#[derive(Debug, Clone)]
pub(crate) struct MeshBaseline {
    /// The mesh's triangles with coincident vertices welded (seams closed), so volumes and
    /// connected parts see one surface.
    pub welded: Vec<[u32; 3]>,
    /// The connected parts of the welded mesh, and which of them are closed.
    pub parts: Parts,
    /// Bind-pose volume of the closed parts.
    pub rest_volume: f64,
    /// The mesh split into per-joint regions, with their rest volumes and cross-sections.
    pub regions: LocalRegions,
    /// Self-intersecting pairs of the rest pose within one connected part.
    pub rest_pairs: HashSet<(u32, u32)>,
    /// Pairs of connected parts `(p, q)`, `p < q`, that interpenetrate in the rest pose.
    pub rest_part_pairs: HashSet<(u32, u32)>,
    /// Each face's joint (its local region's), `u32::MAX` for a face without influences.
    pub face_joint: Vec<u32>,
    /// The rest pose's self-intersection curve length per pair of joints (see
    /// [`MeshBaseline::joint_pair`]): where a rig crosses itself at rest (a lip inside a
    /// mouth), the crossing moves to neighbouring triangles as the joint turns; what counts
    /// per frame is the length beyond this, per joint pair, not the pairs that are new.
    pub rest_joint_pair_length: HashMap<(u32, u32), f64>,
    /// Pairs of joints `(a, b)`, `a < b`, whose regions touch on the skin (share a vertex).
    pub touching_joints: HashSet<(u32, u32)>,
    /// The rest pose's BVH over the triangles, refit to each frame by the intersection check.
    pub rest_tree: RestTree,
}

impl MeshBaseline {
    /// The unordered pair of joints of faces `i` and `j`.
    pub(crate) fn joint_pair(&self, (i, j): (u32, u32)) -> (u32, u32) {
        let (a, b) = (self.face_joint[i as usize], self.face_joint[j as usize]);
        (a.min(b), a.max(b))
    }

    /// Whether a crossing between joints `a` and `b` is the skin folding onto itself (one
    /// region, or two regions that touch on the skin: an armpit, the back of a knee, two
    /// capsules meeting at a joint) rather than one body part passing into another that is
    /// elsewhere on the skin (a hand into a thigh).
    pub(crate) fn is_fold(&self, (a, b): (u32, u32)) -> bool {
        a == b || self.touching_joints.contains(&(a.min(b), a.max(b)))
    }

    /// Whether faces `i` and `j` lie in two connected parts that interpenetrate at rest
    /// (parts built to overlap, such as the capsules of a generated skin at its joints).
    pub(crate) fn parts_overlap_at_rest(&self, (i, j): (u32, u32)) -> bool {
        let (p, q) = (self.parts.face_part[i as usize], self.parts.face_part[j as usize]);
        p != q && self.rest_part_pairs.contains(&(p.min(q), p.max(q)))
    }
}

/// Rest-pose facts the checks compare against, computed once per job.
#[derive(Debug, Clone)]
pub(crate) struct CheckBaseline {
    /// Per rig mesh, indexed like `rig.meshes`.
    pub meshes: Vec<MeshBaseline>,
    /// Parts of different meshes that interpenetrate in the rest pose, as
    /// `(mesh a, part of a, mesh b, part of b)`, `a < b`: any intersection between them is
    /// the rig's own (an eye in its head, a layer of clothing).
    pub rest_cross: HashSet<(usize, u32, usize, u32)>,
    /// The model's size: the diagonal of its rest-pose bounding box (all meshes). The
    /// intersection severity is the intersection curves' length relative to it.
    pub model_size: f64,
}

impl CheckBaseline {
    /// The baseline: bind-pose volumes and regions, and the intersections of the rig's rest
    /// pose skinned with `skinning` (or the mesh's entry of `per_mesh`).
    pub(crate) fn with_skinning(rig: &Rig, per_mesh: &[Option<Skinning>], skinning: Skinning) -> Self {
        let pose = Pose::rest(&rig.skeleton);
        let mut world = Vec::new();
        forward_kinematics(&rig.skeleton, &pose.local, DAffine3::IDENTITY, &mut world);
        let skinned: Vec<SkinnedVertices> = rig
            .meshes
            .iter()
            .enumerate()
            .map(|(i, m)| {
                let mut out = SkinnedVertices::default();
                let method = per_mesh.get(i).copied().flatten().unwrap_or(skinning);
                skin(m, &world, method, &m.default_morph_weights, &mut out);
                out
            })
            .collect();
        let mut meshes = Vec::with_capacity(rig.meshes.len());
        for (m, sk) in rig.meshes.iter().zip(&skinned) {
            let welded = Welding::new(&m.positions).triangles(&m.indices);
            let parts = Parts::new(&welded);
            let rest_volume = parts.closed_volume(&m.positions, &m.indices);
            let mut rest_pairs = HashSet::new();
            let mut rest_part_pairs = HashSet::new();
            let bvh = MeshBvh::new(&sk.positions, &m.indices);
            for (i, j) in bvh.self_intersections(&welded) {
                let (p, q) = (parts.face_part[i as usize], parts.face_part[j as usize]);
                if p == q {
                    rest_pairs.insert((i, j));
                } else {
                    rest_part_pairs.insert((p.min(q), p.max(q)));
                }
            }
            let regions = LocalRegions::new(m, &rig.skeleton);
            let face_joint: Vec<u32> = regions
                .face_region
                .iter()
                .map(|&r| regions.regions.get(r as usize).map_or(u32::MAX, |r| r.joint as u32))
                .collect();
            let mut b = MeshBaseline {
                welded,
                parts,
                rest_volume,
                regions,
                rest_pairs,
                rest_part_pairs,
                face_joint,
                rest_joint_pair_length: HashMap::new(),
                touching_joints: HashSet::new(),
                rest_tree: RestTree::new(&sk.positions, &m.indices),
            };
            b.touching_joints = touching_joints(&b.welded, &b.face_joint);
            let mut by_joints: HashMap<(u32, u32), Vec<(u32, u32)>> = HashMap::new();
            for &p in &b.rest_pairs {
                by_joints.entry(b.joint_pair(p)).or_default().push(p);
            }
            b.rest_joint_pair_length = by_joints.into_iter().map(|(k, ps)| (k, bvh.curve_length(&bvh, &ps))).collect();
            meshes.push(b);
        }
        let rest_cross = cross_pairs(rig, &skinned)
            .into_iter()
            .map(|(a, b, i, j)| (a, meshes[a].parts.face_part[i as usize], b, meshes[b].parts.face_part[j as usize]))
            .collect();
        // The model's size in its rest pose (bind-space positions may be scaled copies).
        let (lo, hi) = skinned
            .iter()
            .flat_map(|s| &s.positions)
            .filter(|p| p.is_finite())
            .fold((glam::Vec3::INFINITY, glam::Vec3::NEG_INFINITY), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
        let model_size = if lo.x <= hi.x { (hi - lo).as_dvec3().length() } else { 0.0 };
        CheckBaseline { meshes, rest_cross, model_size }
    }

    /// Warnings about what the checks cannot measure and what the rest pose already has.
    pub(crate) fn notes(&self, rig: &Rig) -> Vec<String> {
        let mut notes = Vec::new();
        for (b, m) in self.meshes.iter().zip(&rig.meshes) {
            let name = mesh_label(m);
            if b.parts.open > 0 {
                notes.push(format!(
                    "mesh '{name}' is open ({} boundary edges, {} open part(s)): {}",
                    b.parts.boundary_edges,
                    b.parts.open,
                    if b.parts.closed.is_empty() {
                        "its volume is not checked".to_string()
                    } else {
                        format!("its volume is measured on its {} closed part(s)", b.parts.closed.len())
                    }
                ));
            } else if b.rest_volume.abs() < 1e-12 {
                notes.push(format!("mesh '{name}' encloses no volume: its volume is not checked"));
            }
            if !b.rest_pairs.is_empty() {
                let faces: BTreeSet<u32> = b.rest_pairs.iter().flat_map(|p| [p.0, p.1]).collect();
                notes.push(format!(
                    "mesh '{name}' intersects itself in the rest pose ({} triangle pairs, faces {}): the rig's own, \
                     not counted per frame",
                    b.rest_pairs.len(),
                    list(faces.iter())
                ));
            }
            if !b.rest_part_pairs.is_empty() {
                let mut pp: Vec<_> = b.rest_part_pairs.iter().copied().collect();
                pp.sort();
                notes.push(format!(
                    "mesh '{name}' has {} pair(s) of connected parts that interpenetrate in the rest pose ({}): \
                     they overlap by design and their intersections are not counted",
                    pp.len(),
                    list(pp.iter().map(|(p, q)| format!("{p}/{q}")))
                ));
            }
        }
        let pairs: BTreeSet<(usize, usize)> = self.rest_cross.iter().map(|&(a, _, b, _)| (a, b)).collect();
        for (a, b) in pairs {
            notes.push(format!(
                "meshes '{}' and '{}' interpenetrate in the rest pose: they overlap by design and their \
                 intersections there are not counted",
                mesh_label(&rig.meshes[a]),
                mesh_label(&rig.meshes[b])
            ));
        }
        notes
    }
}

/// Intersecting triangle pairs `(a, b, i, j)` between meshes `a < b`.
fn cross_pairs(rig: &Rig, skinned: &[SkinnedVertices]) -> Vec<(usize, usize, u32, u32)> {
    let bvhs: Vec<MeshBvh> =
        rig.meshes.iter().zip(skinned).map(|(m, s)| MeshBvh::new(&s.positions, &m.indices)).collect();
    let mut out = Vec::new();
    for a in 0..bvhs.len() {
        for b in a + 1..bvhs.len() {
            out.extend(bvhs[a].intersections_with(&bvhs[b]).into_iter().map(|(i, j)| (a, b, i, j)));
        }
    }
    out
}

/// Pairs of joints whose regions share a (welded) vertex.
fn touching_joints(welded: &[[u32; 3]], face_joint: &[u32]) -> HashSet<(u32, u32)> {
    let mut at_vertex: HashMap<u32, Vec<u32>> = HashMap::new();
    for (t, &j) in welded.iter().zip(face_joint) {
        if j == u32::MAX {
            continue;
        }
        for &v in t {
            let js = at_vertex.entry(v).or_default();
            if !js.contains(&j) {
                js.push(j);
            }
        }
    }
    let mut out = HashSet::new();
    for js in at_vertex.values() {
        for (k, &a) in js.iter().enumerate() {
            for &b in &js[k + 1..] {
                out.insert((a.min(b), a.max(b)));
            }
        }
    }
    out
}
