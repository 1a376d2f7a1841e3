//! The per-frame checks and their results, as the report shows them.
//!
//! One file per check:
//! * `joint_limits`: joint values against their limits.
//! * `volume`: each mesh's enclosed volume (of its closed parts) against the rest pose,
//!   scaled by what the joints' own scales leave.
//! * `local` (`local_volume`, `cross_section`): per joint region, see [`anim::deform::local`].
//! * `intersection`: self-intersections (collisions and folds, per pair of joints, beyond
//!   the rest pose's), mesh-mesh intersections and (optionally) faces below the ground.
//! * `ik`: IK goals' residuals, when the IK clip sets a limit.
//! * `motion` (`foot_slide`, `floor`, `pop`, `jitter`): the motion over the job's whole
//!   range, analysed once ([`MotionChecks`], cached) and read off per frame.
//!
//! [`CheckBaseline`] (in `baseline`) holds what they compare against, measured once per job.
//!
//! Besides the results, [`run_checks_with_masks`] returns per-face masks for the renderer
//! (`check.intersection`, `check.volume`).

mod baseline;
pub mod details;
mod ik;
mod intersection;
mod joint_limits;
mod local;
mod motion;
#[cfg(test)]
mod tests;
mod volume;

pub(crate) use baseline::CheckBaseline;
pub use details::CheckName;
pub(crate) use ik::ik_check;
pub use local::SLAB_ALLOWANCE;
pub(crate) use motion::{MotionChecks, any_motion_check};

use serde::{Deserialize, Serialize};

use crate::evaluate::Evaluator;
use crate::spec::ChecksSpec;
use anim::SkinnedMesh;

/// One check's verdict on one frame.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct CheckResult {
    /// Which check.
    pub check: CheckName,
    /// The frame is within the check's limit.
    pub passed: bool,
    /// One sentence a person can act on.
    pub message: String,
    /// Joints or meshes involved.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub subjects: Vec<String>,
    /// The measured values (per subject, same order).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub values: Vec<f64>,
    /// Check-specific detail (per-mesh closedness, intersecting faces, nearby joints, ...),
    /// written from the check's types in [`details`] and read back with
    /// [`CheckResult::details_as`].
    #[serde(default, skip_serializing_if = "serde_json::Value::is_null")]
    pub details: serde_json::Value,
}

impl CheckResult {
    fn new(check: CheckName, passed: bool, message: String, subjects: Vec<String>, values: Vec<f64>) -> Self {
        CheckResult { check, passed, message, subjects, values, details: serde_json::Value::Null }
    }

    /// Attaches the check's typed details.
    fn with_details<T: Serialize>(mut self, details: &[T]) -> Self {
        // Serialising plain structs of numbers, strings and lists cannot fail.
        self.details = serde_json::to_value(details).unwrap_or(serde_json::Value::Null);
        self
    }

    /// The details read back as the check's type (e.g. [`details::IntersectionDetail`]);
    /// empty when there are none.
    pub fn details_as<T: serde::de::DeserializeOwned>(&self) -> Result<Vec<T>, serde_json::Error> {
        if self.details.is_null() {
            return Ok(Vec::new());
        }
        serde_json::from_value(self.details.clone())
    }
}

pub(crate) fn mesh_label(m: &SkinnedMesh) -> String {
    format!("{}#{}", m.name, m.primitive)
}

/// How many failures a check's message names; the report's `subjects` and `details` list
/// them all.
const MESSAGE_ITEMS: usize = 8;

/// The worst [`MESSAGE_ITEMS`] of `(severity, text)` failures, worst first, joined by `separator`,
/// with how many more there are: a rig of 900 joints gets one readable sentence.
pub(crate) fn worst_first(mut items: Vec<(f64, String)>, separator: &str) -> String {
    items.sort_by(|a, b| b.0.total_cmp(&a.0));
    let more = items.len().saturating_sub(MESSAGE_ITEMS);
    let mut text = items.into_iter().take(MESSAGE_ITEMS).map(|(_, t)| t).collect::<Vec<_>>().join(separator);
    if more > 0 {
        text.push_str(&format!(" and {more} more"));
    }
    text
}

/// At most 20 items of a list, comma-separated.
pub(crate) fn list<T: std::fmt::Display>(items: impl Iterator<Item = T>) -> String {
    let all: Vec<String> = items.map(|x| x.to_string()).collect();
    if all.len() > 20 { format!("{}, ... ({} in all)", all[..20].join(", "), all.len()) } else { all.join(", ") }
}

/// Per-face data for the renderer, one value per triangle of each rig mesh (empty when the
/// check that fills it is off).
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct FaceMasks {
    /// 1 for faces in an intersection that the rest pose does not have.
    pub intersection: Vec<f32>,
    /// Signed local volume change of the face's joint region (`ratio - 1`); where a bone's
    /// cross-section fails, its pinched slab's faces read the pinch (`radius ratio - 1`)
    /// when that is the larger change.
    pub volume: Vec<f32>,
}

/// Runs the enabled checks on the evaluator's current frame.
#[cfg(test)]
pub(crate) fn run_checks(spec: &ChecksSpec, baseline: &CheckBaseline, eval: &Evaluator) -> Vec<CheckResult> {
    run_checks_with_masks(spec, baseline, eval).0
}

/// Runs the enabled checks and also returns the per-face masks, one per rig mesh.
pub(crate) fn run_checks_with_masks(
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
        results.push(joint_limits::check(spec, eval));
    }
    if let Some(max) = spec.max_volume_change
        && let Some(r) = volume::check(max, baseline, eval)
    {
        results.push(r);
    }
    if local_on {
        results.extend(local::check(spec, baseline, eval, &mut masks));
    }
    if intersect_on {
        results.push(intersection::check(spec, baseline, eval, &mut masks));
    }
    (results, masks)
}
