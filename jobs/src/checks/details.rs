//! What the checks report, as types: the check names, and the details each check attaches
//! to its result. The report keeps a check's details as JSON (each check has its own shape);
//! they are written from these types and read back into them ([`CheckResult::details_as`]),
//! so a field cannot be misspelt on one side.
//!
//! [`CheckResult::details_as`]: super::CheckResult::details_as

use std::fmt;

use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// The checks, by the names the report, `expect_failing` and golden metrics use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum CheckName {
    /// Joint values against their limits.
    JointLimits,
    /// Each mesh's enclosed volume against the rest pose.
    Volume,
    /// Per joint region: the region's and its slabs' volumes.
    LocalVolume,
    /// Per bone: the smallest cross-section radius against the rest pose.
    CrossSection,
    /// Self-, mesh-mesh and ground intersections.
    Intersection,
    /// IK goals' residuals.
    Ik,
    /// Contacts (feet, toes, paws) that slide while planted.
    FootSlide,
    /// The skin or a contact below the floor, or the character hovering above it.
    Floor,
    /// One-frame snaps of a joint's rotation (or the root's position).
    Pop,
    /// High-frequency noise on a joint's motion.
    Jitter,
}

impl CheckName {
    /// Every check, in report order.
    pub const ALL: [CheckName; 10] = [
        CheckName::JointLimits,
        CheckName::Volume,
        CheckName::LocalVolume,
        CheckName::CrossSection,
        CheckName::Intersection,
        CheckName::Ik,
        CheckName::FootSlide,
        CheckName::Floor,
        CheckName::Pop,
        CheckName::Jitter,
    ];

    /// The motion checks: judged over the job's whole frame range at once, not per frame.
    pub const MOTION: [CheckName; 4] = [CheckName::FootSlide, CheckName::Floor, CheckName::Pop, CheckName::Jitter];

    /// The name as the report writes it.
    pub fn as_str(self) -> &'static str {
        match self {
            CheckName::JointLimits => "joint_limits",
            CheckName::Volume => "volume",
            CheckName::LocalVolume => "local_volume",
            CheckName::CrossSection => "cross_section",
            CheckName::Intersection => "intersection",
            CheckName::Ik => "ik",
            CheckName::FootSlide => "foot_slide",
            CheckName::Floor => "floor",
            CheckName::Pop => "pop",
            CheckName::Jitter => "jitter",
        }
    }

    /// The check of that name (`None` for a name that is no check).
    pub fn parse(name: &str) -> Option<CheckName> {
        CheckName::ALL.into_iter().find(|c| c.as_str() == name)
    }
}

impl fmt::Display for CheckName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl PartialEq<str> for CheckName {
    fn eq(&self, other: &str) -> bool {
        self.as_str() == other
    }
}

impl PartialEq<&str> for CheckName {
    fn eq(&self, other: &&str) -> bool {
        self.as_str() == *other
    }
}

impl PartialEq<String> for CheckName {
    fn eq(&self, other: &String) -> bool {
        self.as_str() == other
    }
}

/// `volume`: one mesh.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VolumeDetail {
    /// The mesh, `name#primitive`.
    pub mesh: String,
    /// Volume over the expected volume (NaN, written `null`, when not measurable).
    #[serde(with = "nan_as_null")]
    pub ratio: f64,
    /// The closed parts' volume on this frame.
    #[serde(with = "nan_as_null")]
    pub volume: f64,
    /// The closed parts' volume in the rest pose.
    pub rest_volume: f64,
    /// The rest volume times what the joints' own scales leave.
    #[serde(with = "nan_as_null")]
    pub expected_volume: f64,
    /// Whether every part of the mesh is closed.
    pub closed: bool,
    /// Closed connected parts.
    pub closed_parts: usize,
    /// Open connected parts (not measured).
    pub open_parts: usize,
    /// Edges with one face.
    pub boundary_edges: usize,
}

/// `local_volume`: one joint region.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LocalVolumeDetail {
    /// The region's joint.
    pub joint: String,
    /// The mesh, `name#primitive`.
    pub mesh: String,
    /// The judged ratio: the region's or its most changed slab's.
    #[serde(with = "nan_as_null")]
    pub ratio: f64,
    /// Where along the bone the judged slab is (0 at the joint); `None` for the region.
    pub along_bone: Option<f64>,
    /// The whole region's ratio.
    pub region_ratio: Option<f64>,
    /// Faces in the region.
    pub faces: usize,
}

/// `cross_section`: one bone.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CrossSectionDetail {
    /// The bone's joint.
    pub joint: String,
    /// The mesh, `name#primitive`.
    pub mesh: String,
    /// The smallest slab radius over its rest radius.
    #[serde(with = "nan_as_null")]
    pub ratio: f64,
    /// Where along the bone that slab is (0 at the joint).
    pub along_bone: f64,
}

/// `intersection`: one subject (a mesh's collisions or folds, two meshes, the ground).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IntersectionDetail {
    /// `mesh#0 self`, `mesh#0 folds`, `a#0 x b#0`, `mesh#0 below ground`.
    pub subject: String,
    /// Crossing face pairs (faces below the ground for the ground).
    pub pairs: usize,
    /// Length of the intersection curves beyond the rest pose's (rig units); `None` for
    /// the ground.
    pub curve_length: Option<f64>,
    /// Curve length (or depth below the ground) over the model's size.
    pub severity: f64,
    /// Whether this subject fails the check.
    pub failed: bool,
    /// The faces involved, per mesh.
    pub faces: Vec<MeshFaces>,
    /// Joints near the faces.
    pub joints: Vec<String>,
    /// Per pair of joints (self-intersections only).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub joint_pairs: Vec<JointPairDetail>,
}

/// Faces of one mesh.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MeshFaces {
    /// The mesh, `name#primitive`.
    pub mesh: String,
    /// Face indices.
    pub faces: Vec<u32>,
}

/// A self-intersection between the regions of two joints.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JointPairDetail {
    /// The two joints (the same joint twice within one region).
    pub joints: [String; 2],
    /// Edges between them in the skeleton.
    pub hops: Option<usize>,
    /// A fold (one region, or two that touch on the skin) rather than a collision.
    pub fold: bool,
    /// Crossing face pairs.
    pub pairs: usize,
    /// Their intersection curves' length on this frame.
    pub curve_length: f64,
    /// The rest pose's curve length between the same joints.
    pub rest_curve_length: f64,
}

/// `foot_slide`: one contact phase that slid, on every frame of the phase.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FootSlideDetail {
    /// The contact joint.
    pub joint: String,
    /// First frame of the contact phase.
    pub first_frame: i64,
    /// Last frame of the contact phase.
    pub last_frame: i64,
    /// Horizontal travel over the character's size.
    pub distance: f64,
    /// The same in rig units.
    pub distance_units: f64,
    /// Mean horizontal speed, sizes per second.
    pub speed: f64,
    /// The threshold (fraction of the size).
    pub threshold: f64,
}

/// What a [`FloorDetail`] found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FloorProblem {
    /// The lowest point is below the floor.
    BelowFloor,
    /// Airborne without falling.
    Hover,
}

/// `floor`: one stretch below the floor or hovering, on every frame of it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FloorDetail {
    /// Below the floor or hovering.
    pub problem: FloorProblem,
    /// What is lowest (`skin` or a contact joint); `root` for hovering.
    pub subject: String,
    /// First frame of the stretch.
    pub first_frame: i64,
    /// Last frame of the stretch.
    pub last_frame: i64,
    /// The deepest frame (below the floor) or the first (hovering).
    pub frame: i64,
    /// Depth below, or mean height above, the floor over the character's size.
    pub value: f64,
    /// The floor's height (rig units).
    pub floor_height: f64,
    /// Hovering: the root's fitted fall as a fraction of gravity (about 1 in a jump).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fall: Option<f64>,
}

/// `pop`: one pop, on each of its flagged frames.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PopDetail {
    /// The joint (for a linear pop, the root whose position jumps).
    pub joint: String,
    /// The frame of the largest acceleration.
    pub frame: i64,
    /// First flagged frame.
    pub first_frame: i64,
    /// Last flagged frame.
    pub last_frame: i64,
    /// The acceleration: degrees/s^2, or sizes/s^2 for `linear`.
    pub acceleration: f64,
    /// The joint's threshold in the same unit.
    pub threshold: f64,
    /// The root's position, not a rotation.
    pub linear: bool,
}

/// `jitter`: one joint's jittery stretch, on each of its frames.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JitterDetail {
    /// The joint.
    pub joint: String,
    /// First frame over the threshold.
    pub first_frame: i64,
    /// Last frame over the threshold.
    pub last_frame: i64,
    /// The frame of the highest energy.
    pub frame: i64,
    /// The energy there: median smoothing residual over the size.
    pub energy: f64,
    /// The threshold.
    pub threshold: f64,
}

/// Non-finite numbers as JSON `null` (how serde_json writes them) and `null` back as NaN,
/// so a detail round-trips whatever it measured.
mod nan_as_null {
    use super::*;

    pub(super) fn serialize<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
        if v.is_finite() { s.serialize_f64(*v) } else { s.serialize_none() }
    }

    pub(super) fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_through_their_report_spelling() {
        for c in CheckName::ALL {
            assert_eq!(CheckName::parse(c.as_str()), Some(c));
            assert_eq!(serde_json::to_value(c).unwrap(), serde_json::json!(c.as_str()));
            assert_eq!(serde_json::from_value::<CheckName>(serde_json::json!(c.as_str())).unwrap(), c);
        }
        assert_eq!(CheckName::parse("volumes"), None);
        assert!(CheckName::LocalVolume == "local_volume");
    }

    #[test]
    fn a_non_finite_ratio_is_written_null_and_read_back_nan() {
        let d =
            CrossSectionDetail { joint: "knee".into(), mesh: "leg#0".into(), ratio: f64::INFINITY, along_bone: 0.5 };
        let v = serde_json::to_value(&d).unwrap();
        assert_eq!(v["ratio"], serde_json::Value::Null);
        let back: CrossSectionDetail = serde_json::from_value(v).unwrap();
        assert!(back.ratio.is_nan() && back.joint == "knee");
    }
}
