//! `joint_limits`: each joint's values against its limits.

use super::CheckResult;
use crate::evaluate::Evaluator;
use crate::spec::ChecksSpec;

pub(super) fn check(spec: &ChecksSpec, eval: &Evaluator) -> CheckResult {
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
    CheckResult::new(super::CheckName::JointLimits, passed, message, subjects, values)
}
