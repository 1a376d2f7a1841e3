//! `intersection`: self-intersections, mesh-mesh intersections and (optionally) faces below
//! the ground, beyond those the rest pose already has.

use std::collections::{BTreeMap, BTreeSet};

use super::details::{IntersectionDetail, JointPairDetail, MeshFaces};
use super::{CheckBaseline, CheckName, CheckResult, FaceMasks, mesh_label, worst_first};
use crate::evaluate::Evaluator;
use crate::spec::ChecksSpec;
use anim::SkinnedMesh;
use anim::deform::intersect::faces_of;
use anim::deform::{MeshBvh, below_ground};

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

pub(super) fn check(
    spec: &ChecksSpec,
    baseline: &CheckBaseline,
    eval: &Evaluator,
    masks: &mut [FaceMasks],
) -> CheckResult {
    let meshes = &eval.rig.meshes;
    // The rest pose's trees refit to this frame (built from scratch for a mesh the baseline
    // does not have).
    let bvhs: Vec<MeshBvh> = meshes
        .iter()
        .zip(&eval.skinned)
        .enumerate()
        .map(|(i, (m, s))| match baseline.meshes.get(i) {
            Some(b) => MeshBvh::refit(&b.rest_tree, &s.positions, &m.indices),
            None => MeshBvh::new(&s.positions, &m.indices),
        })
        .collect();
    let (mut subjects, mut values, mut details, mut failed) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut below = Vec::new();
    let mut unjudged = Vec::new();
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
                      joints: Vec<String>,
                      joint_pairs: Vec<JointPairDetail>,
                      judge: Judge| {
        let fails = match judge {
            Judge::Limit(max) => length.is_none() || max.is_none_or(|max| severity.is_nan() || severity > max),
            Judge::ReportOnly => false,
        };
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
            failed.push((severity, line))
        } else if matches!(judge, Judge::ReportOnly) {
            unjudged.push((severity, line))
        } else {
            below.push((severity, line))
        }
        let faces = faces.into_iter().map(|(m, faces)| MeshFaces { mesh: mesh_label(&meshes[m]), faces }).collect();
        details.push(IntersectionDetail {
            subject: subject.clone(),
            pairs,
            curve_length: length,
            severity,
            failed: fails,
            faces,
            joints,
            joint_pairs,
        });
        subjects.push(subject);
        values.push(severity);
    };
    if spec.intersections {
        for (i, (b, bvh)) in baseline.meshes.iter().zip(&bvhs).enumerate() {
            // Keyed by the joint pair and whether both faces are in one connected part.
            let mut by_joints: BTreeMap<JointPairKey, Vec<(u32, u32)>> = BTreeMap::new();
            for p in bvh.self_intersections(&b.welded) {
                if b.parts_overlap_at_rest(p) {
                    rest_seen += 1;
                } else {
                    let one_part = b.parts.face_part[p.0 as usize] == b.parts.face_part[p.1 as usize];
                    by_joints.entry((b.joint_pair(p), one_part)).or_default().push(p);
                }
            }
            // Per pair of joints: the curve length beyond the rest pose's there, split into
            // collisions (regions apart on the skin) and folds (one region, or two that touch).
            let mut kinds = [
                SelfCrossing::new("self", false, spec.max_intersection_length),
                SelfCrossing::new("folds", true, spec.max_fold_length),
            ];
            for ((key, one_part), pairs) in by_joints {
                let rest = if one_part { b.rest_joint_pair_length.get(&key).copied().unwrap_or(0.0) } else { 0.0 };
                let now = bvh.curve_length(bvh, &pairs);
                let excess = now - rest;
                if excess <= 1e-9 * size {
                    rest_seen += pairs.len();
                    continue;
                }
                // Two separate parts (a hand modelled apart from its arm) never fold.
                let fold = one_part && b.is_fold(key);
                let kind = &mut kinds[fold as usize];
                kind.length += excess;
                let name = |j: u32| {
                    eval.rig.skeleton.joints().get(j as usize).map_or("(none)".to_string(), |j| j.name.clone())
                };
                kind.groups.push(JointPairDetail {
                    joints: [name(key.0), name(key.1)],
                    hops: joint_hops(&eval.rig.skeleton, key.0, key.1),
                    fold,
                    pairs: pairs.len(),
                    curve_length: now,
                    rest_curve_length: rest,
                });
                // Shown: the pairs the rest pose does not have (all of them where it had none).
                kind.pairs.extend(pairs.into_iter().filter(|p| rest == 0.0 || !b.rest_pairs.contains(p)));
            }
            for kind in kinds {
                if kind.groups.is_empty() {
                    continue;
                }
                let faces = anim::deform::intersect::faces_of_self(&kind.pairs);
                let judge = kind.judge();
                if matches!(judge, Judge::Limit(_)) {
                    for &f in &faces {
                        masks[i].intersection[f as usize] = 1.0;
                    }
                }
                let joints = joints_near(eval, &meshes[i], &faces);
                let subject = format!("{} {}", mesh_label(&meshes[i]), kind.label);
                let n = kind.pairs.len();
                report(subject, n, Some(kind.length), kind.length / size, vec![(i, faces)], joints, kind.groups, judge);
            }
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
                report(
                    subject,
                    new.len(),
                    Some(length),
                    length / size,
                    vec![(a, fa), (c, fc)],
                    joints,
                    Vec::new(),
                    Judge::Limit(limit),
                );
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
            report(
                format!("{} x ground", mesh_label(m)),
                faces.len(),
                None,
                depth / size,
                vec![(i, faces)],
                joints,
                Vec::new(),
                Judge::Limit(limit),
            );
        }
    }
    let passed = failed.is_empty();
    let own = if rest_seen > 0 { format!(" ({rest_seen} rest-pose pairs not counted)") } else { String::new() };
    let pct = |l: Option<f64>| l.map_or("any".to_string(), |m| format!("{:.2}%", m * 100.0));
    let mut limits = format!("{} limit", pct(limit));
    if spec.max_fold_length.is_some() {
        limits = format!("{} limit (folds {})", pct(limit), pct(spec.max_fold_length));
    }
    let mut message = if !passed {
        format!("interpenetration beyond the {limits}{own}: {}", worst_first(failed, "; "))
    } else if !below.is_empty() {
        format!("interpenetration within the {limits}{own}: {}", worst_first(below, "; "))
    } else if unjudged.is_empty() {
        format!("no mesh passes through itself, another mesh or the ground{own}")
    } else {
        format!("no part of a mesh passes through another part, another mesh or the ground{own}")
    };
    if !unjudged.is_empty() {
        message.push_str(&format!(
            "; skin folds at joints (reported, judged by the local checks): {}",
            worst_first(unjudged, "; ")
        ));
    }
    CheckResult::new(CheckName::Intersection, passed, message, subjects, values).with_details(&details)
}

/// Edges between joints `a` and `b` in the skeleton tree (`None` when either is not a joint
/// or they are in different trees): 0 within one joint's region, 1 across a joint, 2 across
/// two (upper arm against chest over the collarbone).
fn joint_hops(skeleton: &anim::Skeleton, a: u32, b: u32) -> Option<usize> {
    let chain = |j: u32| -> Option<Vec<usize>> {
        let mut out = vec![j as usize];
        skeleton.joints().get(j as usize)?;
        while let Some(p) = skeleton.joint(*out.last()?).parent {
            out.push(p);
        }
        Some(out)
    };
    let (ca, cb) = (chain(a)?, chain(b)?);
    let ia = ca.iter().position(|j| cb.contains(j))?;
    let ib = cb.iter().position(|&j| j == ca[ia])?;
    Some(ia + ib)
}

/// A joint pair `(a, b)`, `a < b`, and whether both faces are in one connected part.
type JointPairKey = ((u32, u32), bool);

/// How a crossing is judged.
#[derive(Debug, Clone, Copy)]
enum Judge {
    /// Fails beyond this severity (`None`: fails at any).
    Limit(Option<f64>),
    /// Reported, never failing (folds without `max_fold_length`).
    ReportOnly,
}

/// One kind of self-crossing of a mesh (collisions or folds) being gathered.
struct SelfCrossing {
    label: &'static str,
    fold: bool,
    limit: Option<f64>,
    length: f64,
    pairs: Vec<(u32, u32)>,
    groups: Vec<JointPairDetail>,
}

impl SelfCrossing {
    fn new(label: &'static str, fold: bool, limit: Option<f64>) -> Self {
        SelfCrossing { label, fold, limit, length: 0.0, pairs: Vec::new(), groups: Vec::new() }
    }

    /// Collisions are judged against their limit (`None` fails any); folds only when a fold
    /// limit is set.
    fn judge(&self) -> Judge {
        match (self.fold, self.limit) {
            (true, None) => Judge::ReportOnly,
            (_, limit) => Judge::Limit(limit),
        }
    }
}
