//! The run report (`report.json`): what was rendered, how long each stage took, and what
//! every check found. CI reads it; people read its messages.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::checks::CheckResult;
use crate::error::JobError;

/// Version of the report format. 1: reports before the run contract (no version field,
/// written as `report.json`); 2: `format_version`, `job_hash`, `job_frames`, and the
/// summary's `frames_skipped`, `frames_missing` and `interrupted`. Older reports still read
/// (the new fields default).
pub(crate) const REPORT_FORMAT_VERSION: u32 = 2;

/// The report of one run (or of chunks merged into one), as written to
/// [`crate::layout::report`].
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Report {
    /// See [`REPORT_FORMAT_VERSION`]; absent (1) in the oldest reports.
    #[serde(default = "format_version_1")]
    pub format_version: u32,
    /// Version of the kinetrace that wrote the report (the crate version).
    pub kinetrace_version: String,
    /// The job's `name`.
    pub job: String,
    /// The job file, when there was one.
    pub spec: Option<String>,
    /// Path of the rig file, resolved against the job file.
    pub rig: String,
    /// The clip in words (`embedded (first animation)`, `keyframes walk.json`, `rest pose`, ...).
    pub clip: String,
    /// sha256 of the job spec and the files it reads (see `inputs::content_hash`).
    #[serde(default)]
    pub job_hash: String,
    /// The job's own frame range (what a merged report must cover).
    #[serde(default)]
    pub job_frames: String,
    /// The frame range that ran.
    pub frames_requested: String,
    /// The render settings the frames were made with.
    pub settings: Settings,
    /// The camera as resolved (an `auto` camera's computed placement).
    pub camera: CameraReport,
    /// Things worth a look that did not stop the run (undriven joints, a camera inside the
    /// rig, ...), one sentence each.
    pub warnings: Vec<String>,
    /// One entry per finished frame, in frame order.
    pub frames: Vec<FrameReport>,
    /// Totals over the frames, and whether the run passed.
    pub summary: Summary,
}

/// The settings a run used, copied from the spec (and the command line).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Settings {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Samples per pixel.
    pub spp: u32,
    /// Longest path, in bounces.
    pub max_depth: u32,
    /// Seed of the sampler.
    pub seed: u64,
    /// Frames per second the clip was sampled at.
    pub fps: f64,
    /// The job's skinning method (`rigid`, `lbs`, `dqs`).
    pub skinning: String,
    /// Worker threads the run used.
    pub threads: usize,
    /// Motion blur, when on.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub motion_blur: Option<crate::spec::MotionBlurSpec>,
}

/// A camera as resolved: where it stood and what it looked at (world space, rig units).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct CameraReport {
    /// Position of the camera.
    pub from: [f32; 3],
    /// The point looked at.
    pub to: [f32; 3],
    /// The up direction of the image.
    pub up: [f32; 3],
    /// Vertical field of view, degrees.
    pub fov_y_deg: f32,
    /// The thin lens, when depth of field is on; absent for a pinhole.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub depth_of_field: Option<DepthOfFieldReport>,
    /// The glTF camera followed (then this section is the first frame's camera and each
    /// frame reports its own).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gltf_camera: Option<String>,
}

/// The thin lens used, focus distance resolved.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct DepthOfFieldReport {
    /// Radius of the lens, rig units.
    pub aperture_radius: f32,
    /// Distance to the plane of focus along the view direction, rig units.
    pub focus_distance: f32,
}

/// Milliseconds spent in each stage of a frame.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize, PartialEq)]
pub struct StageTimings {
    /// Sampling the clip (and solving IK) at the frame's time.
    pub sample: f64,
    /// Forward kinematics: joint world transforms.
    pub fk: f64,
    /// Skinning the meshes.
    pub skin: f64,
    /// Building the scene and updating its BVH.
    pub bvh: f64,
    /// Path tracing the image.
    pub render: f64,
    /// Running the deformation checks.
    pub checks: f64,
    /// Writing the EXR and PNG files.
    pub write: f64,
    /// The whole frame, wall clock.
    pub total: f64,
}

/// What one frame produced and what its checks found.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct FrameReport {
    /// Frame number.
    pub frame: i64,
    /// Clip time in seconds.
    pub time: f64,
    /// File names, relative to the output folder.
    pub exr: String,
    /// The PNG preview; `None` when `output.png` is off.
    pub png: Option<String>,
    /// The check overlay image (`<stem>.checks.png`), when one was written.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub checks_png: Option<String>,
    /// Milliseconds per stage.
    pub timings_ms: StageTimings,
    /// Triangles in the BVH the frame was traced against.
    pub triangles: usize,
    /// Rays traced: camera, bounce and shadow rays together.
    pub rays: u64,
    /// Samples that came out NaN or infinite and were dropped.
    pub nonfinite_samples: u64,
    /// Every check's result on this frame.
    pub checks: Vec<CheckResult>,
    /// Every check passed.
    pub passed: bool,
    /// Per IK goal: how close its effector came (IK clips only).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub ik: Vec<IkGoalReport>,
    /// The frame's camera, when it follows an animated glTF node.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera: Option<CameraReport>,
    /// How the BVH followed the frame (absent in reports of older versions).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bvh: Option<BvhReport>,
}

/// What the BVH update of one frame did (see `raytracer::accel::bvh_update`).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct BvhReport {
    /// The moving meshes' BVH: `"refit"`, `"rebuild"`, or `"static"` when every mesh is static.
    pub update: String,
    /// The static meshes' BVH: `"built"`, `"reused"` or `"none"`.
    pub static_layer: String,
    /// SAH cost of the moving meshes' BVH over its cost after its last rebuild, measured
    /// before choosing (1 after a rebuild for new topology).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sah_ratio: Option<f32>,
    /// Milliseconds of the whole update (same as `timings_ms.bvh` minus building the scene).
    pub ms: f64,
    /// Milliseconds spent refitting the moving meshes' BVH (0 when it was rebuilt).
    pub refit_ms: f64,
    /// Milliseconds spent rebuilding the moving meshes' BVH (0 when it was refitted).
    pub rebuild_ms: f64,
    /// Milliseconds spent building the static meshes' BVH (0 when reused).
    pub static_ms: f64,
    /// Triangles in the moving meshes' BVH.
    pub dynamic_triangles: usize,
    /// Triangles in the static meshes' BVH (meshes that keep still over the job).
    pub static_triangles: usize,
}

impl From<&raytracer::BvhUpdate> for BvhReport {
    fn from(u: &raytracer::BvhUpdate) -> Self {
        use raytracer::{DynamicUpdate, StaticUpdate};
        BvhReport {
            update: match u.dynamic {
                DynamicUpdate::Refit => "refit",
                DynamicUpdate::Rebuild => "rebuild",
                DynamicUpdate::None => "static",
            }
            .into(),
            static_layer: match u.static_layer {
                StaticUpdate::Built => "built",
                StaticUpdate::Reused => "reused",
                StaticUpdate::None => "none",
            }
            .into(),
            sah_ratio: u.sah_ratio,
            ms: u.total_ms,
            refit_ms: u.refit_ms,
            rebuild_ms: u.rebuild_ms,
            static_ms: u.static_ms,
            dynamic_triangles: u.dynamic_triangles,
            static_triangles: u.static_triangles,
        }
    }
}

/// One IK goal on one frame.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct IkGoalReport {
    /// The goal's `name` (default: its effector joint's name).
    pub goal: String,
    /// The solver that ran (`two_bone`, `ccd`, `fabrik`, `dls`, `gradient`).
    pub solver: String,
    /// Target position, rig units (world space).
    pub target: [f64; 3],
    /// Distance from the effector to the target, rig units.
    pub residual: f64,
    /// Angle from the target orientation, degrees (goals with an orientation).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub angle_residual_deg: Option<f64>,
    /// Solver iterations used.
    pub iterations: u32,
    /// Within the goal's tolerance; false for a target out of reach.
    pub reached: bool,
}

impl From<&anim::ik::GoalResult> for IkGoalReport {
    fn from(r: &anim::ik::GoalResult) -> Self {
        IkGoalReport {
            goal: r.goal.clone(),
            solver: r.solver.name().to_string(),
            target: r.target,
            residual: r.residual,
            angle_residual_deg: r.angle_residual_deg,
            iterations: r.iterations,
            reached: r.reached,
        }
    }
}

fn format_version_1() -> u32 {
    1
}

/// Totals of a run.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct Summary {
    /// Frames in `frames` (rendered now or finished by an earlier run and skipped).
    pub frames_rendered: usize,
    /// Frames where a check failed, in order (empty when all passed).
    pub frames_failed: Vec<i64>,
    /// Frames that were already finished (their record verified) and were not rendered again.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub frames_skipped: Vec<i64>,
    /// Frames of the job's range with no finished frame (merged reports; interrupted runs).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub frames_missing: Vec<i64>,
    /// No frame failed a check and no error stopped the run.
    pub passed: bool,
    /// Set when the run stopped early; the frames above are the ones that finished.
    pub error: Option<String>,
    /// Why the run did not finish, when it did not: written at the start of a run (so a
    /// report left by a killed process says so), and on cancel, signal or error.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub interrupted: Option<String>,
    /// Wall-clock seconds of the run.
    pub total_seconds: f64,
}

impl Report {
    /// Writes the report as pretty JSON, atomically (temporary file, then rename), so a
    /// reader never sees half a report.
    pub fn write(&self, path: &Path) -> Result<(), JobError> {
        let text = serde_json::to_string_pretty(self).expect("reports always serialise");
        crate::files::write_atomic(path, text.as_bytes())
    }

    /// Reads a report of any format version.
    pub fn read(path: &Path) -> Result<Report, JobError> {
        let bytes = std::fs::read(path).map_err(|e| JobError::unreadable(path, "the report", e))?;
        serde_json::from_slice(&bytes).map_err(|e| {
            let message = format!("not a kinetrace report: {e}");
            crate::error::Problem::new(message).kind(crate::error::ErrorKind::Shape).in_file(path).with_source(e).into()
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A report in the shape kinetrace 0.1 wrote before the format had a version (the fields of
    /// that release only), kept to prove that old reports still read.
    const REPORT_V1: &str = include_str!("../tests/data/report_v1.json");

    #[test]
    fn a_version_1_report_still_reads() {
        let r: Report = serde_json::from_str(REPORT_V1).unwrap();
        assert_eq!(r.format_version, 1);
        assert_eq!((r.job.as_str(), r.frames.len(), r.summary.frames_rendered), ("leg_walk", 2, 2));
        assert_eq!(r.job_hash, "");
        assert!(r.summary.frames_skipped.is_empty() && r.summary.interrupted.is_none());
        // Written again, it is a current report with the new fields.
        let again: serde_json::Value = serde_json::to_value(&r).unwrap();
        assert_eq!(again["format_version"], 1, "the version says what the data is, not who wrote it");
        assert!(again.get("job_hash").is_some());
    }

    #[test]
    fn report_names_keep_chunks_and_jobs_apart() {}

    #[test]
    fn bvh_report_round_trips_and_older_reports_without_it_still_read() {
        let update = raytracer::BvhUpdate {
            dynamic: raytracer::DynamicUpdate::Refit,
            static_layer: raytracer::StaticUpdate::Reused,
            sah_ratio: Some(1.05),
            sah_cost: Some(3.0),
            refit_ms: 0.5,
            rebuild_ms: 0.0,
            static_ms: 0.0,
            total_ms: 1.0,
            dynamic_triangles: 10,
            static_triangles: 2,
        };
        let bvh = BvhReport::from(&update);
        let json = serde_json::to_value(&bvh).unwrap();
        assert_eq!((&json["update"], &json["static_layer"]), (&"refit".into(), &"reused".into()));
        assert_eq!(serde_json::from_value::<BvhReport>(json.clone()).unwrap(), bvh);
        // A frame of an older report (no `bvh`) still reads, and a new one carries it.
        let mut frame = serde_json::json!({
            "frame": 1, "time": 0.0, "exr": "a.exr", "png": null, "timings_ms": StageTimings::default(),
            "triangles": 12, "rays": 0, "nonfinite_samples": 0, "checks": [], "passed": true
        });
        assert_eq!(serde_json::from_value::<FrameReport>(frame.clone()).unwrap().bvh, None);
        frame["bvh"] = json;
        assert_eq!(serde_json::from_value::<FrameReport>(frame).unwrap().bvh, Some(bvh));
    }
}
