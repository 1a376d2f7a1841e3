//! JSON keyframe clips: curves of joint values over time, the way the lecture's walk cycle
//! animates hip, knee and ankle angles. Format (angles in degrees, times in seconds):
//!
//! ```json
//! { "loop": true,
//!   "channels": [
//!     { "joint": "knee", "interpolation": "smooth",
//!       "keys": [ { "time": 0, "value": -5 }, { "time": 0.5, "value": -60 }, { "time": 1, "value": -5 } ] } ] }
//! ```
//! A channel's `property` defaults from the joint type: `angle` (pin, degrees), `offset`
//! (prismatic), `rotation` (ball: `[x, y, z]` intrinsic XYZ Euler degrees or a quaternion
//! `[x, y, z, w]`); free joints name `rotation` or `translation` explicitly.
//! Interpolation: `step`, `linear` (default) or `smooth` (cubic Hermite through the keys with
//! Catmull-Rom tangents). With `loop`, time wraps around the keyed span.

use glam::{DQuat, DVec3, DVec4, EulerRot};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::joint::{JointKind, JointValue};
use crate::pose::Pose;
use crate::skeleton::Skeleton;
use crate::track::keys::{KeyDesc, KeyInterpolation, KeyValue, key_times};
use crate::track::{Interpolation, Track, catmull_rom_tangents};

/// A JSON keyframe clip as the file gives it: channels of keyed joint values over time, angles
/// in degrees, times in seconds.
#[derive(Debug, Clone, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct KeyframeClipDesc {
    /// Wrap time around the keyed span (a cycle).
    #[serde(default, rename = "loop")]
    pub looped: bool,
    /// The animated joint properties, one channel each; at least one, and no joint property keyed
    /// twice.
    pub channels: Vec<ChannelDesc>,
}

/// Which value of a joint a channel drives.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, schemars::JsonSchema, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum Property {
    /// A pin joint's angle about its axis, in degrees.
    Angle,
    /// A prismatic joint's offset along its axis, in the rig's length unit.
    Offset,
    /// A ball or free joint's rotation: `[x, y, z]` intrinsic XYZ Euler degrees or a quaternion
    /// `[x, y, z, w]`.
    Rotation,
    /// A free joint's translation `[x, y, z]`, in the rig's length unit.
    Translation,
}

/// One keyed curve: a joint's property over time.
#[derive(Debug, Clone, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ChannelDesc {
    /// Name of the joint it drives; must be a joint of the rig.
    pub joint: String,
    /// The property driven; absent: `angle` for pin joints, `offset` for prismatic, `rotation` for
    /// ball joints (free joints must name one).
    #[serde(default)]
    pub property: Option<Property>,
    /// How values between keys are computed (default `linear`).
    #[serde(default)]
    pub interpolation: KeyInterpolation,
    /// The keys, at least one, times strictly increasing.
    pub keys: Vec<KeyDesc>,
}

#[derive(Debug, Clone)]
enum Channel {
    Angle(usize, Track<f64>),
    Offset(usize, Track<f64>),
    Rotation(usize, Track<DQuat>),
    Translation(usize, Track<DVec3>),
}

/// A keyframe clip bound to a skeleton.
#[derive(Debug, Clone)]
pub struct KeyframeClip {
    channels: Vec<Channel>,
    looped: bool,
    range: (f64, f64),
}

/// Per-component Catmull-Rom tangents for vector values.
fn tangents_n<const N: usize>(times: &[f64], values: &[[f64; N]]) -> Vec<([f64; N], [f64; N])> {
    let mut out = vec![([0.0; N], [0.0; N]); times.len()];
    for c in 0..N {
        let comp: Vec<f64> = values.iter().map(|v| v[c]).collect();
        for (o, (a, b)) in out.iter_mut().zip(catmull_rom_tangents(times, &comp)) {
            o.0[c] = a;
            o.1[c] = b;
        }
    }
    out
}

impl KeyframeClip {
    /// Resolves joints and checks every key against the joint it drives.
    pub fn bind(desc: &KeyframeClipDesc, skeleton: &Skeleton) -> Result<KeyframeClip> {
        if desc.channels.is_empty() {
            return Err(Error::field("channels", "must list at least one channel"));
        }
        let mut channels = Vec::with_capacity(desc.channels.len());
        let mut range = (f64::INFINITY, f64::NEG_INFINITY);
        let mut seen: Vec<(usize, Property)> = Vec::new();
        for (ci, cd) in desc.channels.iter().enumerate() {
            let at = |f: &str| format!("channels[{ci}].{f}");
            let joint = skeleton
                .find(&cd.joint)
                .ok_or_else(|| Error::not_found(at("joint"), format!("the rig has no joint named '{}'", cd.joint)))?;
            let kind = skeleton.joint(joint).kind;
            let property = match (cd.property, kind) {
                (Some(p), _) => p,
                (None, JointKind::Pin { .. }) => Property::Angle,
                (None, JointKind::Prismatic { .. }) => Property::Offset,
                (None, JointKind::Ball { .. }) => Property::Rotation,
                (None, k) => {
                    return Err(Error::field(
                        at("property"),
                        format!(
                            "joint '{}' is a {} joint: say which property the channel drives (rotation or translation)",
                            cd.joint,
                            k.name()
                        ),
                    ));
                }
            };
            let fits = matches!(
                (property, kind),
                (Property::Angle, JointKind::Pin { .. })
                    | (Property::Offset, JointKind::Prismatic { .. })
                    | (Property::Rotation, JointKind::Ball { .. } | JointKind::Free)
                    | (Property::Translation, JointKind::Free)
            );
            if !fits {
                return Err(Error::field(
                    at("property"),
                    format!("a {} joint ('{}') has no {:?} to animate", kind.name(), cd.joint, property).to_lowercase(),
                ));
            }
            if seen.contains(&(joint, property)) {
                return Err(Error::field(
                    at("joint"),
                    format!("joint '{}' already has a {property:?} channel", cd.joint).to_lowercase(),
                ));
            }
            let times = key_times(&cd.keys, &at("keys"))?;
            let value_at = |ki: usize| format!("channels[{ci}].keys[{ki}].value");
            let interpolation = match cd.interpolation {
                KeyInterpolation::Step => Interpolation::Step,
                KeyInterpolation::Linear => Interpolation::Linear,
                KeyInterpolation::Smooth => Interpolation::CubicSpline,
            };
            let smooth = interpolation == Interpolation::CubicSpline;
            let channel = match property {
                Property::Angle | Property::Offset => {
                    let mut values = Vec::with_capacity(times.len());
                    for (ki, k) in cd.keys.iter().enumerate() {
                        match &k.value {
                            KeyValue::Number(x) if x.is_finite() => {
                                values.push(if property == Property::Angle { x.to_radians() } else { *x })
                            }
                            _ => {
                                return Err(Error::field(
                                    value_at(ki),
                                    format!(
                                        "must be a finite number ({})",
                                        if property == Property::Angle { "degrees" } else { "rig units" }
                                    ),
                                ));
                            }
                        }
                    }
                    let tangents = if smooth { catmull_rom_tangents(&times, &values) } else { Vec::new() };
                    let track =
                        Track::new(times.clone(), values, tangents, interpolation).map_err(|e| e.under(at("keys")))?;
                    if property == Property::Angle {
                        Channel::Angle(joint, track)
                    } else {
                        Channel::Offset(joint, track)
                    }
                }
                Property::Translation => {
                    let mut values = Vec::with_capacity(times.len());
                    for (ki, k) in cd.keys.iter().enumerate() {
                        match &k.value {
                            KeyValue::Array(a) if a.len() == 3 && a.iter().all(|x| x.is_finite()) => {
                                values.push([a[0], a[1], a[2]])
                            }
                            _ => return Err(Error::field(value_at(ki), "must be [x, y, z] (finite numbers)")),
                        }
                    }
                    let tangents = if smooth {
                        tangents_n(&times, &values).into_iter().map(|(a, b)| (DVec3::from(a), DVec3::from(b))).collect()
                    } else {
                        Vec::new()
                    };
                    Channel::Translation(
                        joint,
                        Track::new(
                            times.clone(),
                            values.into_iter().map(DVec3::from).collect(),
                            tangents,
                            interpolation,
                        )
                        .map_err(|e| e.under(at("keys")))?,
                    )
                }
                Property::Rotation => {
                    let mut values: Vec<DQuat> = Vec::with_capacity(times.len());
                    for (ki, k) in cd.keys.iter().enumerate() {
                        let q = match &k.value {
                            KeyValue::Array(a) if a.len() == 3 && a.iter().all(|x| x.is_finite()) => DQuat::from_euler(
                                EulerRot::XYZ,
                                a[0].to_radians(),
                                a[1].to_radians(),
                                a[2].to_radians(),
                            ),
                            KeyValue::Array(a)
                                if a.len() == 4
                                    && a.iter().all(|x| x.is_finite())
                                    && DVec4::from_slice(a).length() > 1e-9 =>
                            {
                                DQuat::from_vec4(DVec4::from_slice(a)).normalize()
                            }
                            _ => {
                                return Err(Error::field(
                                    value_at(ki),
                                    "must be Euler angles [x, y, z] in degrees or a non-zero quaternion [x, y, z, w]",
                                ));
                            }
                        };
                        // Keep neighbouring keys in one hemisphere so smooth curves do not spin.
                        let q = match values.last() {
                            Some(prev) if prev.dot(q) < 0.0 => -q,
                            _ => q,
                        };
                        values.push(q);
                    }
                    let tangents = if smooth {
                        let arr: Vec<[f64; 4]> = values.iter().map(|q| q.to_array()).collect();
                        tangents_n(&times, &arr)
                            .into_iter()
                            .map(|(a, b)| (DQuat::from_array(a), DQuat::from_array(b)))
                            .collect()
                    } else {
                        Vec::new()
                    };
                    Channel::Rotation(
                        joint,
                        Track::new(times.clone(), values, tangents, interpolation).map_err(|e| e.under(at("keys")))?,
                    )
                }
            };
            seen.push((joint, property));
            range.0 = range.0.min(times[0]);
            range.1 = range.1.max(times[times.len() - 1]);
            channels.push(channel);
        }
        Ok(KeyframeClip { channels, looped: desc.looped, range })
    }

    /// The first and last key time over all channels, in seconds.
    pub fn time_range(&self) -> (f64, f64) {
        self.range
    }

    /// Whether time wraps around the keyed span (the file's `loop`).
    pub fn is_looped(&self) -> bool {
        self.looped
    }

    /// Writes the sampled joint values into `pose` (already at rest).
    pub fn sample(&self, skeleton: &Skeleton, time: f64, pose: &mut Pose) {
        let (start, end) = self.range;
        let t = if self.looped && end > start { start + (time - start).rem_euclid(end - start) } else { time };
        for c in &self.channels {
            let (joint, value) = match c {
                Channel::Angle(j, tr) => (*j, JointValue::Angle(tr.sample(t))),
                Channel::Offset(j, tr) => (*j, JointValue::Offset(tr.sample(t))),
                Channel::Rotation(j, tr) => (*j, JointValue::Rotation(tr.sample(t))),
                Channel::Translation(j, tr) => (*j, JointValue::Translation(tr.sample(t))),
            };
            pose.joint_values.push((joint, value));
        }
        // Apply per joint, in channel order; bind() guaranteed each value fits its joint.
        let mut values = Vec::with_capacity(2);
        for (i, &(joint, _)) in pose.joint_values.iter().enumerate() {
            if pose.joint_values[..i].iter().any(|(j, _)| *j == joint) {
                continue; // already applied with its first channel
            }
            values.clear();
            values.extend(pose.joint_values[i..].iter().filter(|(j, _)| *j == joint).map(|(_, v)| *v));
            let j = skeleton.joint(joint);
            if let Ok(local) = j.kind.local_transform(&j.rest, &values) {
                pose.local[joint] = local;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::Joint;
    use crate::transform::Transform;

    fn skeleton() -> Skeleton {
        Skeleton::new(vec![
            Joint { name: "root".into(), parent: None, rest: Transform::IDENTITY, kind: JointKind::Free },
            Joint {
                name: "knee".into(),
                parent: Some(0),
                rest: Transform::from_translation(DVec3::Y),
                kind: JointKind::Pin { axis: DVec3::Z, limits: None },
            },
        ])
        .unwrap()
    }

    fn parse(json: &str) -> Result<KeyframeClip> {
        let de = &mut serde_json::Deserializer::from_str(json);
        let desc: KeyframeClipDesc = serde_path_to_error::deserialize(de).map_err(|e| Error::json(None, e))?;
        KeyframeClip::bind(&desc, &skeleton())
    }

    #[test]
    fn pin_angles_in_degrees_loop() {
        let clip = parse(r#"{"loop": true, "channels": [{"joint": "knee", "keys": [{"time": 0, "value": 0}, {"time": 1, "value": 90}]}]}"#).unwrap();
        let s = skeleton();
        let mut pose = Pose::rest(&s);
        pose.reset(&s);
        clip.sample(&s, 1.5, &mut pose);
        let (axis, angle) = pose.local[1].rotation.to_axis_angle();
        assert!((angle - 45f64.to_radians()).abs() < 1e-12 && (axis - DVec3::Z).length() < 1e-12);
        assert_eq!(pose.joint_values, vec![(1, JointValue::Angle(45f64.to_radians()))]);
    }

    #[test]
    fn free_joint_translation_and_rotation() {
        let clip = parse(r#"{"channels": [
            {"joint": "root", "property": "translation", "interpolation": "smooth", "keys": [{"time": 0, "value": [0,0,0]}, {"time": 2, "value": [2,0,0]}]},
            {"joint": "root", "property": "rotation", "keys": [{"time": 0, "value": [0,0,0]}, {"time": 2, "value": [0,90,0]}]}]}"#).unwrap();
        let s = skeleton();
        let mut pose = Pose::rest(&s);
        clip.sample(&s, 1.0, &mut pose);
        assert!((pose.local[0].translation - DVec3::X).length() < 1e-12);
        assert!((pose.local[0].rotation.angle_between(DQuat::from_rotation_y(45f64.to_radians()))) < 1e-9);
    }

    #[test]
    fn errors_name_the_key() {
        let e =
            parse(r#"{"channels": [{"joint": "knee", "keys": [{"time": 0, "value": 0}, {"time": -1, "value": 1}]}]}"#)
                .unwrap_err();
        assert_eq!(e.to_string(), "channels[0].keys[1].time: must be >= 0, got -1");
        let e = parse(r#"{"channels": [{"joint": "ankle", "keys": [{"time": 0, "value": 0}]}]}"#).unwrap_err();
        assert_eq!(e.to_string(), "channels[0].joint: the rig has no joint named 'ankle'");
        let e = parse(r#"{"channels": [{"joint": "knee", "keys": [{"time": 0, "value": [1, 2]}]}]}"#).unwrap_err();
        assert!(e.to_string().starts_with("channels[0].keys[0].value: must be a finite number"));
        let e = parse(r#"{"channels": [{"joint": "root", "keys": [{"time": 0, "value": 0}]}]}"#).unwrap_err();
        assert!(e.to_string().starts_with("channels[0].property:"));
        let e = parse(
            r#"{"channels": [{"joint": "knee", "property": "translation", "keys": [{"time": 0, "value": [0,0,0]}]}]}"#,
        )
        .unwrap_err();
        assert!(e.to_string().contains("pin joint"), "{e}");
    }
}
