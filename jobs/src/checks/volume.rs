//! `volume`: each mesh's enclosed volume (of its closed parts) against the rest pose.

use super::details::VolumeDetail;
use super::{CheckBaseline, CheckName, CheckResult, mesh_label, worst_first};
use crate::evaluate::Evaluator;
use anim::skinning::skinning_matrices_f64;

pub(super) fn check(max_change: f64, baseline: &CheckBaseline, eval: &Evaluator) -> Option<CheckResult> {
    let mut subjects = Vec::new();
    let mut values = Vec::new();
    let mut failed = Vec::new();
    let mut details = Vec::new();
    for (i, (b, mesh)) in baseline.meshes.iter().zip(&eval.rig.meshes).enumerate() {
        if b.parts.closed.is_empty() || b.rest_volume.abs() < 1e-12 {
            continue;
        }
        let now = b.parts.closed_volume(&eval.skinned[i].positions, &mesh.indices);
        // Against the volume the joints' own scales leave (1x for a rig that only rotates):
        // a rig that sizes instanced parts by their bind matrices keeps its volume.
        let palette = skinning_matrices_f64(mesh, &eval.world);
        let expected = b.parts.scaled_closed_volume(&mesh.positions, &mesh.indices, &b.regions.face_scales(&palette));
        let ratio = now / expected;
        let name = mesh_label(mesh);
        if !ratio.is_finite() || (ratio - 1.0).abs() > max_change {
            let severity = if ratio.is_finite() { (ratio - 1.0).abs() } else { f64::INFINITY };
            failed.push((severity, format!("{name} at {:.1}% of its rest volume", ratio * 100.0)));
        }
        details.push(VolumeDetail {
            mesh: name.clone(),
            ratio,
            volume: now,
            rest_volume: b.rest_volume,
            expected_volume: expected,
            closed: b.parts.open == 0,
            closed_parts: b.parts.closed.len(),
            open_parts: b.parts.open,
            boundary_edges: b.parts.boundary_edges,
        });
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
        format!("volume changed by more than {:.1}%: {}", max_change * 100.0, worst_first(failed, ", "))
    };
    Some(CheckResult::new(CheckName::Volume, passed, message, subjects, values).with_details(&details))
}
