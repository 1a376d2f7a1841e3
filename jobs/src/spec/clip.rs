//! The `clip` of a job: what drives the rig over time.

use anim::error::FieldPath;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::inner_path;

/// An animation of the rig's own file, by name or by index.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(untagged)]
pub enum AnimationRef {
    /// The animation's 0-based index in the file.
    Index(usize),
    /// The animation's name in the file.
    Name(String),
}

impl AnimationRef {
    /// The reference as the rig's animation lookup takes it: the index in decimal, or the name.
    pub fn selector(&self) -> String {
        match self {
            AnimationRef::Index(i) => i.to_string(),
            AnimationRef::Name(n) => n.clone(),
        }
    }
}

// Serde's internally tagged enums buffer their content and so lose the path of a wrong
// field inside a variant. `ClipSpec` therefore deserializes by hand: it reads `kind`, then
// deserializes the variant's own struct with `serde_path_to_error` and hands the inner path
// up (see `variant_from_value`), so errors read `clip.channels[0].keys[1].time: ...`.
// To add a kind: a struct with `deny_unknown_fields`, a newtype variant, and an arm in
// `ClipSpec::deserialize`.

/// What drives the rig over time, chosen by `kind`.
#[derive(Debug, Clone, Serialize, JsonSchema)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum ClipSpec {
    /// An animation stored in the rig file (glTF animation, FBX animation stack, BVH motion); the
    /// first when not named.
    Embedded(EmbeddedClipSpec),
    /// Joint-value curves: either a separate clip file (`path`) or the curves inline.
    Keyframes(KeyframesClipSpec),
    /// The rest pose on every frame.
    Rest(RestClipSpec),
    /// Inverse kinematics: goals for end effectors solved every frame, layered on a base clip.
    Ik(IkClipSpec),
    /// Motion capture from a BVH file, retargeted onto the rig (see `anim::retarget`).
    Bvh(BvhClipSpec),
    /// An animation stack of an FBX file, retargeted onto the rig like BVH motion.
    Fbx(SceneClipSpec),
    /// A SkelAnimation of a USD file (`.usd`, `.usda`, `.usdc`, `.usdz`), retargeted onto the
    /// rig like BVH motion.
    Usd(SceneClipSpec),
}

/// An animation of a scene file (an FBX animation stack, a USD SkelAnimation) retargeted
/// onto the rig through the same retargeting as BVH motion (see `anim::retarget` and
/// [`BvhClipSpec`] for how joints are matched and rest poses aligned): the file's skeleton is
/// the source, its animation sampled at the file's rate (FBX) or 120 Hz (USD) the motion.
/// Mixamo's `mixamorig:` joint names and the other common rig prefixes are understood.
#[derive(Debug, Clone, Default, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SceneClipSpec {
    /// The .fbx or USD file, relative to the job file.
    pub path: String,
    /// The animation, by name or index. Default: the first FBX stack; for USD the
    /// SkelAnimation the file's Skeleton binds (`skel:animationSource`), else the first.
    #[serde(default)]
    pub animation: Option<AnimationRef>,
    /// Clip joint name (the FBX node's, or the last element of the USD joint's path) -> rig
    /// joint name; only these pairs are used. Default: matched by structure.
    #[serde(default)]
    pub joint_map: Option<std::collections::BTreeMap<String, String>>,
}

/// A BVH clip retargeted onto the rig (see `anim::retarget`).
///
/// Joints: `joint_map` maps **clip (BVH) joint names to rig joint names** (`{"LeftArm":
/// "upperarm_l"}`: the BVH's `LeftArm` drives the rig's `upperarm_l`). Without it both
/// skeletons are matched by structure (hips, spine, chest, neck/head, two arms from the chest,
/// two legs from the hips; names decide left and right), falling back to names and common
/// aliases for skeletons that are not humanoid.
///
/// Rest-pose alignment: the rig is first put in the clip's reference pose (each limb bone,
/// collarbone to forearm and thigh to shin, turned to the clip's rest bone direction; hands
/// follow their forearm; spine, head and feet stay upright as they are), and the clip's
/// world-space motion is applied on top. So an arms-down character driven by a T-pose clip
/// moves its limbs where the clip's go. Root motion is scaled by the ratio of leg lengths.
/// Rig joints left undriven keep their rest pose and are listed in the report's warnings, as
/// are implausible proportions (a mapping whose bone lengths differ by more than 4x is refused).
#[derive(Debug, Clone, Default, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct BvhClipSpec {
    /// The .bvh file, relative to the job file.
    pub path: String,
    /// Clip (BVH) joint name -> rig joint name; only these pairs are used. Default: matched by
    /// structure.
    #[serde(default)]
    pub joint_map: Option<std::collections::BTreeMap<String, String>>,
    /// How root position channels combine with the root OFFSET (default `replace`).
    #[serde(default)]
    pub root_position: Option<RootPositionSpec>,
    /// Unit scale applied to the BVH's offsets and positions (default 1).
    #[serde(default)]
    pub scale: Option<f64>,
    /// The BVH's up axis; `z` files are turned Y-up (default `y`).
    #[serde(default)]
    pub up_axis: Option<UpAxisSpec>,
}

/// How a BVH root's position channels combine with its OFFSET (files differ; see
/// `anim::mocap`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum RootPositionSpec {
    /// Position channels replace the OFFSET (pybvh, bvhio).
    Replace,
    /// Position channels are added to the OFFSET (three.js).
    AddToOffset,
}

/// The up axis of a BVH file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum UpAxisSpec {
    /// +Y is up, as the BVH convention and glTF have it.
    Y,
    /// +Z is up (files from Z-up tools); turned to Y-up on loading.
    Z,
}

impl From<RootPositionSpec> for anim::mocap::RootPosition {
    fn from(r: RootPositionSpec) -> Self {
        match r {
            RootPositionSpec::Replace => Self::Replace,
            RootPositionSpec::AddToOffset => Self::AddToOffset,
        }
    }
}

impl From<UpAxisSpec> for anim::mocap::UpAxis {
    fn from(a: UpAxisSpec) -> Self {
        match a {
            UpAxisSpec::Y => Self::Y,
            UpAxisSpec::Z => Self::Z,
        }
    }
}

impl BvhClipSpec {
    /// The parser options this clip asks for; unset fields take the parser's defaults
    /// (`replace`, scale 1, `y`).
    pub fn options(&self) -> anim::mocap::BvhOptions {
        anim::mocap::BvhOptions {
            root_position: self.root_position.map(Into::into).unwrap_or_default(),
            scale: self.scale.unwrap_or(1.0),
            up_axis: self.up_axis.map(Into::into).unwrap_or_default(),
        }
    }
}

/// An animation stored in the rig file itself.
#[derive(Debug, Clone, Default, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct EmbeddedClipSpec {
    /// Which animation of the file, by 0-based index or by name; `null` (the default) takes
    /// the first.
    #[serde(default)]
    pub animation: Option<AnimationRef>,
}

/// Joint-value curves, from a clip file or inline; exactly one of `path` and `channels`.
#[derive(Debug, Clone, Default, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct KeyframesClipSpec {
    /// A keyframe clip file (JSON), relative to the job file.
    #[serde(default)]
    pub path: Option<String>,
    /// Wrap time around the keyed span. Default: the clip file's own setting, or `false`
    /// for inline channels.
    #[serde(default, rename = "loop")]
    pub looped: Option<bool>,
    /// Inline curves, one per joint and property, in the clip file's `channels` format.
    #[serde(default)]
    pub channels: Option<Vec<anim::clip::keyframes::ChannelDesc>>,
}

/// The rest pose on every frame; takes no fields.
#[derive(Debug, Clone, Default, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RestClipSpec {}

/// IK goals (see `anim::ik::goal` for the goal format) solved on every frame on top of
/// `base`: the rest pose by default (a clip of IK alone, or from a start pose given as a
/// keyframes clip), or keyframes / mocap to layer on (pin the feet of a walk).
///
/// Beside `base`, the fields are `anim`'s own IK layer description ([`anim::ik::IkDesc`]:
/// `goals`, `solver`, `tolerance`, `max_iterations`, `passes`, `angle_tolerance_deg`,
/// `max_residual`, `max_angle_residual_deg`), flattened into this object, so the job format
/// and `anim`'s cannot drift apart. Serde's `flatten` cannot refuse unknown fields, so the
/// deserialization is by hand (`base` taken out, the rest read as an `IkDesc`, which refuses
/// them); serialization and the schema use the derived `flatten`.
#[derive(Debug, Clone, Serialize, JsonSchema)]
#[schemars(deny_unknown_fields)]
pub struct IkClipSpec {
    /// The clip IK is layered on; any kind but `ik`. Default: the rest pose.
    #[serde(default)]
    pub base: Option<Box<ClipSpec>>,
    /// The goals and the settings they default to.
    #[serde(flatten)]
    pub layer: anim::ik::IkDesc,
}

/// The one field of an ik clip that is not `anim`'s, deserialized on its own so that its
/// errors carry their path (`base.kind`).
#[derive(Deserialize)]
struct IkBase {
    base: Option<Box<ClipSpec>>,
}

impl<'de> Deserialize<'de> for IkClipSpec {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::Error;
        let mut value = serde_json::Value::deserialize(d)?;
        let base = match value.as_object_mut().and_then(|o| o.remove("base")) {
            None => None,
            Some(b) => variant_from_value::<IkBase, D::Error>(serde_json::json!({ "base": b }))?.base,
        };
        let layer = variant_from_value::<anim::ik::IkDesc, D::Error>(value).map_err(|e| {
            // `IkDesc` lists the fields it expected; `base` is one too.
            let msg = e.to_string();
            match msg.split_once("expected one of `goals`") {
                Some((head, tail)) if head.contains("unknown field") => {
                    D::Error::custom(format!("{head}expected one of `base`, `goals`{tail}"))
                }
                _ => e,
            }
        })?;
        Ok(IkClipSpec { base, layer })
    }
}

/// Deserializes one variant's struct from `value`, keeping the path of a wrong field (in the
/// message, see `inner_path`).
pub(super) fn variant_from_value<T: serde::de::DeserializeOwned, E: serde::de::Error>(
    value: serde_json::Value,
) -> Result<T, E> {
    serde_path_to_error::deserialize(value).map_err(|e| {
        let outer = FieldPath::from(e.path());
        let msg = e.into_inner().to_string();
        // A nested clip (an ik clip's `base`) has already marked its inner path: join them.
        let (inner, msg) = inner_path::split(&msg);
        let path = inner.under(&outer);
        if path.is_empty() { E::custom(msg) } else { E::custom(inner_path::mark(&path, msg)) }
    })
}

/// A custom serde error about the variant's own field `field`.
pub(super) fn field_error<E: serde::de::Error>(field: &str, message: &str) -> E {
    E::custom(inner_path::mark(&FieldPath::root().key(field), message))
}

impl<'de> Deserialize<'de> for ClipSpec {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::Error;
        let mut value = serde_json::Value::deserialize(d)?;
        let Some(obj) = value.as_object_mut() else {
            return Err(D::Error::custom("must be an object with a `kind`"));
        };
        let kind = match obj.remove("kind") {
            Some(serde_json::Value::String(k)) => k,
            Some(other) => {
                return Err(field_error("kind", &format!("must be a string, got {other}")));
            }
            None => return Err(D::Error::custom("missing field `kind`")),
        };
        match kind.as_str() {
            "embedded" => variant_from_value(value).map(ClipSpec::Embedded),
            "keyframes" => variant_from_value(value).map(ClipSpec::Keyframes),
            "rest" => variant_from_value(value).map(ClipSpec::Rest),
            "ik" => variant_from_value(value).map(ClipSpec::Ik),
            "bvh" => variant_from_value(value).map(ClipSpec::Bvh),
            "fbx" => variant_from_value(value).map(ClipSpec::Fbx),
            "usd" => variant_from_value(value).map(ClipSpec::Usd),
            other => Err(field_error(
                "kind",
                &format!(
                    "unknown kind `{other}`, expected one of `embedded`, `keyframes`, `rest`, `ik`, `bvh`, `fbx`, `usd`"
                ),
            )),
        }
    }
}

impl Default for ClipSpec {
    fn default() -> Self {
        ClipSpec::Embedded(EmbeddedClipSpec::default())
    }
}
