//! `local_volume` and `cross_section`: per joint region, see [`anim::deform::local`].

use anim::skinning::skinning_matrices_f64;

use super::details::{CrossSectionDetail, LocalVolumeDetail};
use super::{CheckBaseline, CheckName, CheckResult, FaceMasks, mesh_label, worst_first};
use crate::evaluate::Evaluator;
use crate::spec::ChecksSpec;

/// How many times the local volume allowance one slab of a region may lose or gain on its
/// own before the check fails (the region as a whole gets the allowance itself).
pub const SLAB_ALLOWANCE: f64 = 5.0;

pub(super) fn check(
    spec: &ChecksSpec,
    baseline: &CheckBaseline,
    eval: &Evaluator,
    masks: &mut [FaceMasks],
) -> Vec<CheckResult> {
    let skeleton = &eval.rig.skeleton;
    let (mut vs, mut vv, mut vfail, mut vdet) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let (mut cs, mut cv, mut cfail, mut cdet) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for (i, (b, mesh)) in baseline.meshes.iter().zip(&eval.rig.meshes).enumerate() {
        let palette = skinning_matrices_f64(mesh, &eval.world);
        let volumes = b.regions.cell_volumes(&eval.skinned[i].positions, &mesh.indices);
        let measures = b.regions.measure_with(&eval.skinned[i].positions, &volumes, &palette);
        for (f, ratio) in b.regions.face_ratios(&volumes, &measures, &palette).into_iter().enumerate() {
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
                    let severity = if ratio.is_finite() { (ratio - 1.0).abs() } else { f64::INFINITY };
                    vfail.push((
                        severity,
                        match t {
                            Some(t) => {
                                format!("{subject} at {:.1}% {:.0}% along the bone{whole}", ratio * 100.0, t * 100.0)
                            }
                            None => format!("{subject} at {:.1}%", ratio * 100.0),
                        },
                    ));
                }
                vdet.push(LocalVolumeDetail {
                    joint: joint.clone(),
                    mesh: mesh_label(mesh),
                    ratio,
                    along_bone: t,
                    region_ratio: m.volume_ratio,
                    faces: region.faces.len(),
                });
                vs.push(subject.clone());
                vv.push(ratio);
            }
            if let (Some(min), Some((ratio, t))) = (spec.min_cross_section_ratio, m.min_radius) {
                if !ratio.is_finite() || ratio < min {
                    let severity = if ratio.is_finite() { 1.0 - ratio } else { f64::INFINITY };
                    mark_pinch(&mut masks[i].volume, region, t, ratio, &mesh.indices);
                    cfail.push((
                        severity,
                        format!(
                            "{subject} at {:.0}% of its rest radius, {:.0}% along the bone",
                            ratio * 100.0,
                            t * 100.0
                        ),
                    ));
                }
                cdet.push(CrossSectionDetail { joint: joint.clone(), mesh: mesh_label(mesh), ratio, along_bone: t });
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
            format!("joint regions changed volume by more than {:.1}%: {}", max * 100.0, worst_first(vfail, ", "))
        };
        out.push(CheckResult::new(CheckName::LocalVolume, passed, message, vs, vv).with_details(&vdet));
    }
    if let Some(min) = spec.min_cross_section_ratio.filter(|_| !cs.is_empty()) {
        let passed = cfail.is_empty();
        let message = if passed {
            format!("every bone keeps its cross-section above {:.0}% of its rest radius", min * 100.0)
        } else {
            format!("bones pinched below {:.0}% of their rest radius: {}", min * 100.0, worst_first(cfail, ", "))
        };
        out.push(CheckResult::new(CheckName::CrossSection, passed, message, cs, cv).with_details(&cdet));
    }
    out
}

/// Shows a failed cross-section in the overlay: the faces of the pinched slab (at `t` along
/// the bone) read as a loss of `1 - ratio` in the volume mask, unless their volume already
/// reads a larger change. Without it a pinch that keeps its slab's volume (the skin pulled
/// thin along the bone) would fail with nothing tinted.
pub(super) fn mark_pinch(
    volume: &mut [f32],
    region: &anim::deform::local::JointRegion,
    t: f64,
    ratio: f64,
    indices: &[[u32; 3]],
) {
    let Some(slab) = region.slabs.iter().find(|s| s.t == t) else { return };
    let loss = if ratio.is_finite() { (ratio - 1.0) as f32 } else { -1.0 };
    let in_slab: std::collections::HashSet<u32> = slab.vertices.iter().copied().collect();
    for &f in &region.faces {
        let face = indices[f as usize];
        if face.iter().any(|v| in_slab.contains(v)) && volume[f as usize].abs() < loss.abs() {
            volume[f as usize] = loss;
        }
    }
}
