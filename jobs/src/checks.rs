//! The per-frame checks and their results, as the report shows them.
//!
//! * `joint_limits`: joint values against their limits.
//! * `volume`: each mesh's enclosed volume (of its closed parts) against the bind pose.
//! * `local_volume`, `cross_section`: per joint region, see [`anim::deform::local`].
//! * `intersection`: self-intersections, mesh-mesh intersections and (optionally) faces
//!   below the ground, beyond those the rest pose already has (see [`CheckBaseline`]).
//!
//! Besides the results, [`run_checks_with_masks`] returns per-face masks for the renderer
//! (`check.intersection`, `check.volume`).

/// How many times the local volume allowance one slab of a region may lose or gain on its
/// own before the check fails (the region as a whole gets the allowance itself).
pub const SLAB_ALLOWANCE: f64 = 5.0;

use std::collections::{BTreeSet, HashSet};

use anim::deform::intersect::faces_of;
use anim::deform::{LocalRegions, MeshBvh, Parts, Welding, below_ground};
use anim::skinning::{SkinnedVertices, Skinning, skin, skinning_matrices_f64};
use anim::{Pose, Rig, SkinnedMesh, forward_kinematics};
use glam::DAffine3;
use serde::{Deserialize, Serialize};
use serde_json::json;

use crate::evaluate::Evaluator;
use crate::spec::ChecksSpec;

/// One check's verdict on one frame.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct CheckResult {
    /// `joint_limits`, `volume`, `local_volume`, `cross_section`, `intersection`.
    pub check: String,
    pub passed: bool,
    /// One sentence a person can act on.
    pub message: String,
    /// Joints or meshes involved.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub subjects: Vec<String>,
    /// The measured values (per subject, same order).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub values: Vec<f64>,
    /// Check-specific detail (per-mesh closedness, intersecting faces, nearby joints, ...).
    #[serde(default, skip_serializing_if = "serde_json::Value::is_null")]
    pub details: serde_json::Value,
}

impl CheckResult {
    fn new(check: &str, passed: bool, message: String, subjects: Vec<String>, values: Vec<f64>) -> Self {
        CheckResult { check: check.into(), passed, message, subjects, values, details: serde_json::Value::Null }
    }
}

/// Rest-pose facts about one mesh.
#[derive(Debug, Clone)]
pub struct MeshBaseline {
    pub welded: Vec<[u32; 3]>,
    pub parts: Parts,
    /// Bind-pose volume of the closed parts.
    pub rest_volume: f64,
    pub regions: LocalRegions,
    /// Self-intersecting pairs of the rest pose within one connected part.
    pub rest_pairs: HashSet<(u32, u32)>,
    /// Pairs of connected parts `(p, q)`, `p < q`, that interpenetrate in the rest pose.
    pub rest_part_pairs: HashSet<(u32, u32)>,
}

impl MeshBaseline {
    /// Whether the self-intersecting pair `(i, j)` is the rig's own: a pair the rest pose has
    /// within one part, or any pair between two parts that already interpenetrate at rest
    /// (parts built to overlap, such as the capsules of a generated skin at its joints).
    fn own(&self, (i, j): (u32, u32)) -> bool {
        let (p, q) = (self.parts.face_part[i as usize], self.parts.face_part[j as usize]);
        if p == q { self.rest_pairs.contains(&(i, j)) } else { self.rest_part_pairs.contains(&(p.min(q), p.max(q))) }
    }
}

/// Rest-pose facts the checks compare against, computed once per job.
#[derive(Debug, Clone)]
pub struct CheckBaseline {
    pub meshes: Vec<MeshBaseline>,
    /// Parts of different meshes that interpenetrate in the rest pose, as
    /// `(mesh a, part of a, mesh b, part of b)`, `a < b`: any intersection between them is
    /// the rig's own (an eye in its head, a layer of clothing).
    pub rest_cross: HashSet<(usize, u32, usize, u32)>,
    /// The model's size: the diagonal of its bind-pose bounding box (all meshes). The
    /// intersection severity is the intersection curves' length relative to it.
    pub model_size: f64,
}

fn mesh_label(m: &SkinnedMesh) -> String {
    format!("{}#{}", m.name, m.primitive)
}

impl CheckBaseline {
    /// The baseline with the rest pose skinned by LBS.
    pub fn new(rig: &Rig) -> Self {
        Self::with_skinning(rig, &[], Skinning::Lbs)
    }

    /// The baseline: bind-pose volumes and regions, and the intersections of the rig's rest
    /// pose skinned with `skinning` (or the mesh's entry of `per_mesh`).
    pub fn with_skinning(rig: &Rig, per_mesh: &[Option<Skinning>], skinning: Skinning) -> Self {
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
            for (i, j) in MeshBvh::new(&sk.positions, &m.indices).self_intersections(&welded) {
                let (p, q) = (parts.face_part[i as usize], parts.face_part[j as usize]);
                if p == q {
                    rest_pairs.insert((i, j));
                } else {
                    rest_part_pairs.insert((p.min(q), p.max(q)));
                }
            }
            let regions = LocalRegions::new(m, &rig.skeleton);
            meshes.push(MeshBaseline { welded, parts, rest_volume, regions, rest_pairs, rest_part_pairs });
        }
        let rest_cross = cross_pairs(rig, &skinned)
            .into_iter()
            .map(|(a, b, i, j)| (a, meshes[a].parts.face_part[i as usize], b, meshes[b].parts.face_part[j as usize]))
            .collect();
        let (lo, hi) = rig
            .meshes
            .iter()
            .flat_map(|m| &m.positions)
            .filter(|p| p.is_finite())
            .fold((glam::Vec3::INFINITY, glam::Vec3::NEG_INFINITY), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
        let model_size = if lo.x <= hi.x { (hi - lo).as_dvec3().length() } else { 0.0 };
        CheckBaseline { meshes, rest_cross, model_size }
    }

    /// Warnings about what the checks cannot measure and what the rest pose already has.
    pub fn notes(&self, rig: &Rig) -> Vec<String> {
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

/// At most 20 items of a list, comma-separated.
fn list<T: std::fmt::Display>(items: impl Iterator<Item = T>) -> String {
    let all: Vec<String> = items.map(|x| x.to_string()).collect();
    if all.len() > 20 { format!("{}, ... ({} in all)", all[..20].join(", "), all.len()) } else { all.join(", ") }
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

/// Per-face data for the renderer, one value per triangle of each rig mesh (empty when the
/// check that fills it is off).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FaceMasks {
    /// 1 for faces in an intersection that the rest pose does not have.
    pub intersection: Vec<f32>,
    /// Signed local volume change of the face's joint region (`ratio - 1`).
    pub volume: Vec<f32>,
}

/// Runs the enabled checks on the evaluator's current frame.
pub fn run_checks(spec: &ChecksSpec, baseline: &CheckBaseline, eval: &Evaluator) -> Vec<CheckResult> {
    run_checks_with_masks(spec, baseline, eval).0
}

/// Runs the enabled checks and also returns the per-face masks, one per rig mesh.
pub fn run_checks_with_masks(
    spec: &ChecksSpec,
    baseline: &CheckBaseline,
    eval: &Evaluator,
) -> (Vec<CheckResult>, Vec<FaceMasks>) {
    let local_on = spec.max_local_volume_change.is_some() || spec.min_cross_section_ratio.is_some();
    let intersect_on = spec.intersections || spec.ground_height.is_some();
    let mut masks: Vec<FaceMasks> = eval
        .rig
        .meshes
        .iter()
        .map(|m| FaceMasks {
            intersection: if intersect_on { vec![0.0; m.indices.len()] } else { Vec::new() },
            volume: if local_on { vec![0.0; m.indices.len()] } else { Vec::new() },
        })
        .collect();
    let mut results = Vec::new();
    if spec.joint_limits {
        results.push(joint_limits(spec, eval));
    }
    if let Some(max) = spec.max_volume_change
        && let Some(r) = volume(max, baseline, eval)
    {
        results.push(r);
    }
    if local_on {
        results.extend(local(spec, baseline, eval, &mut masks));
    }
    if intersect_on {
        results.push(intersections(spec, baseline, eval, &mut masks));
    }
    (results, masks)
}

fn joint_limits(spec: &ChecksSpec, eval: &Evaluator) -> CheckResult {
    let skeleton = &eval.rig.skeleton;
    let tol = spec.joint_limit_tolerance_deg.to_radians();
    let mut subjects = Vec::new();
    let mut values = Vec::new();
    for (j, value) in &eval.pose.joint_values {
        let joint = skeleton.joint(*j);
        let excess = joint.kind.limit_excess(value);
        let is_angle = !matches!(joint.kind, anim::JointKind::Prismatic { .. });
        if excess > tol || (!is_angle && excess > 1e-9) {
            subjects.push(joint.name.clone());
            values.push(if is_angle { excess.to_degrees() } else { excess });
        }
    }
    let passed = subjects.is_empty();
    let message = if passed {
        "every joint value is within its limits".to_string()
    } else {
        let parts: Vec<String> = subjects.iter().zip(&values).map(|(s, v)| format!("{s} by {v:.2}")).collect();
        format!("joints beyond their limits (degrees, or rig units for sliders): {}", parts.join(", "))
    };
    CheckResult::new("joint_limits", passed, message, subjects, values)
}

fn volume(max_change: f64, baseline: &CheckBaseline, eval: &Evaluator) -> Option<CheckResult> {
    let mut subjects = Vec::new();
    let mut values = Vec::new();
    let mut failed = Vec::new();
    let mut details = Vec::new();
    for (i, (b, mesh)) in baseline.meshes.iter().zip(&eval.rig.meshes).enumerate() {
        if b.parts.closed.is_empty() || b.rest_volume.abs() < 1e-12 {
            continue;
        }
        let now = b.parts.closed_volume(&eval.skinned[i].positions, &mesh.indices);
        let ratio = now / b.rest_volume;
        let name = mesh_label(mesh);
        if !ratio.is_finite() || (ratio - 1.0).abs() > max_change {
            failed.push(format!("{name} at {:.1}% of its rest volume", ratio * 100.0));
        }
        details.push(json!({
            "mesh": name, "ratio": ratio, "volume": now, "rest_volume": b.rest_volume,
            "closed": b.parts.open == 0, "closed_parts": b.parts.closed.len(), "open_parts": b.parts.open,
            "boundary_edges": b.parts.boundary_edges,
        }));
        subjects.push(name);
        values.push(ratio);
    }
    if subjects.is_empty() {
        return None;
    }
    let passed = failed.is_empty();
    let message = if passed {
        format!("every closed mesh keeps its volume within {:.1}%", max_change * 100.0)
    } else {
        format!("volume changed by more than {:.1}%: {}", max_change * 100.0, failed.join(", "))
    };
    let mut r = CheckResult::new("volume", passed, message, subjects, values);
    r.details = json!(details);
    Some(r)
}

fn local(spec: &ChecksSpec, baseline: &CheckBaseline, eval: &Evaluator, masks: &mut [FaceMasks]) -> Vec<CheckResult> {
    let skeleton = &eval.rig.skeleton;
    let (mut vs, mut vv, mut vfail, mut vdet) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let (mut cs, mut cv, mut cfail, mut cdet) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for (i, (b, mesh)) in baseline.meshes.iter().zip(&eval.rig.meshes).enumerate() {
        let palette = skinning_matrices_f64(mesh, &eval.world);
        let volumes = b.regions.cell_volumes(&eval.skinned[i].positions, &mesh.indices);
        let measures = b.regions.measure_with(&eval.skinned[i].positions, &volumes, &palette);
        for (f, ratio) in b.regions.face_ratios(&volumes, &measures).into_iter().enumerate() {
            if let Some(ratio) = ratio {
                masks[i].volume[f] = (ratio - 1.0) as f32;
            }
        }
        let multi = eval.rig.meshes.len() > 1;
        for (region, m) in b.regions.regions.iter().zip(&measures) {
            let joint = &skeleton.joint(region.joint).name;
            let subject = if multi { format!("{joint} ({})", mesh_label(mesh)) } else { joint.clone() };
            if let (Some(max), Some((ratio, t))) = (spec.max_local_volume_change, m.judged_ratio()) {
                // A region fails beyond `max`; one slab alone only beyond SLAB_ALLOWANCE x
                // `max`: at a bending joint volume moves between neighbouring slabs (the
                // bundled IK reach's hip slab next to the knee reads 60% while the region keeps
                // 91%), while a candy wrapper empties its slab (6-34%). Calibrated on the
                // bundled examples and the twisted-tube tests only.
                let off = |r: f64| !r.is_finite() || (r - 1.0).abs() > max;
                let region_bad = m.volume_ratio.is_some_and(off);
                let slab_bad =
                    m.worst_slab.is_some_and(|(s, _)| !s.is_finite() || (s - 1.0).abs() > SLAB_ALLOWANCE * max);
                if region_bad || slab_bad {
                    let whole = m.volume_ratio.map_or(String::new(), |r| format!(", the region {:.1}%", r * 100.0));
                    vfail.push(match t {
                        Some(t) => {
                            format!("{subject} at {:.1}% {:.0}% along the bone{whole}", ratio * 100.0, t * 100.0)
                        }
                        None => format!("{subject} at {:.1}%", ratio * 100.0),
                    });
                }
                vdet.push(json!({
                    "joint": joint, "mesh": mesh_label(mesh), "ratio": ratio, "along_bone": t,
                    "region_ratio": m.volume_ratio, "faces": region.faces.len(),
                }));
                vs.push(subject.clone());
                vv.push(ratio);
            }
            if let (Some(min), Some((ratio, t))) = (spec.min_cross_section_ratio, m.min_radius) {
                if !ratio.is_finite() || ratio < min {
                    cfail.push(format!(
                        "{subject} at {:.0}% of its rest radius, {:.0}% along the bone",
                        ratio * 100.0,
                        t * 100.0
                    ));
                }
                cdet.push(json!({"joint": joint, "mesh": mesh_label(mesh), "ratio": ratio, "along_bone": t}));
                cs.push(subject);
                cv.push(ratio);
            }
        }
    }
    let mut out = Vec::new();
    if let Some(max) = spec.max_local_volume_change.filter(|_| !vs.is_empty()) {
        let passed = vfail.is_empty();
        let message = if passed {
            format!("every joint region keeps its volume within {:.1}%", max * 100.0)
        } else {
            format!("joint regions changed volume by more than {:.1}%: {}", max * 100.0, vfail.join(", "))
        };
        let mut r = CheckResult::new("local_volume", passed, message, vs, vv);
        r.details = json!(vdet);
        out.push(r);
    }
    if let Some(min) = spec.min_cross_section_ratio.filter(|_| !cs.is_empty()) {
        let passed = cfail.is_empty();
        let message = if passed {
            format!("every bone keeps its cross-section above {:.0}% of its rest radius", min * 100.0)
        } else {
            format!("bones pinched below {:.0}% of their rest radius: {}", min * 100.0, cfail.join(", "))
        };
        let mut r = CheckResult::new("cross_section", passed, message, cs, cv);
        r.details = json!(cdet);
        out.push(r);
    }
    out
}

/// Names of the joints that dominate the vertices of `faces`.
fn joints_near(eval: &Evaluator, mesh: &SkinnedMesh, faces: &[u32]) -> Vec<String> {
    let mut joints = BTreeSet::new();
    for &f in faces {
        for &v in &mesh.indices[f as usize] {
            if let Some(s) = mesh.dominant_slot(v as usize) {
                joints.insert(mesh.joints[s]);
            }
        }
    }
    joints.into_iter().map(|j| eval.rig.skeleton.joint(j).name.clone()).collect()
}

fn intersections(
    spec: &ChecksSpec,
    baseline: &CheckBaseline,
    eval: &Evaluator,
    masks: &mut [FaceMasks],
) -> CheckResult {
    let meshes = &eval.rig.meshes;
    let bvhs: Vec<MeshBvh> =
        meshes.iter().zip(&eval.skinned).map(|(m, s)| MeshBvh::new(&s.positions, &m.indices)).collect();
    let (mut subjects, mut values, mut details, mut failed) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut below = Vec::new();
    let mut rest_seen = 0usize;
    let size = baseline.model_size.max(f64::MIN_POSITIVE);
    let limit = spec.max_intersection_length;
    // `severity`: the intersection curves' length over the model's size (see
    // anim::deform::segment); the ground check's severity is the deepest point below it.
    let mut report = |subject: String,
                      pairs: usize,
                      length: Option<f64>,
                      severity: f64,
                      faces: Vec<(usize, Vec<u32>)>,
                      joints: Vec<String>| {
        let fails = length.is_none() || limit.is_none_or(|max| !(severity <= max));
        let what = match length {
            Some(_) => format!(
                "{pairs} {} crossing along {:.2}% of the model's size",
                if pairs == 1 { "pair" } else { "pairs" },
                severity * 100.0
            ),
            None => format!("{pairs} faces down to {:.2}% of the model's size", severity * 100.0),
        };
        let line = format!("{subject}: {what} (near {})", joints.join(", "));
        if fails {
            failed.push(line)
        } else {
            below.push(line)
        }
        let faces: Vec<serde_json::Value> =
            faces.into_iter().map(|(m, f)| json!({"mesh": mesh_label(&meshes[m]), "faces": f})).collect();
        details.push(json!({
            "subject": subject, "pairs": pairs, "curve_length": length, "severity": severity, "failed": fails,
            "faces": faces, "joints": joints,
        }));
        subjects.push(subject);
        values.push(severity);
    };
    if spec.intersections {
        for (i, (b, bvh)) in baseline.meshes.iter().zip(&bvhs).enumerate() {
            let all = bvh.self_intersections(&b.welded);
            let before = all.len();
            let new: Vec<(u32, u32)> = all.into_iter().filter(|p| !b.own(*p)).collect();
            rest_seen += before - new.len();
            if new.is_empty() {
                continue;
            }
            let faces = anim::deform::intersect::faces_of_self(&new);
            for &f in &faces {
                masks[i].intersection[f as usize] = 1.0;
            }
            let joints = joints_near(eval, &meshes[i], &faces);
            let length = bvh.curve_length(bvh, &new);
            let subject = format!("{} self", mesh_label(&meshes[i]));
            report(subject, new.len(), Some(length), length / size, vec![(i, faces)], joints);
        }
        for a in 0..bvhs.len() {
            for c in a + 1..bvhs.len() {
                let all = bvhs[a].intersections_with(&bvhs[c]);
                let before = all.len();
                let (pa, pc) = (&baseline.meshes[a].parts.face_part, &baseline.meshes[c].parts.face_part);
                let new: Vec<(u32, u32)> = all
                    .into_iter()
                    .filter(|p| !baseline.rest_cross.contains(&(a, pa[p.0 as usize], c, pc[p.1 as usize])))
                    .collect();
                rest_seen += before - new.len();
                if new.is_empty() {
                    continue;
                }
                let (fa, fc) = (faces_of(&new, false), faces_of(&new, true));
                for &f in &fa {
                    masks[a].intersection[f as usize] = 1.0;
                }
                for &f in &fc {
                    masks[c].intersection[f as usize] = 1.0;
                }
                let mut joints = joints_near(eval, &meshes[a], &fa);
                joints.extend(joints_near(eval, &meshes[c], &fc));
                joints.sort();
                joints.dedup();
                let subject = format!("{} x {}", mesh_label(&meshes[a]), mesh_label(&meshes[c]));
                let length = bvhs[a].curve_length(&bvhs[c], &new);
                report(subject, new.len(), Some(length), length / size, vec![(a, fa), (c, fc)], joints);
            }
        }
    }
    if let Some(h) = spec.ground_height {
        for (i, (m, s)) in meshes.iter().zip(&eval.skinned).enumerate() {
            let faces = below_ground(&s.positions, &m.indices, h);
            if faces.is_empty() {
                continue;
            }
            for &f in &faces {
                masks[i].intersection[f as usize] = 1.0;
            }
            let joints = joints_near(eval, m, &faces);
            let depth = s.positions.iter().map(|p| (h - p.y) as f64).fold(0.0, f64::max);
            report(format!("{} x ground", mesh_label(m)), faces.len(), None, depth / size, vec![(i, faces)], joints);
        }
    }
    let passed = failed.is_empty();
    let own = if rest_seen > 0 { format!(" ({rest_seen} rest-pose pairs not counted)") } else { String::new() };
    let limit_text = limit.map_or("any".to_string(), |m| format!("{:.2}%", m * 100.0));
    let message = if passed && below.is_empty() {
        format!("no mesh passes through itself, another mesh or the ground{own}")
    } else if passed {
        format!("interpenetration within the {limit_text} limit{own}: {}", below.join("; "))
    } else {
        format!("interpenetration beyond the {limit_text} limit{own}: {}", failed.join("; "))
    };
    let mut r = CheckResult::new("intersection", passed, message, subjects, values);
    r.details = json!(details);
    r
}

#[cfg(test)]
mod tests {
    use super::*;
    use anim::deform::testmesh::{Tube, two_bone_pose, two_bone_tube};
    use anim::{Clip, RigSource};
    use glam::DQuat;

    fn tube_rig() -> (Rig, Tube) {
        let t = Tube { rings: 33, segments: 16, ..Default::default() };
        let (skeleton, mesh) = two_bone_tube(&t, 1.0);
        let rig = Rig {
            name: "tube".into(),
            source: RigSource::Json,
            skeleton,
            meshes: vec![mesh],
            animations: Vec::new(),
            cameras: Vec::new(),
            materials: Default::default(),
            warnings: Vec::new(),
        };
        (rig, t)
    }

    fn check<'a>(results: &'a [CheckResult], name: &str) -> &'a CheckResult {
        results.iter().find(|r| r.check == name).unwrap_or_else(|| panic!("no {name} result in {results:?}"))
    }

    #[test]
    fn twist_and_bend_fail_with_named_joints_and_masks() {
        let (rig, t) = tube_rig();
        let clip = Clip::Rest;
        let spec = ChecksSpec { joint_limits: false, ..Default::default() };
        for (method, rotation, fails) in [
            (Skinning::Lbs, DQuat::from_rotation_x(std::f64::consts::PI), true),
            (Skinning::Dqs, DQuat::from_rotation_x(std::f64::consts::PI), false),
            (Skinning::Lbs, DQuat::from_rotation_z(150f64.to_radians()), true),
        ] {
            let baseline = CheckBaseline::with_skinning(&rig, &[], method);
            assert!(baseline.notes(&rig).is_empty(), "{:?}", baseline.notes(&rig));
            let mut eval = Evaluator::new(&rig, &clip, method);
            eval.world = two_bone_pose(&t, rotation);
            let mut out = SkinnedVertices::default();
            skin(&rig.meshes[0], &eval.world, method, &[], &mut out);
            eval.skinned = vec![out];
            let (results, masks) = run_checks_with_masks(&spec, &baseline, &eval);
            let failed: Vec<&CheckResult> = results.iter().filter(|r| !r.passed).collect();
            assert_eq!(!failed.is_empty(), fails, "{method:?} {rotation:?}: {results:#?}");
            let faces = rig.meshes[0].indices.len();
            assert_eq!((masks[0].intersection.len(), masks[0].volume.len()), (faces, faces));
            if method == Skinning::Lbs && rotation.x.abs() > 0.5 {
                // The candy wrapper: local volume and cross-section name the joints.
                let local = check(&results, "local_volume");
                assert!(!local.passed && local.message.contains("root"), "{}", local.message);
                assert!(!check(&results, "cross_section").passed);
                assert!(masks[0].volume.iter().any(|v| *v < -0.1));
            }
            if rotation.z.abs() > 0.5 {
                let x = check(&results, "intersection");
                assert!(!x.passed && x.values[0] > 0.0 && x.message.contains("elbow"), "{}", x.message);
                assert!(masks[0].intersection.contains(&1.0));
                let again: CheckResult = serde_json::from_str(&serde_json::to_string(x).unwrap()).unwrap();
                assert_eq!(&again, x);
            }
        }
    }

    #[test]
    fn rest_pose_intersections_are_the_rigs_own() {
        let (mut rig, t) = tube_rig();
        // A second tube crossing the first at rest: reported once, never per frame.
        let mut other = rig.meshes[0].clone();
        other.name = "cross".into();
        for p in &mut other.positions {
            *p = glam::Vec3::new(1.0 + p.y, p.x - 1.0, p.z);
        }
        rig.meshes.push(other);
        let baseline = CheckBaseline::with_skinning(&rig, &[], Skinning::Lbs);
        let notes = baseline.notes(&rig);
        assert!(notes.iter().any(|n| n.contains("'tube#0' and 'cross#0' interpenetrate")), "{notes:?}");
        let clip = Clip::Rest;
        let mut eval = Evaluator::new(&rig, &clip, Skinning::Lbs);
        eval.world = two_bone_pose(&t, DQuat::from_rotation_x(0.3));
        eval.skinned = rig
            .meshes
            .iter()
            .map(|m| {
                let mut out = SkinnedVertices::default();
                skin(m, &eval.world, Skinning::Lbs, &[], &mut out);
                out
            })
            .collect();
        let spec = ChecksSpec { joint_limits: false, ..Default::default() };
        let results = run_checks(&spec, &baseline, &eval);
        let x = check(&results, "intersection");
        assert!(x.passed && x.message.contains("rest-pose pairs not counted"), "{}", x.message);
        // The ground check flags faces below the given height.
        let spec = ChecksSpec { ground_height: Some(0.0), ..spec };
        let x = run_checks(&spec, &baseline, &eval).into_iter().find(|r| r.check == "intersection").unwrap();
        assert!(!x.passed && x.subjects.iter().any(|s| s.ends_with("x ground")), "{}", x.message);
    }
}
