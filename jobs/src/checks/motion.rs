//! The motion checks (`foot_slide`, `floor`, `pop`, `jitter`; the maths is
//! [`anim::motion`]): unlike the deformation checks they judge the clip over time, so they
//! are computed **once over the job's whole frame range** (every frame from its first to its
//! last, whatever the range's step) and each frame's verdict is read off that one analysis.
//! A chunk of a farm render therefore gives the same verdicts as one run over everything.
//! Sampling the job and caching the analysis is [`crate::motion_analysis`]'s (it needs the
//! loaded job, which this module must not know: `load` uses the checks).
//!
//! Every threshold is a fraction of the character's size ([`MotionSubject::size`]). A check
//! that needs contacts (`foot_slide`, `floor`) and finds none gives one warning and no
//! verdicts; so does a job whose range is too long to hold in memory
//! ([`crate::motion_analysis::MAX_SAMPLES`]).

use anim::motion::{MotionAnalysis, MotionSubject};
use serde::{Deserialize, Serialize};

use super::details::{FloorDetail, FloorProblem, FootSlideDetail, JitterDetail, PopDetail};
use super::{CheckName, CheckResult, worst_first};
use crate::spec::ChecksSpec;

/// The motion analysis of a job: what [`MotionChecks::results`] reads each frame's verdicts from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MotionChecks {
    /// The frame number of the analysis' first sample (sample `i` is frame `first_frame + i`).
    pub first_frame: i64,
    /// Frames per second of the samples.
    pub fps: f64,
    /// The character as the checks see it.
    pub subject: MotionSubject,
    /// The findings and the plotted series; `None` when the motion checks are all off or
    /// the range is too long.
    pub analysis: Option<MotionAnalysis>,
    /// Why a check gives no verdicts (no contacts, too long), one sentence each.
    pub warnings: Vec<String>,
}

/// Whether any motion check is on.
pub(crate) fn any_motion_check(spec: &ChecksSpec) -> bool {
    spec.foot_slide.is_some() || spec.floor.is_some() || spec.pop.is_some() || spec.jitter.is_some()
}

impl MotionChecks {
    /// The motion checks' verdicts on `frame` (one result per check that is on and has
    /// what it needs).
    pub fn results(&self, spec: &ChecksSpec, frame: i64) -> Vec<CheckResult> {
        let Some(a) = &self.analysis else { return Vec::new() };
        let Some(i) =
            frame.checked_sub(self.first_frame).and_then(|i| usize::try_from(i).ok()).filter(|i| *i < a.frames)
        else {
            return Vec::new();
        };
        let at = |k: usize| self.first_frame + k as i64;
        let size = a.size;
        let unit = self.subject.size_source.as_str();
        let mut out = Vec::new();
        let has_contacts = !self.subject.contacts.is_empty();
        if let Some(max) = spec.foot_slide.filter(|_| has_contacts) {
            let here: Vec<FootSlideDetail> = a
                .slides
                .iter()
                .filter(|s| s.start <= i && i <= s.end)
                .map(|s| FootSlideDetail {
                    joint: s.name.clone(),
                    first_frame: at(s.start),
                    last_frame: at(s.end),
                    distance: s.distance,
                    distance_units: s.distance * size,
                    speed: s.speed,
                    threshold: s.threshold,
                })
                .collect();
            let message = if here.is_empty() {
                format!("no planted contact slides beyond {max} of the {unit}")
            } else {
                let items = here
                    .iter()
                    .map(|d| {
                        (
                            d.distance,
                            format!(
                                "{} slides {:.3} of the {unit} ({:.3} units) at {:.2}/s over frames {}-{}",
                                d.joint, d.distance, d.distance_units, d.speed, d.first_frame, d.last_frame
                            ),
                        )
                    })
                    .collect();
                format!("{} (limit {max})", worst_first(items, "; "))
            };
            out.push(finding(CheckName::FootSlide, message, here.iter().map(|d| (d.joint.clone(), d.distance)), &here));
        }
        if let (Some(max), Some(fl)) = (spec.floor, a.floor.as_ref().filter(|_| has_contacts)) {
            let mut here: Vec<FloorDetail> = fl
                .penetrations
                .iter()
                .filter(|p| p.start <= i && i <= p.end)
                .map(|p| FloorDetail {
                    problem: FloorProblem::BelowFloor,
                    subject: p.subject.clone(),
                    first_frame: at(p.start),
                    last_frame: at(p.end),
                    frame: at(p.frame),
                    value: p.depth,
                    floor_height: fl.height,
                    fall: None,
                })
                .collect();
            here.extend(fl.hovers.iter().filter(|h| h.start <= i && i <= h.end).map(|h| FloorDetail {
                problem: FloorProblem::Hover,
                subject: "root".into(),
                first_frame: at(h.start),
                last_frame: at(h.end),
                frame: at(h.start),
                value: h.height,
                floor_height: fl.height,
                fall: Some(h.fall),
            }));
            let message = if here.is_empty() {
                format!("on the floor (height {:.4}, {:?}) within {max} of the {unit}", fl.height, fl.source)
            } else {
                let items = here
                    .iter()
                    .map(|d| match d.problem {
                        FloorProblem::BelowFloor => (
                            d.value,
                            format!(
                                "{} {:.3} of the {unit} below the floor at {:.4} (deepest on frame {}, frames {}-{})",
                                d.subject, d.value, d.floor_height, d.frame, d.first_frame, d.last_frame
                            ),
                        ),
                        FloorProblem::Hover => (
                            d.value,
                            format!(
                                "hovering {:.3} of the {unit} above the floor over frames {}-{} (falls at {:.2} g)",
                                d.value,
                                d.first_frame,
                                d.last_frame,
                                d.fall.unwrap_or(0.0)
                            ),
                        ),
                    })
                    .collect();
                worst_first(items, "; ")
            };
            let subjects = here.iter().map(|d| {
                let key = match d.problem {
                    FloorProblem::BelowFloor => format!("{} below", d.subject),
                    FloorProblem::Hover => "hover".to_string(),
                };
                (key, d.value)
            });
            out.push(finding(CheckName::Floor, message, subjects, &here));
        }
        if spec.pop.is_some() {
            let here: Vec<PopDetail> = a
                .pops
                .iter()
                .filter(|p| p.start <= i && i <= p.end)
                .map(|p| PopDetail {
                    joint: p.name.clone(),
                    frame: at(p.frame),
                    first_frame: at(p.start),
                    last_frame: at(p.end),
                    acceleration: p.acceleration,
                    threshold: p.threshold,
                    linear: p.linear,
                })
                .collect();
            let message = if here.is_empty() {
                "no joint pops".to_string()
            } else {
                let items = here
                    .iter()
                    .map(|d| {
                        let what = if d.linear {
                            format!(
                                "{} position jumps: {:.0} sizes/s^2 (limit {:.0})",
                                d.joint, d.acceleration, d.threshold
                            )
                        } else {
                            format!("{} pops: {:.0} deg/s^2 (limit {:.0})", d.joint, d.acceleration, d.threshold)
                        };
                        (d.acceleration / d.threshold, format!("{what} on frame {}", d.frame))
                    })
                    .collect();
                worst_first(items, "; ")
            };
            let subjects = here.iter().map(|d| {
                let key = if d.linear { format!("{} position", d.joint) } else { d.joint.clone() };
                (key, d.acceleration / d.threshold)
            });
            out.push(finding(CheckName::Pop, message, subjects, &here));
        }
        if let Some(max) = spec.jitter.filter(|_| anim::motion::jitter::jitter_measurable(self.fps)) {
            let here: Vec<JitterDetail> = a
                .jitter
                .iter()
                .filter(|j| j.start <= i && i <= j.end)
                .map(|j| JitterDetail {
                    joint: j.name.clone(),
                    first_frame: at(j.start),
                    last_frame: at(j.end),
                    frame: at(j.frame),
                    energy: j.energy,
                    threshold: j.threshold,
                })
                .collect();
            let message = if here.is_empty() {
                format!("no joint jitters beyond {max} of the {unit}")
            } else {
                let items = here
                    .iter()
                    .map(|d| {
                        (
                            d.energy,
                            format!(
                                "{} jitters {:.4} of the {unit} over frames {}-{}",
                                d.joint, d.energy, d.first_frame, d.last_frame
                            ),
                        )
                    })
                    .collect();
                format!("{} (limit {max})", worst_first(items, "; "))
            };
            out.push(finding(CheckName::Jitter, message, here.iter().map(|d| (d.joint.clone(), d.energy)), &here));
        }
        out
    }
}

/// A result that fails when it has details; one value per subject (the largest).
fn finding<T: Serialize>(
    check: CheckName,
    message: String,
    subjects: impl Iterator<Item = (String, f64)>,
    details: &[T],
) -> CheckResult {
    let mut names: Vec<String> = Vec::new();
    let mut values: Vec<f64> = Vec::new();
    for (s, v) in subjects {
        match names.iter().position(|n| *n == s) {
            Some(k) => values[k] = values[k].max(v),
            None => {
                names.push(s);
                values.push(v);
            }
        }
    }
    let r = CheckResult::new(check, details.is_empty(), message, names, values);
    if details.is_empty() { r } else { r.with_details(details) }
}
