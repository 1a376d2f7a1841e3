//! The small JSON rig description: joints with types and limits, bones with lengths, and a
//! generated capsule skin. Format (angles in degrees, lengths in rig units):
//!
//! ```json
//! { "version": 1, "name": "leg",
//!   "joints": [
//!     { "name": "pelvis", "type": "free", "offset": [0, 0.95, 0] },
//!     { "name": "hip", "parent": "pelvis", "type": "pin", "axis": [0, 0, 1],
//!       "limits_deg": [-60, 60], "bone": { "direction": [0, -1, 0], "length": 0.45, "radius": 0.07 } },
//!     { "name": "knee", "parent": "hip", "type": "pin", "axis": [0, 0, 1],
//!       "limits_deg": [-150, 0], "bone": { "length": 0.43, "radius": 0.055 } } ],
//!   "mesh": { "segments": 16, "cap_rings": 4, "body_rings": 12, "blend": 0.3 } }
//! ```
//! A joint's `offset` (from its parent, in the parent's frame) defaults to the end of the
//! parent's bone; a bone's `direction` defaults to the parent bone's direction (straight on),
//! or +Y for a root.

use std::path::Path;

use glam::{DQuat, DVec3, EulerRot};
use serde::Deserialize;

use crate::error::{Error, Result};
use crate::import::capsule::{Bone, CapsuleOptions, capsule_mesh};
use crate::joint::JointKind;
use crate::rig::{Rig, RigSource};
use crate::skeleton::{Joint, Skeleton};
use crate::transform::Transform;

/// A kinetrace JSON rig file: joints with types and limits, bones, and the generated capsule
/// skin (angles in degrees, lengths in rig units).
#[derive(Debug, Clone, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RigDesc {
    /// Format version; must be 1.
    pub version: u32,
    /// The rig's name, used for its mesh and in reports.
    pub name: String,
    /// The joints, parents before children; at least one, names unique.
    pub joints: Vec<JointDesc>,
    /// Tessellation and colour of the generated capsule skin (default: 16 segments, 4 cap rings, 12
    /// body rings, blend 0.3, grey).
    #[serde(default)]
    pub mesh: MeshDesc,
}

/// How a joint moves relative to its parent.
#[derive(Debug, Clone, Copy, Deserialize, schemars::JsonSchema, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum JointType {
    /// Rotation about `axis` by one angle, optionally limited by `limits_deg`.
    Pin,
    /// Free rotation, optionally limited by a swing cone and a twist range about `twist_axis`.
    Ball,
    /// Slide along `axis` by one offset, optionally limited by `limits`.
    Prismatic,
    /// Free rotation and translation (a root that moves through the world).
    Free,
    /// Does not move relative to its parent.
    Fixed,
}

/// One joint: where it sits on its parent, how it moves, and the bone it carries.
#[derive(Debug, Clone, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct JointDesc {
    /// The joint's name, unique in the rig; clips and goals refer to it.
    pub name: String,
    /// Name of the parent joint (which must come earlier); absent for a root.
    #[serde(default)]
    pub parent: Option<String>,
    /// How the joint moves: `pin`, `ball`, `prismatic`, `free` or `fixed`.
    #[serde(rename = "type")]
    pub kind: JointType,
    /// Translation from the parent joint, in the parent's frame.
    #[serde(default)]
    pub offset: Option<[f64; 3]>,
    /// Rest rotation relative to the parent, intrinsic XYZ Euler angles in degrees.
    #[serde(default)]
    pub rotation_deg: Option<[f64; 3]>,
    /// Axis of a pin (rotation) or prismatic (slide) joint, in the joint's rest frame.
    #[serde(default)]
    pub axis: Option<[f64; 3]>,
    /// Angle range of a pin joint, degrees.
    #[serde(default)]
    pub limits_deg: Option<[f64; 2]>,
    /// Slide range of a prismatic joint, rig units.
    #[serde(default)]
    pub limits: Option<[f64; 2]>,
    /// Twist axis of a ball joint, in the joint's rest frame (default: the bone direction);
    /// the swing and twist limits below are measured against it.
    #[serde(default)]
    pub twist_axis: Option<[f64; 3]>,
    /// Largest swing of a ball joint away from its twist axis, degrees, >= 0; absent: unlimited.
    #[serde(default)]
    pub swing_limit_deg: Option<f64>,
    /// Twist range of a ball joint about its twist axis, degrees `[min, max]`; absent: unlimited.
    #[serde(default)]
    pub twist_limits_deg: Option<[f64; 2]>,
    /// The bone this joint moves (gets a capsule in the generated skin).
    #[serde(default)]
    pub bone: Option<BoneDesc>,
}

/// A bone: a capsule from the joint's origin along `direction`.
#[derive(Debug, Clone, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct BoneDesc {
    /// Length of the bone, rig units, > 0; a child joint's `offset` defaults to its end.
    pub length: f64,
    /// Radius of the bone's capsule, rig units, > 0.
    pub radius: f64,
    /// Direction of the bone in the joint's frame (normalised); absent: the parent bone's
    /// direction, or +Y for a root.
    #[serde(default)]
    pub direction: Option<[f64; 3]>,
}

/// Tessellation, blending and colour of the generated capsule skin.
#[derive(Debug, Clone, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct MeshDesc {
    /// Vertices around each bone's axis, 3 to 1024 (default 16).
    pub segments: u32,
    /// Latitude rings per hemispherical cap, 1 to 256 (default 4).
    pub cap_rings: u32,
    /// Rings along each capsule's cylinder, 1 to 1024 (default 12); more rings bend more smoothly.
    pub body_rings: u32,
    /// Blend length at joints, as a fraction of the bone length (0 to 0.5; default 0.3).
    pub blend: f64,
    /// Linear RGB colour of the skin (default grey `[0.8, 0.8, 0.8]`).
    pub color: [f32; 3],
}

impl Default for MeshDesc {
    fn default() -> Self {
        let d = CapsuleOptions::default();
        MeshDesc {
            segments: d.segments,
            cap_rings: d.cap_rings,
            body_rings: d.body_rings,
            blend: d.blend,
            color: [0.8, 0.8, 0.8],
        }
    }
}

/// Reads and builds a JSON rig file.
pub fn load_json_rig(path: &Path) -> Result<Rig> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let de = &mut serde_json::Deserializer::from_str(&text);
    let desc: RigDesc = serde_path_to_error::deserialize(de).map_err(|e| Error::json(Some(path), e))?;
    build_rig(&desc).map_err(|e| e.in_file(path))
}

fn unit(v: [f64; 3], field: &str) -> Result<DVec3> {
    let v = DVec3::from(v);
    if !v.is_finite() || v.length() < 1e-12 {
        return Err(Error::field(field, "must be a finite, non-zero vector"));
    }
    Ok(v.normalize())
}

fn range(r: [f64; 2], field: &str) -> Result<(f64, f64)> {
    if !(r[0].is_finite() && r[1].is_finite()) || r[0] > r[1] {
        return Err(Error::field(field, format!("must be [min, max] with min <= max, got [{}, {}]", r[0], r[1])));
    }
    Ok((r[0], r[1]))
}

/// Builds a rig from its description, validating every field.
pub fn build_rig(desc: &RigDesc) -> Result<Rig> {
    if desc.version != 1 {
        return Err(Error::field("version", format!("must be 1, got {}", desc.version)));
    }
    if desc.joints.is_empty() {
        return Err(Error::field("joints", "must list at least one joint"));
    }
    let mut joints: Vec<Joint> = Vec::with_capacity(desc.joints.len());
    // Bone direction (joint frame) and length of each joint's bone, for defaults and capsules.
    let mut bone_dirs: Vec<Option<(DVec3, f64, f64)>> = Vec::with_capacity(desc.joints.len());
    for (i, jd) in desc.joints.iter().enumerate() {
        let at = |f: &str| format!("joints[{i}].{f}");
        let parent = match &jd.parent {
            None => None,
            Some(p) => Some(joints.iter().position(|j| &j.name == p).ok_or_else(|| {
                Error::field(at("parent"), format!("no joint named '{p}' comes before joint '{}'", jd.name))
            })?),
        };
        let parent_bone = parent.and_then(|p| bone_dirs[p]);
        let offset = match jd.offset {
            Some(o) => {
                let o = DVec3::from(o);
                if !o.is_finite() {
                    return Err(Error::field(at("offset"), "must be finite"));
                }
                o
            }
            None => parent_bone.map_or(DVec3::ZERO, |(d, len, _)| d * len),
        };
        let rotation = match jd.rotation_deg {
            Some(r) if r.iter().all(|x| x.is_finite()) => {
                DQuat::from_euler(EulerRot::XYZ, r[0].to_radians(), r[1].to_radians(), r[2].to_radians())
            }
            Some(_) => return Err(Error::field(at("rotation_deg"), "must be finite")),
            None => DQuat::IDENTITY,
        };
        let bone = match &jd.bone {
            None => None,
            Some(b) => {
                if !(b.length.is_finite() && b.length > 0.0) {
                    return Err(Error::field(at("bone.length"), format!("must be > 0, got {}", b.length)));
                }
                if !(b.radius.is_finite() && b.radius > 0.0) {
                    return Err(Error::field(at("bone.radius"), format!("must be > 0, got {}", b.radius)));
                }
                let dir = match b.direction {
                    Some(d) => unit(d, &at("bone.direction"))?,
                    // Straight on from the parent bone, expressed in this joint's frame.
                    None => parent_bone.map_or(DVec3::Y, |(d, _, _)| rotation.inverse() * d),
                };
                Some((dir, b.length, b.radius))
            }
        };
        let needs_axis = matches!(jd.kind, JointType::Pin | JointType::Prismatic);
        if needs_axis && jd.axis.is_none() {
            return Err(Error::field(
                at("axis"),
                format!("a {} joint needs an axis", if jd.kind == JointType::Pin { "pin" } else { "prismatic" }),
            ));
        }
        let kind = match jd.kind {
            JointType::Pin => JointKind::Pin {
                axis: unit(jd.axis.unwrap_or_default(), &at("axis"))?,
                limits: jd
                    .limits_deg
                    .map(|r| range(r, &at("limits_deg")))
                    .transpose()?
                    .map(|(a, b)| (a.to_radians(), b.to_radians())),
            },
            JointType::Prismatic => JointKind::Prismatic {
                axis: unit(jd.axis.unwrap_or_default(), &at("axis"))?,
                limits: jd.limits.map(|r| range(r, &at("limits"))).transpose()?,
            },
            JointType::Ball => {
                let twist_axis = match jd.twist_axis {
                    Some(a) => unit(a, &at("twist_axis"))?,
                    None => bone.map_or(DVec3::Y, |(d, _, _)| d),
                };
                let swing_limit = match jd.swing_limit_deg {
                    Some(s) if s.is_finite() && s >= 0.0 => Some(s.to_radians()),
                    Some(s) => return Err(Error::field(at("swing_limit_deg"), format!("must be >= 0, got {s}"))),
                    None => None,
                };
                let twist_limits = jd
                    .twist_limits_deg
                    .map(|r| range(r, &at("twist_limits_deg")))
                    .transpose()?
                    .map(|(a, b)| (a.to_radians(), b.to_radians()));
                JointKind::Ball { twist_axis, swing_limit, twist_limits }
            }
            JointType::Free => JointKind::Free,
            JointType::Fixed => JointKind::Fixed,
        };
        let misplaced = |f: &str, ok: bool| {
            if ok { Ok(()) } else { Err(Error::field(at(f), format!("does not apply to a {} joint", kind.name()))) }
        };
        misplaced("axis", jd.axis.is_none() || needs_axis)?;
        misplaced("limits_deg", jd.limits_deg.is_none() || jd.kind == JointType::Pin)?;
        misplaced("limits", jd.limits.is_none() || jd.kind == JointType::Prismatic)?;
        let ball = jd.kind == JointType::Ball;
        misplaced("twist_axis", jd.twist_axis.is_none() || ball)?;
        misplaced("swing_limit_deg", jd.swing_limit_deg.is_none() || ball)?;
        misplaced("twist_limits_deg", jd.twist_limits_deg.is_none() || ball)?;

        if joints.iter().any(|j| j.name == jd.name) {
            return Err(Error::field(at("name"), format!("joint name '{}' is used twice", jd.name)));
        }
        joints.push(Joint {
            name: jd.name.clone(),
            parent,
            rest: Transform { translation: offset, rotation, scale: DVec3::ONE },
            kind,
        });
        bone_dirs.push(bone);
    }
    let skeleton = Skeleton::new(joints).map_err(|e| e.under("joints"))?;

    let m = &desc.mesh;
    if !(0.0..=0.5).contains(&m.blend) {
        return Err(Error::field("mesh.blend", format!("must be between 0 and 0.5, got {}", m.blend)));
    }
    if m.segments < 3
        || m.segments > 1024
        || m.cap_rings < 1
        || m.cap_rings > 256
        || m.body_rings < 1
        || m.body_rings > 1024
    {
        return Err(Error::field("mesh", "segments must be 3..=1024, cap_rings 1..=256, body_rings 1..=1024"));
    }
    let bones: Vec<Bone> = bone_dirs
        .iter()
        .enumerate()
        .filter_map(|(i, b)| b.map(|(dir, len, radius)| (i, dir * len, radius)))
        .map(|(i, end, radius)| {
            // The child that sits at this bone's end blends with it.
            let end_joint = skeleton
                .children(i)
                .find(|&c| (skeleton.joint(c).rest.translation - end).length() <= 1e-6 * end.length().max(1.0));
            Bone { joint: i, end, radius, end_joint }
        })
        .collect();
    let options =
        CapsuleOptions { segments: m.segments, cap_rings: m.cap_rings, body_rings: m.body_rings, blend: m.blend };
    let mut meshes = Vec::new();
    if !bones.is_empty() {
        let mut mesh = capsule_mesh(&desc.name, &skeleton, &bones, &options);
        mesh.base_color = m.color;
        meshes.push(mesh);
    }
    Ok(Rig {
        name: desc.name.clone(),
        source: RigSource::Json,
        skeleton,
        meshes,
        animations: Vec::new(),
        cameras: Vec::new(),
        materials: Default::default(),
        warnings: Vec::new(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(json: &str) -> Result<Rig> {
        let de = &mut serde_json::Deserializer::from_str(json);
        let desc: RigDesc = serde_path_to_error::deserialize(de).map_err(|e| Error::json(None, e))?;
        build_rig(&desc)
    }

    const LEG: &str = r#"{"version": 1, "name": "leg", "joints": [
        {"name": "pelvis", "type": "free", "offset": [0, 1, 0]},
        {"name": "hip", "parent": "pelvis", "type": "pin", "axis": [0, 0, 1], "limits_deg": [-60, 60],
         "bone": {"direction": [0, -1, 0], "length": 0.5, "radius": 0.05}},
        {"name": "knee", "parent": "hip", "type": "pin", "axis": [0, 0, 1], "bone": {"length": 0.4, "radius": 0.04}}]}"#;

    #[test]
    fn offsets_default_to_the_parent_bone_end() {
        let rig = parse(LEG).unwrap();
        assert_eq!(rig.skeleton.len(), 3);
        assert!((rig.skeleton.joint(2).rest.translation - DVec3::new(0.0, -0.5, 0.0)).length() < 1e-12);
        assert_eq!(rig.meshes.len(), 1);
        rig.meshes[0].validate().unwrap();
        match rig.skeleton.joint(1).kind {
            JointKind::Pin { limits: Some((lo, hi)), .. } => {
                assert!((hi - 60f64.to_radians()).abs() < 1e-12 && lo < 0.0)
            }
            k => panic!("unexpected {k:?}"),
        }
    }

    #[test]
    fn errors_name_the_field() {
        let bad = LEG.replace("\"parent\": \"hip\"", "\"parent\": \"thigh\"");
        assert!(parse(&bad).unwrap_err().to_string().starts_with("joints[2].parent: no joint named 'thigh'"));
        let bad = LEG.replace("\"length\": 0.4", "\"length\": -1");
        assert_eq!(parse(&bad).unwrap_err().to_string(), "joints[2].bone.length: must be > 0, got -1");
        let bad = LEG.replace("\"type\": \"free\"", "\"type\": \"hinge\"");
        assert!(parse(&bad).unwrap_err().to_string().starts_with("joints[0].type: unknown variant `hinge`"));
        let bad = LEG.replace("\"offset\"", "\"ofset\"");
        assert!(parse(&bad).unwrap_err().to_string().contains("unknown field `ofset`"));
        let bad = LEG.replace("\"axis\": [0, 0, 1], \"bone\"", "\"bone\"");
        assert_eq!(parse(&bad).unwrap_err().to_string(), "joints[2].axis: a pin joint needs an axis");
    }
}
