//! `intersection`: self-intersections, mesh-mesh intersections and (optionally) faces below
//! the ground, beyond those the rest pose already has.

use std::collections::BTreeSet;

use anim::SkinnedMesh;
use anim::deform::intersect::faces_of;
use anim::deform::{MeshBvh, below_ground};
use serde_json::json;

use super::{CheckBaseline, CheckResult, FaceMasks, mesh_label, worst_first};
use crate::evaluate::Evaluator;
use crate::spec::ChecksSpec;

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
            failed.push((severity, line))
        } else {
            below.push((severity, line))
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
        format!("interpenetration within the {limit_text} limit{own}: {}", worst_first(below, "; "))
    } else {
        format!("interpenetration beyond the {limit_text} limit{own}: {}", worst_first(failed, "; "))
    };
    let mut r = CheckResult::new("intersection", passed, message, subjects, values);
    r.details = json!(details);
    r
}
