//! Approved per-frame metrics (`metrics.json` of a case) and their comparison.
//!
//! A frame's metrics are read off the public check results (`checks::CheckResult`: check
//! name, verdict, subjects with one value each, details) and the IK report, so they follow
//! whatever checks the job runs:
//!
//! | check | value per subject | worse than golden when |
//! |---|---|---|
//! | `volume`, `local_volume` | volume ratio | `abs(ratio - 1)` grew by more than `metrics.volume_ratio` |
//! | `cross_section` | smallest radius ratio | it dropped by more than `metrics.cross_section_ratio` |
//! | `intersection` | severity (curve length / model size) | a subject (mesh pair, collisions, folds) or face not in golden appears, or the severity grows by more than 1% |
//! | `joint_limits` | excess | a joint newly exceeds its limits, or by `metrics.joint_limit` more |
//! | `ik` (and every IK goal) | residual | it grew by more than `metrics.ik_residual`; a goal no longer reached |
//! | `foot_slide`, `floor`, `pop`, `jitter` | per joint (or `<subject> below`, `hover`): the finding's size (slide distance, depth or height over the character's size; acceleration over its threshold; jitter energy) | a joint flagged that golden does not flag, or its value grew by more than 5% |
//!
//! Whatever the check, a verdict that differs from golden fails (bless to approve a fix),
//! and so does a check listed in the case's `expect_failing` that passes.

use std::collections::{BTreeMap, BTreeSet};

use serde::{Deserialize, Serialize};

use super::case::MetricTolerances;
use jobs::IkGoalReport;
use jobs::check_details::IntersectionDetail;
use jobs::{CheckName, CheckResult};

/// Whether `name` is one of the motion checks (judged over the whole range).
fn is_motion(name: &str) -> bool {
    CheckName::parse(name).is_some_and(|c| CheckName::MOTION.contains(&c))
}

/// One check's metrics on one frame.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, Default)]
pub struct CheckMetrics {
    /// The check's verdict on the frame.
    pub passed: bool,
    /// Value per subject (`null` when not finite).
    #[serde(default)]
    pub values: BTreeMap<String, Option<f64>>,
    /// Intersecting faces per `subject/mesh` (the `intersection` check's face sets).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub faces: BTreeMap<String, BTreeSet<u32>>,
}

/// One IK goal on one frame.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct IkMetric {
    /// Distance from the effector to the target, rig units.
    pub residual: f64,
    /// The goal was reached within its tolerance.
    pub reached: bool,
}

/// Everything approved about one frame.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, Default)]
pub struct FrameMetrics {
    /// Frame number.
    pub frame: i64,
    /// Metrics per check, by check name (`volume`, `intersection`, ...).
    pub checks: BTreeMap<String, CheckMetrics>,
    /// Per IK goal, by goal name (IK clips only).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub ik: BTreeMap<String, IkMetric>,
}

/// `metrics.json`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct MetricsFile {
    /// Version of this file's format.
    pub format_version: u32,
    /// The job's `name` the frames were blessed for.
    pub job: String,
    /// Where the golden frames were rendered (`jobs::render_platform()`) and by which
    /// kinetrace: `auto` comparison is exact only when both match.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub platform: Option<String>,
    /// Version of the kinetrace that blessed the frames; absent in older files.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kinetrace_version: Option<String>,
    /// The job the frames were blessed with (its canonical spec and each input's sha256);
    /// absent in older files.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub blessed_job: Option<super::blessed_job::BlessedJob>,
    /// The approved metrics of every blessed frame.
    pub frames: Vec<FrameMetrics>,
}

impl FrameMetrics {
    /// Reads a frame's metrics off its check results and IK report.
    pub fn new(frame: i64, checks: &[CheckResult], ik: &[IkGoalReport]) -> Self {
        let mut out = FrameMetrics { frame, ..Default::default() };
        for c in checks {
            let mut m = CheckMetrics { passed: c.passed, ..Default::default() };
            for (s, v) in c.subjects.iter().zip(&c.values) {
                m.values.insert(s.clone(), v.is_finite().then_some(*v));
            }
            // Face sets of the intersection check's subjects. These are this run's own
            // results, so their details have the check's type.
            if c.check == CheckName::Intersection {
                for d in c.details_as::<IntersectionDetail>().unwrap_or_default() {
                    for g in d.faces {
                        m.faces.entry(format!("{}/{}", d.subject, g.mesh)).or_default().extend(g.faces);
                    }
                }
            }
            out.checks.insert(c.check.to_string(), m);
        }
        for g in ik {
            out.ik.insert(g.goal.clone(), IkMetric { residual: g.residual, reached: g.reached });
        }
        out
    }
}

/// One difference from golden that fails the frame.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct MetricFinding {
    /// The check (or `ik`) that differs.
    pub check: String,
    /// The subject (mesh, region, joint, goal) that differs; `None` for the check as a whole.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub subject: Option<String>,
    /// The approved value; `None` when golden has none (a new subject) or it is not a number.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub golden: Option<f64>,
    /// The value now; `None` when it is gone or not a number.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub new: Option<f64>,
    /// The difference in words, for the report.
    pub message: String,
}

fn finding(
    check: &str,
    subject: Option<&String>,
    golden: Option<f64>,
    new: Option<f64>,
    message: String,
) -> MetricFinding {
    MetricFinding { check: check.into(), subject: subject.cloned(), golden, new, message }
}

fn fmt(v: Option<f64>) -> String {
    v.map_or("not finite".into(), |v| format!("{v:.4}"))
}

/// The ways `new` is worse than `golden` (empty: the frame's metrics pass).
pub fn compare_metrics(
    golden: &FrameMetrics,
    new: &FrameMetrics,
    tol: &MetricTolerances,
    expect_failing: &[CheckName],
) -> Vec<MetricFinding> {
    let mut out = Vec::new();
    for (name, g) in &golden.checks {
        let Some(n) = new.checks.get(name) else {
            out.push(finding(name, None, None, None, format!("check {name} no longer runs (golden has it)")));
            continue;
        };
        if g.passed != n.passed {
            let what = if n.passed { "passes now but failed in golden" } else { "fails now but passed in golden" };
            out.push(finding(name, None, None, None, format!("check {name} {what}")));
        }
        for (subject, &gv) in &g.values {
            let nv = n.values.get(subject).copied();
            let worse = match (name.as_str(), gv, nv.flatten()) {
                (_, _, None) if nv.is_none() => {
                    if name == "intersection" || name == "joint_limits" || is_motion(name) {
                        None // gone: better
                    } else {
                        Some(format!("{subject} is no longer measured"))
                    }
                }
                (_, Some(_), None) => Some(format!("{subject}: value is not finite (golden {})", fmt(gv))),
                ("volume" | "local_volume", Some(a), Some(b))
                    if (b - 1.0).abs() > (a - 1.0).abs() + tol.volume_ratio =>
                {
                    Some(format!(
                        "{subject}: volume ratio {b:.4} is further from 1 than golden {a:.4} by more than {}",
                        tol.volume_ratio
                    ))
                }
                ("cross_section", Some(a), Some(b)) if b < a - tol.cross_section_ratio => Some(format!(
                    "{subject}: cross-section ratio {b:.4} below golden {a:.4} by more than {}",
                    tol.cross_section_ratio
                )),
                // The severity: intersection-curve length over the model's size. Grows beyond
                // 1% (and float noise across platforms) of golden's to count.
                ("intersection", Some(a), Some(b)) if b > a * 1.01 + 1e-6 => Some(format!(
                    "{subject}: crossing along {:.2}% of the model's size, golden {:.2}%",
                    b * 100.0,
                    a * 100.0
                )),
                ("joint_limits", Some(a), Some(b)) if b > a + tol.joint_limit => {
                    Some(format!("{subject}: beyond its limits by {b:.3}, golden {a:.3}"))
                }
                (motion, Some(a), Some(b)) if is_motion(motion) && b > a * 1.05 + 1e-9 => {
                    Some(format!("{subject}: {b:.4}, more than 5% beyond golden {a:.4}"))
                }
                ("ik", Some(a), Some(b)) if b > a + tol.ik_residual => {
                    Some(format!("{subject}: IK residual {b:.3e} over golden {a:.3e} + {}", tol.ik_residual))
                }
                _ => None,
            };
            if let Some(m) = worse {
                out.push(finding(name, Some(subject), gv, nv.flatten(), m));
            }
        }
        for (subject, nv) in &n.values {
            if g.values.contains_key(subject) {
                continue;
            }
            match name.as_str() {
                "intersection" => out.push(finding(
                    name,
                    Some(subject),
                    None,
                    *nv,
                    format!(
                        "new intersection: {subject} (crossing along {} of the model's size; golden has none)",
                        nv.map_or("?".into(), |v| format!("{:.2}%", v * 100.0))
                    ),
                )),
                motion if is_motion(motion) => out.push(finding(
                    name,
                    Some(subject),
                    None,
                    *nv,
                    format!("{subject} newly flagged by {name} ({}; golden does not flag it)", fmt(*nv)),
                )),
                "joint_limits" => out.push(finding(
                    name,
                    Some(subject),
                    None,
                    *nv,
                    format!("{subject} newly beyond its limits (by {})", fmt(*nv)),
                )),
                _ => {}
            }
        }
        for (key, faces) in &n.faces {
            let known = g.faces.get(key);
            let fresh: Vec<u32> = faces.iter().filter(|f| !known.is_some_and(|k| k.contains(f))).copied().collect();
            if !fresh.is_empty() && known.is_some() {
                let shown: Vec<String> = fresh.iter().take(12).map(u32::to_string).collect();
                out.push(finding(
                    name,
                    Some(key),
                    None,
                    None,
                    format!(
                        "{key}: {} intersecting face(s) not in golden: {}{}",
                        fresh.len(),
                        shown.join(", "),
                        if fresh.len() > 12 { ", ..." } else { "" }
                    ),
                ));
            }
        }
    }
    for name in new.checks.keys().filter(|k| !golden.checks.contains_key(*k)) {
        out.push(finding(name, None, None, None, format!("check {name} is new (not in golden): bless to approve it")));
    }
    for name in expect_failing.iter().map(|c| c.as_str()) {
        if new.checks.get(name).is_some_and(|c| c.passed) {
            out.push(finding(
                name,
                None,
                None,
                None,
                format!("check {name} passes, but the case expects it to fail (case.json expect_failing)"),
            ));
        }
    }
    for (goal, g) in &golden.ik {
        match new.ik.get(goal) {
            None => out.push(finding("ik", Some(goal), Some(g.residual), None, format!("IK goal {goal} is gone"))),
            Some(n) => {
                if g.reached && !n.reached {
                    out.push(finding(
                        "ik",
                        Some(goal),
                        Some(g.residual),
                        Some(n.residual),
                        format!(
                            "IK goal {goal} is no longer reached (residual {:.3e}, golden {:.3e})",
                            n.residual, g.residual
                        ),
                    ));
                } else if n.residual > g.residual + tol.ik_residual && !golden.checks.contains_key("ik") {
                    out.push(finding(
                        "ik",
                        Some(goal),
                        Some(g.residual),
                        Some(n.residual),
                        format!(
                            "IK goal {goal}: residual {:.3e} over golden {:.3e} + {}",
                            n.residual, g.residual, tol.ik_residual
                        ),
                    ));
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn result(check: &str, passed: bool, subjects: &[&str], values: &[f64]) -> CheckResult {
        CheckResult {
            check: CheckName::parse(check).unwrap(),
            passed,
            message: String::new(),
            subjects: subjects.iter().map(|s| s.to_string()).collect(),
            values: values.to_vec(),
            details: serde_json::Value::Null,
        }
    }

    fn metrics(checks: &[CheckResult]) -> FrameMetrics {
        FrameMetrics::new(1, checks, &[])
    }

    #[test]
    fn a_motion_finding_that_grows_or_appears_is_worse_and_one_that_goes_is_not() {
        let tol = MetricTolerances::default();
        let g = metrics(&[result("pop", false, &["LeftKnee"], &[2.0]), result("jitter", true, &[], &[])]);
        let same = metrics(&[result("pop", false, &["LeftKnee"], &[2.05]), result("jitter", true, &[], &[])]);
        assert!(compare_metrics(&g, &same, &tol, &[]).is_empty());
        let grown = metrics(&[result("pop", false, &["LeftKnee"], &[2.5]), result("jitter", true, &[], &[])]);
        let f = compare_metrics(&g, &grown, &tol, &[]);
        assert!(f.len() == 1 && f[0].check == "pop" && f[0].new == Some(2.5), "{f:?}");
        let other =
            metrics(&[result("pop", false, &["LeftKnee", "Hips"], &[2.0, 1.5]), result("jitter", true, &[], &[])]);
        let f = compare_metrics(&g, &other, &tol, &[]);
        assert!(f.len() == 1 && f[0].subject.as_deref() == Some("Hips"), "{f:?}");
        let jitter =
            metrics(&[result("pop", false, &["LeftKnee"], &[2.0]), result("jitter", false, &["Head"], &[0.01])]);
        assert!(compare_metrics(&g, &jitter, &tol, &[]).iter().any(|f| f.check == "jitter"));
    }

    #[test]
    fn equal_metrics_pass_and_survive_json() {
        let m =
            metrics(&[result("volume", true, &["leg#0"], &[0.99]), result("cross_section", true, &["knee"], &[0.8])]);
        let again: FrameMetrics = serde_json::from_str(&serde_json::to_string(&m).unwrap()).unwrap();
        assert_eq!(again, m);
        assert!(compare_metrics(&m, &again, &MetricTolerances::default(), &[]).is_empty());
    }

    #[test]
    fn worse_ratios_beyond_tolerance_fail_and_better_ones_pass() {
        let tol = MetricTolerances::default();
        let g = metrics(&[
            result("local_volume", true, &["knee"], &[0.97]),
            result("cross_section", true, &["knee"], &[0.8]),
        ]);
        let slightly = metrics(&[
            result("local_volume", true, &["knee"], &[0.968]),
            result("cross_section", true, &["knee"], &[0.795]),
        ]);
        assert!(compare_metrics(&g, &slightly, &tol, &[]).is_empty());
        let better = metrics(&[
            result("local_volume", true, &["knee"], &[1.0]),
            result("cross_section", true, &["knee"], &[0.9]),
        ]);
        assert!(compare_metrics(&g, &better, &tol, &[]).is_empty());
        let worse = metrics(&[
            result("local_volume", true, &["knee"], &[0.95]),
            result("cross_section", true, &["knee"], &[0.7]),
        ]);
        let f = compare_metrics(&g, &worse, &tol, &[]);
        assert_eq!(f.len(), 2, "{f:#?}");
        let local = f.iter().find(|f| f.check == "local_volume").unwrap();
        assert!(local.message.contains("knee: volume ratio 0.9500"), "{}", local.message);
        assert!(f.iter().any(|f| f.check == "cross_section" && f.new == Some(0.7)));
    }

    #[test]
    fn new_intersections_faces_limits_and_verdicts_fail() {
        let tol = MetricTolerances::default();
        let self_faces = |faces: Vec<u32>| {
            json!([IntersectionDetail {
                subject: "body#0 self".into(),
                pairs: 2,
                curve_length: Some(0.1),
                severity: 0.01,
                failed: true,
                faces: vec![jobs::check_details::MeshFaces { mesh: "body#0".into(), faces }],
                joints: Vec::new(),
                joint_pairs: Vec::new(),
            }])
        };
        let mut gi = result("intersection", false, &["body#0 self"], &[2.0]);
        gi.details = self_faces(vec![1, 2]);
        let g = metrics(&[gi, result("joint_limits", true, &[], &[])]);
        let mut ni = result("intersection", false, &["body#0 self", "body#0 x arm#0"], &[2.0, 5.0]);
        ni.details = self_faces(vec![1, 2, 9]);
        let n = metrics(&[ni, result("joint_limits", false, &["knee"], &[3.0])]);
        let f = compare_metrics(&g, &n, &tol, &[]);
        let text: Vec<&str> = f.iter().map(|f| f.message.as_str()).collect();
        assert!(text.iter().any(|m| m.contains("new intersection: body#0 x arm#0")), "{text:?}");
        assert!(text.iter().any(|m| m.contains("1 intersecting face(s) not in golden: 9")), "{text:?}");
        assert!(text.iter().any(|m| m.contains("joint_limits fails now")), "{text:?}");
        assert!(text.iter().any(|m| m.contains("knee newly beyond its limits")), "{text:?}");
    }

    #[test]
    fn ik_goals_and_expected_failures() {
        let tol = MetricTolerances::default();
        let goal = |residual: f64, reached: bool| IkGoalReport {
            goal: "foot".into(),
            solver: "fabrik".into(),
            target: [0.0; 3],
            residual,
            angle_residual_deg: None,
            iterations: 3,
            reached,
        };
        let g = FrameMetrics::new(1, &[result("local_volume", false, &["wrist"], &[0.5])], &[goal(1e-6, true)]);
        let n = FrameMetrics::new(1, &[result("local_volume", false, &["wrist"], &[0.5])], &[goal(0.2, false)]);
        let f = compare_metrics(&g, &n, &tol, &[CheckName::LocalVolume]);
        assert_eq!(f.len(), 1, "{f:#?}");
        assert!(f[0].message.contains("IK goal foot is no longer reached"));
        let fixed = FrameMetrics::new(1, &[result("local_volume", true, &["wrist"], &[0.99])], &[goal(1e-6, true)]);
        let f = compare_metrics(&g, &fixed, &tol, &[CheckName::LocalVolume]);
        assert!(f.iter().any(|f| f.message.contains("expects it to fail")), "{f:#?}");
    }
}
