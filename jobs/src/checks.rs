//! The per-frame checks and their results, as the report shows them.

use anim::Rig;
use anim::deform::{boundary_edge_count, signed_volume};
use serde::{Deserialize, Serialize};

use crate::evaluate::Evaluator;
use crate::spec::ChecksSpec;

/// One check's verdict on one frame.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct CheckResult {
    /// `joint_limits`, `volume`, ...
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
}

/// Rest-pose facts the checks compare against, computed once per job.
#[derive(Debug, Clone)]
pub struct CheckBaseline {
    /// Per mesh: rest volume when the mesh is closed, else the number of boundary edges.
    pub meshes: Vec<Result<f64, usize>>,
}

impl CheckBaseline {
    pub fn new(rig: &Rig) -> Self {
        let meshes = rig
            .meshes
            .iter()
            .map(|m| match boundary_edge_count(&m.indices) {
                0 => Ok(signed_volume(&m.positions, &m.indices)),
                open => Err(open),
            })
            .collect();
        CheckBaseline { meshes }
    }

    /// Warnings about meshes the volume check cannot measure.
    pub fn notes(&self, rig: &Rig) -> Vec<String> {
        self.meshes
            .iter()
            .zip(&rig.meshes)
            .filter_map(|(b, m)| match b {
                Err(open) => Some(format!(
                    "mesh '{}' primitive {} is open ({open} boundary edges): its volume is not checked",
                    m.name, m.primitive
                )),
                Ok(v) if v.abs() < 1e-12 => Some(format!(
                    "mesh '{}' primitive {} encloses no volume: its volume is not checked",
                    m.name, m.primitive
                )),
                Ok(_) => None,
            })
            .collect()
    }
}

/// Runs the enabled checks on the evaluator's current frame.
pub fn run_checks(spec: &ChecksSpec, baseline: &CheckBaseline, eval: &Evaluator) -> Vec<CheckResult> {
    let mut results = Vec::new();
    if spec.joint_limits {
        results.push(joint_limits(spec, eval));
    }
    if let Some(max) = spec.max_volume_change {
        if let Some(r) = volume(max, baseline, eval) {
            results.push(r);
        }
    }
    results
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
    CheckResult { check: "joint_limits".into(), passed, message, subjects, values }
}

fn volume(max_change: f64, baseline: &CheckBaseline, eval: &Evaluator) -> Option<CheckResult> {
    let mut subjects = Vec::new();
    let mut values = Vec::new();
    let mut failed = Vec::new();
    for (i, (b, mesh)) in baseline.meshes.iter().zip(&eval.rig.meshes).enumerate() {
        let Ok(rest) = b else { continue };
        if rest.abs() < 1e-12 {
            continue;
        }
        let now = signed_volume(&eval.skinned[i].positions, &mesh.indices);
        let ratio = now / rest;
        let name = format!("{}#{}", mesh.name, mesh.primitive);
        if (ratio - 1.0).abs() > max_change {
            failed.push(format!("{name} at {:.1}% of its rest volume", ratio * 100.0));
        }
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
    Some(CheckResult { check: "volume".into(), passed, message, subjects, values })
}
