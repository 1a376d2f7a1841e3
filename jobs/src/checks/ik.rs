//! `ik`: how far each IK goal ended from its target, when the IK clip sets a limit.

use super::CheckResult;
use crate::evaluate::Evaluator;

/// The `ik` check, when the IK clip sets `max_residual` or `max_angle_residual_deg`: fails
/// the frame when a goal ends farther from its target (or its orientation) than that.
pub(crate) fn ik_check(clip: &anim::Clip, eval: &Evaluator) -> Option<CheckResult> {
    let anim::Clip::Ik(ik) = clip else { return None };
    let s = ik.settings();
    if s.max_residual.is_none() && s.max_angle_residual.is_none() {
        return None;
    }
    let (max_d, max_a) = (s.max_residual.unwrap_or(f64::INFINITY), s.max_angle_residual.unwrap_or(f64::INFINITY));
    let mut failed = Vec::new();
    for g in &eval.ik {
        let angle = g.angle_residual_deg.unwrap_or(0.0);
        if g.residual > max_d || angle > max_a.to_degrees() {
            failed.push(format!(
                "{} ({:.3e} from its target{})",
                g.goal,
                g.residual,
                g.angle_residual_deg.map_or(String::new(), |a| format!(", {a:.2} degrees off"))
            ));
        }
    }
    let passed = failed.is_empty();
    Some(CheckResult {
        check: super::CheckName::Ik,
        passed,
        message: if passed {
            "every IK goal reached its target within the allowed residual".into()
        } else {
            format!("IK goals beyond the allowed residual: {}", failed.join(", "))
        },
        subjects: eval.ik.iter().map(|g| g.goal.clone()).collect(),
        values: eval.ik.iter().map(|g| g.residual).collect(),
        details: serde_json::Value::Null,
    })
}
