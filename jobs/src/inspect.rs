//! `kinetrace inspect FILE`: what a rig or clip file holds, without a job. For every format
//! a job reads (glTF/GLB, FBX, BVH, JSON rig, JSON keyframe clip): its animations (durations, key
//! counts, interpolations), the joint tree (types, limits), skins (joints, vertices, most
//! influences per vertex), meshes with their morph targets, materials and cameras, and for
//! BVH the frame count, frame time and channel layout.
//!
//! [`Inspection`] is the JSON form (`inspect --json`); its shape is stable (version
//! [`INSPECT_FORMAT`], pinned by a test) and documented in the README.

use std::path::Path;

use anim::clip::{Clip, KeyframeClipDesc};
use anim::mocap::bvh::{BvhOptions, load_bvh};
use anim::track::Interpolation;
use anim::{JointKind, Rig, RigSource};
use serde::Serialize;

use crate::error::JobError;

/// Version of the JSON form.
pub const INSPECT_FORMAT: u32 = 1;

/// What a file holds.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Inspection {
    /// [`INSPECT_FORMAT`].
    pub format_version: u32,
    /// The file, as given.
    pub file: String,
    /// `gltf`, `fbx`, `usd`, `bvh`, `json_rig` or `keyframe_clip`.
    pub kind: &'static str,
    /// The rig (absent for a keyframe clip, which has no skeleton of its own).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rig: Option<RigInfo>,
    /// The file's animations (a glTF's animations, an FBX's stacks, a BVH's motion, a keyframe clip).
    pub animations: Vec<AnimationInfo>,
    /// A BVH file's motion layout.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bvh: Option<BvhInfo>,
    /// A USD file's stage: encoding, axes, units, time codes and the conversion applied.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub usd: Option<anim::import::usd::StageInfo>,
    /// What the importer noticed (ignored features, repaired weights).
    pub warnings: Vec<String>,
}

/// A rig's parts.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct RigInfo {
    /// The rig's name.
    pub name: String,
    /// The joint tree, parents before children.
    pub joints: Vec<JointInfo>,
    /// Skinned meshes: the joints each is bound to.
    pub skins: Vec<SkinInfo>,
    /// Every mesh primitive.
    pub meshes: Vec<MeshInfo>,
    /// Materials (glTF only).
    pub materials: Vec<MaterialInfo>,
    /// Cameras on the rig's nodes (glTF only).
    pub cameras: Vec<CameraInfo>,
}

/// One joint.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct JointInfo {
    /// Its name (unique in the rig).
    pub name: String,
    /// Its parent's name; `None` for a root.
    pub parent: Option<String>,
    /// Depth in the tree (roots 0).
    pub depth: usize,
    /// `fixed`, `pin`, `ball`, `prismatic` or `free`.
    #[serde(rename = "type")]
    pub kind: &'static str,
    /// Rotation or slide axis (pin, prismatic) or twist axis (ball), in the joint's rest frame.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub axis: Option<[f64; 3]>,
    /// Limits: pin `min_deg`/`max_deg`, ball `swing_deg`/`twist_min_deg`/`twist_max_deg`,
    /// prismatic `min`/`max` (rig units); absent when unlimited.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub limits: Option<serde_json::Map<String, serde_json::Value>>,
}

/// One skinned mesh primitive.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct SkinInfo {
    /// The mesh (node) name and primitive index.
    pub mesh: String,
    /// Primitive index within the mesh.
    pub primitive: usize,
    /// Joints the skin is bound to.
    pub joints: usize,
    /// Vertices.
    pub vertices: usize,
    /// The most joints influencing one vertex.
    pub max_influences: usize,
}

/// One mesh primitive.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct MeshInfo {
    /// The node (glTF) or body (JSON rig, BVH) it belongs to.
    pub name: String,
    /// Primitive index.
    pub primitive: usize,
    /// Vertices.
    pub vertices: usize,
    /// Triangles.
    pub triangles: usize,
    /// Morph targets.
    pub morph_targets: usize,
    /// Its material's index into `materials`.
    pub material: Option<usize>,
    /// The skinning method the file asks for (`"dqs"`: an FBX or USD mesh's dual
    /// quaternions); absent when it asks for none (the job's `skinning` then applies).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub skinning: Option<&'static str>,
}

/// One material.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct MaterialInfo {
    /// Its name, if it has one.
    pub name: Option<String>,
    /// Linear RGBA base colour factor.
    pub base_color_factor: [f32; 4],
    /// Metallic factor.
    pub metallic: f32,
    /// Roughness factor.
    pub roughness: f32,
    /// The textures it uses, by slot (`base_color`, `normal`, ...).
    pub textures: Vec<String>,
}

/// One camera.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct CameraInfo {
    /// The camera's name, if it has one.
    pub name: Option<String>,
    /// The node it sits on.
    pub node: String,
    /// `perspective`, `orthographic` or `missing`.
    pub projection: &'static str,
    /// Vertical field of view in degrees (perspective cameras).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub yfov_deg: Option<f64>,
}

/// One animation.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct AnimationInfo {
    /// Its name (what a job's `clip.animation` selects).
    pub name: String,
    /// First key, seconds.
    pub start_s: f64,
    /// Last key, seconds.
    pub end_s: f64,
    /// `end_s - start_s`.
    pub duration_s: f64,
    /// Keys over all channels.
    pub keys: usize,
    /// The interpolations its channels use, sorted (`linear`, `step`, `cubicspline`, `smooth`).
    pub interpolations: Vec<&'static str>,
    /// Every channel.
    pub channels: Vec<ChannelInfo>,
}

/// One animated property.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct ChannelInfo {
    /// The joint it drives (for morph weights: the meshes' names, joined by `,`).
    pub target: String,
    /// `translation`, `rotation`, `scale`, `weights`, `angle`, `offset` or `all` (a BVH
    /// frame sets every channel of every joint).
    pub property: String,
    /// Keys.
    pub keys: usize,
    /// How values between keys are computed.
    pub interpolation: &'static str,
}

/// A BVH file's motion.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct BvhInfo {
    /// Motion frames.
    pub frames: usize,
    /// Seconds per frame, as the file gives it.
    pub frame_time_s: f64,
    /// `1 / frame_time_s`.
    pub fps: f64,
    /// Channels per joint, in file order (`Xposition`, `Zrotation`, ...); End Sites have none.
    pub channels: Vec<BvhJointChannels>,
}

/// One joint's BVH channels.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct BvhJointChannels {
    /// The joint.
    pub joint: String,
    /// Its channels in file order.
    pub channels: Vec<&'static str>,
}

fn interpolation_name(i: Interpolation) -> &'static str {
    match i {
        Interpolation::Step => "step",
        Interpolation::Linear => "linear",
        Interpolation::CubicSpline => "cubicspline",
    }
}

fn deg(r: f64) -> serde_json::Value {
    serde_json::json!(r.to_degrees())
}

fn joint_info(rig: &Rig) -> Vec<JointInfo> {
    let joints = rig.skeleton.joints();
    let mut depth = vec![0usize; joints.len()];
    joints
        .iter()
        .enumerate()
        .map(|(i, j)| {
            if let Some(p) = j.parent {
                depth[i] = depth[p] + 1;
            }
            let mut limits = serde_json::Map::new();
            let axis = match j.kind {
                JointKind::Pin { axis, limits: l } => {
                    if let Some((a, b)) = l {
                        limits.insert("min_deg".into(), deg(a));
                        limits.insert("max_deg".into(), deg(b));
                    }
                    Some(axis.to_array())
                }
                JointKind::Ball { twist_axis, swing_limit, twist_limits } => {
                    if let Some(s) = swing_limit {
                        limits.insert("swing_deg".into(), deg(s));
                    }
                    if let Some((a, b)) = twist_limits {
                        limits.insert("twist_min_deg".into(), deg(a));
                        limits.insert("twist_max_deg".into(), deg(b));
                    }
                    Some(twist_axis.to_array())
                }
                JointKind::Prismatic { axis, limits: l } => {
                    if let Some((a, b)) = l {
                        limits.insert("min".into(), serde_json::json!(a));
                        limits.insert("max".into(), serde_json::json!(b));
                    }
                    Some(axis.to_array())
                }
                JointKind::Fixed | JointKind::Free => None,
            };
            JointInfo {
                name: j.name.clone(),
                parent: j.parent.map(|p| joints[p].name.clone()),
                depth: depth[i],
                kind: j.kind.name(),
                axis,
                limits: (!limits.is_empty()).then_some(limits),
            }
        })
        .collect()
}

fn rig_info(rig: &Rig) -> RigInfo {
    let skins = rig
        .meshes
        .iter()
        .filter(|m| !m.joints.is_empty())
        .map(|m| {
            let inf = &m.influences;
            let max_influences = (0..inf.vertex_count()).map(|v| inf.of(v).count()).max().unwrap_or(0);
            SkinInfo {
                mesh: m.name.clone(),
                primitive: m.primitive,
                joints: m.joints.len(),
                vertices: m.positions.len(),
                max_influences,
            }
        })
        .collect();
    let meshes = rig
        .meshes
        .iter()
        .map(|m| MeshInfo {
            name: m.name.clone(),
            primitive: m.primitive,
            vertices: m.positions.len(),
            triangles: m.indices.len(),
            morph_targets: m.morph_targets.len(),
            material: m.material,
            skinning: m.skinning.map(|s| s.name()),
        })
        .collect();
    let materials = rig
        .materials
        .materials
        .iter()
        .map(|m| MaterialInfo {
            name: m.name.clone(),
            base_color_factor: m.base_color_factor,
            metallic: m.metallic_factor,
            roughness: m.roughness_factor,
            textures: m.texture_refs().map(|(slot, _)| slot.to_string()).collect(),
        })
        .collect();
    let cameras = rig
        .cameras
        .iter()
        .map(|c| {
            let (projection, yfov_deg) = match c.projection {
                anim::camera::Projection::Perspective { yfov, .. } => ("perspective", Some(yfov.to_degrees())),
                anim::camera::Projection::Orthographic => ("orthographic", None),
                anim::camera::Projection::Missing => ("missing", None),
            };
            CameraInfo { name: c.name.clone(), node: c.node.clone(), projection, yfov_deg }
        })
        .collect();
    RigInfo { name: rig.name.clone(), joints: joint_info(rig), skins, meshes, materials, cameras }
}

fn animation_info(name: &str, clip: &Clip, rig: &Rig) -> AnimationInfo {
    let (start_s, end_s) = clip.time_range();
    let joint_name = |j: usize| rig.skeleton.joint(j).name.clone();
    let channels: Vec<ChannelInfo> = match clip {
        Clip::Gltf(g) => g
            .channel_summaries()
            .into_iter()
            .map(|c| ChannelInfo {
                target: match c.joint {
                    Some(j) => joint_name(j),
                    None => c.meshes.iter().map(|&m| rig.meshes[m].name.clone()).collect::<Vec<_>>().join(","),
                },
                property: c.property.to_string(),
                keys: c.keys,
                interpolation: interpolation_name(c.interpolation),
            })
            .collect(),
        Clip::Mocap(m) => vec![ChannelInfo {
            target: "every joint".into(),
            property: "all".into(),
            keys: m.frame_count(),
            interpolation: "linear",
        }],
        // Rigs carry glTF or mocap clips only; the others come from jobs.
        _ => Vec::new(),
    };
    finish_animation(name.to_string(), start_s, end_s, channels)
}

fn finish_animation(name: String, start_s: f64, end_s: f64, channels: Vec<ChannelInfo>) -> AnimationInfo {
    let mut interpolations: Vec<&'static str> = channels.iter().map(|c| c.interpolation).collect();
    interpolations.sort_unstable();
    interpolations.dedup();
    AnimationInfo {
        name,
        start_s,
        end_s,
        duration_s: end_s - start_s,
        keys: channels.iter().map(|c| c.keys).sum(),
        interpolations,
        channels,
    }
}

fn keyframe_clip_info(name: String, desc: &KeyframeClipDesc) -> AnimationInfo {
    let times = desc.channels.iter().flat_map(|c| c.keys.iter().map(|k| k.time));
    let (start_s, end_s) = times.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), t| (a.min(t), b.max(t)));
    let (start_s, end_s) = if start_s <= end_s { (start_s, end_s) } else { (0.0, 0.0) };
    let channels = desc
        .channels
        .iter()
        .map(|c| ChannelInfo {
            target: c.joint.clone(),
            property: c
                .property
                .map(|p| serde_json::to_value(p).ok().and_then(|v| v.as_str().map(String::from)).unwrap_or_default())
                .unwrap_or_else(|| "default".into()),
            keys: c.keys.len(),
            interpolation: match c.interpolation {
                anim::track::keys::KeyInterpolation::Step => "step",
                anim::track::keys::KeyInterpolation::Linear => "linear",
                anim::track::keys::KeyInterpolation::Smooth => "smooth",
            },
        })
        .collect();
    finish_animation(name, start_s, end_s, channels)
}

/// Whether a `.json` file is a keyframe clip (a top-level `channels`) rather than a rig.
fn is_keyframe_clip(path: &Path) -> Result<bool, JobError> {
    let text = std::fs::read_to_string(path).map_err(|e| JobError::unreadable(path, "the file", e))?;
    let de = &mut serde_json::Deserializer::from_str(&text);
    let v: serde_json::Value = serde_path_to_error::deserialize(de).map_err(|e| anim::Error::json(Some(path), e))?;
    Ok(v.get("channels").is_some() && v.get("joints").is_none())
}

/// Inspects `path`: a `.gltf`/`.glb`, `.fbx`, `.bvh`, JSON rig, JSON keyframe clip or USD file.
pub fn inspect(path: &Path) -> Result<Inspection, JobError> {
    let file = path.display().to_string();
    let source = anim::import::rig_format(path)?;
    if source == RigSource::Json && is_keyframe_clip(path)? {
        let desc = crate::load::read_keyframe_file(path)?;
        let name = path.file_stem().map_or("clip".into(), |s| s.to_string_lossy().into_owned());
        return Ok(Inspection {
            format_version: INSPECT_FORMAT,
            file,
            kind: "keyframe_clip",
            rig: None,
            animations: vec![keyframe_clip_info(name, &desc)],
            bvh: None,
            usd: None,
            warnings: Vec::new(),
        });
    }
    let rig = anim::load_rig(path)?;
    let bvh = if source == RigSource::Bvh {
        let b = load_bvh(path, &BvhOptions::default())?;
        let channels = rig
            .skeleton
            .joints()
            .iter()
            .zip(&b.channels)
            .map(|(j, c)| BvhJointChannels { joint: j.name.clone(), channels: c.iter().map(|c| c.name()).collect() })
            .collect();
        Some(BvhInfo { frames: b.clip.frame_count(), frame_time_s: b.frame_time, fps: 1.0 / b.frame_time, channels })
    } else {
        None
    };
    let usd = if rig.source == RigSource::Usd { Some(anim::import::usd::stage_info(path)?) } else { None };
    Ok(Inspection {
        format_version: INSPECT_FORMAT,
        file,
        kind: match source {
            RigSource::Gltf => "gltf",
            RigSource::Bvh => "bvh",
            RigSource::Json => "json_rig",
            RigSource::Fbx => "fbx",
            RigSource::Usd => "usd",
        },
        rig: Some(rig_info(&rig)),
        animations: rig.animations.iter().map(|a| animation_info(&a.name, &a.clip, &rig)).collect(),
        bvh,
        usd,
        warnings: rig.warnings.clone(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn example(name: &str) -> std::path::PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/leg_walk").join(name)
    }

    #[test]
    fn a_json_rig_lists_joints_with_types_and_limits() {
        let i = inspect(&example("leg.rig.json")).unwrap();
        assert_eq!(i.kind, "json_rig");
        let rig = i.rig.unwrap();
        let knee = rig.joints.iter().find(|j| j.name == "knee").unwrap();
        assert_eq!((knee.kind, knee.parent.as_deref(), knee.depth), ("pin", Some("hip"), 2));
        let limits = knee.limits.as_ref().unwrap();
        assert!((limits["min_deg"].as_f64().unwrap() + 140.0).abs() < 1e-9, "{limits:?}");
        assert!(!rig.meshes.is_empty());
    }

    #[test]
    fn a_keyframe_clip_lists_channels_keys_and_duration() {
        let i = inspect(&example("walk.clip.json")).unwrap();
        assert_eq!(i.kind, "keyframe_clip");
        assert!(i.rig.is_none());
        let a = &i.animations[0];
        assert_eq!((a.start_s, a.end_s), (0.0, 1.0));
        assert_eq!(a.channels[0].target, "hip");
        assert_eq!(a.channels[0].keys, 5);
        assert!(a.interpolations.contains(&"smooth"));
    }

    #[test]
    fn an_unknown_extension_is_refused_naming_the_file() {
        let e = inspect(Path::new("/tmp/clip.mb")).unwrap_err().to_string();
        assert!(e.contains("clip.mb") && e.contains("unknown rig format"), "{e}");
    }
}
