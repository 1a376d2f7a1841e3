//! The job spec: one versioned JSON document that says what to render and check.
//!
//! Parsing has two steps. Serde checks the shape (unknown fields, wrong types) and
//! `serde_path_to_error` names the field; then [`JobSpec::validate`] checks the values
//! (ranges, finite numbers, frame ranges) and names the field the same way
//! (`render.spp: must be between 1 and 65536, got 0`). Relative paths resolve against the
//! folder of the job file. The JSON Schema printed by `kinetrace schema` is generated from
//! these types, so the two cannot drift apart.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::frames::FrameSet;

/// A render-and-check job: a rig, a clip, frames, settings.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct JobSpec {
    /// Spec format version; must be 1.
    pub version: u32,
    /// Job name; also the prefix of every output file (`<name>.0001.exr`). Letters, digits, `_`, `-`, `.`.
    pub name: String,
    pub rig: RigSpec,
    /// What drives the rig. Default: the rig file's own first animation.
    #[serde(default)]
    pub clip: ClipSpec,
    /// Frames to render: `7`, `1-48`, `1-48:2`, `1-48x2`, or a comma list of those.
    pub frames: String,
    /// Frames per second: frame `f` samples the clip at time `f / fps` seconds.
    #[serde(default = "default_fps")]
    pub fps: f64,
    /// Skinning method for every mesh.
    #[serde(default)]
    pub skinning: SkinningSpec,
    /// Skinning method per mesh (glTF node or JSON body name), overriding `skinning`.
    #[serde(default, skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    pub skinning_by_mesh: std::collections::BTreeMap<String, SkinningSpec>,
    #[serde(default)]
    pub render: RenderSpec,
    #[serde(default)]
    pub checks: ChecksSpec,
    #[serde(default)]
    pub output: OutputSpec,
}

fn default_fps() -> f64 {
    24.0
}

/// The rig file: `.gltf`/`.glb` (skins and animations), `.bvh` (skeleton with a generated
/// capsule skin; its motion is the embedded clip) or `.json` (kinetrace's rig description).
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RigSpec {
    pub path: String,
}

/// An animation of the rig's own file, by name or by index.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(untagged)]
pub enum AnimationRef {
    Index(usize),
    Name(String),
}

impl AnimationRef {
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
    /// An animation stored in the rig file (glTF animation, BVH motion); the first when not named.
    Embedded(EmbeddedClipSpec),
    /// Joint-value curves: either a separate clip file (`path`) or the curves inline.
    Keyframes(KeyframesClipSpec),
    /// The rest pose on every frame.
    Rest(RestClipSpec),
    /// Inverse kinematics: goals for end effectors solved every frame, layered on a base clip.
    Ik(IkClipSpec),
    /// Motion capture from a BVH file, retargeted onto the rig (see `anim::retarget`).
    Bvh(BvhClipSpec),
}

/// A BVH clip driving the rig: joints matched by `joint_map` (BVH joint -> rig joint) or, when
/// it is absent, by name and common aliases (Hips/pelvis, LeftUpLeg/thigh_l, ...). Rig joints
/// left unmapped keep their rest pose and are listed in the report's warnings.
#[derive(Debug, Clone, Default, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct BvhClipSpec {
    /// The .bvh file, relative to the job file.
    pub path: String,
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

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum RootPositionSpec {
    /// Position channels replace the OFFSET (pybvh, bvhio).
    Replace,
    /// Position channels are added to the OFFSET (three.js).
    AddToOffset,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum UpAxisSpec {
    Y,
    Z,
}

impl BvhClipSpec {
    /// The parser options this clip asks for.
    pub fn options(&self) -> anim::mocap::BvhOptions {
        anim::mocap::BvhOptions {
            root_position: match self.root_position {
                Some(RootPositionSpec::AddToOffset) => anim::mocap::RootPosition::AddToOffset,
                _ => anim::mocap::RootPosition::Replace,
            },
            scale: self.scale.unwrap_or(1.0),
            up_axis: match self.up_axis {
                Some(UpAxisSpec::Z) => anim::mocap::UpAxis::Z,
                _ => anim::mocap::UpAxis::Y,
            },
        }
    }
}

#[derive(Debug, Clone, Default, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct EmbeddedClipSpec {
    #[serde(default)]
    pub animation: Option<AnimationRef>,
}

#[derive(Debug, Clone, Default, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct KeyframesClipSpec {
    #[serde(default)]
    pub path: Option<String>,
    /// Wrap time around the keyed span.
    #[serde(default, rename = "loop")]
    pub looped: Option<bool>,
    #[serde(default)]
    pub channels: Option<Vec<anim::clip::keyframes::ChannelDesc>>,
}

#[derive(Debug, Clone, Default, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RestClipSpec {}

/// IK goals (see `anim::ik::goal` for the goal format) solved on every frame on top of
/// `base`: the rest pose by default (a clip of IK alone, or from a start pose given as a
/// keyframes clip), or keyframes / mocap to layer on (pin the feet of a walk).
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct IkClipSpec {
    /// The clip IK is layered on; any kind but `ik`. Default: the rest pose.
    #[serde(default)]
    pub base: Option<Box<ClipSpec>>,
    pub goals: Vec<anim::ik::GoalDesc>,
    /// Default solver of the goals: `two_bone`, `ccd`, `fabrik` (default), `dls`, `gradient`.
    #[serde(default)]
    pub solver: Option<anim::ik::Solver>,
    /// Default position tolerance, rig units (default 1e-4).
    #[serde(default)]
    pub tolerance: Option<f64>,
    /// Default iteration limit (default per solver).
    #[serde(default)]
    pub max_iterations: Option<u32>,
    /// Rounds over all goals, for chains that share joints (default 1).
    #[serde(default)]
    pub passes: Option<u32>,
    /// Orientation goals count as reached within this angle, degrees (default 0.1).
    #[serde(default)]
    pub angle_tolerance_deg: Option<f64>,
    /// Fail a frame (check `ik`) when a goal ends farther than this from its target, rig units.
    #[serde(default)]
    pub max_residual: Option<f64>,
    /// Fail a frame (check `ik`) when a goal's orientation is off by more than this, degrees.
    #[serde(default)]
    pub max_angle_residual_deg: Option<f64>,
}

impl IkClipSpec {
    /// The goals and settings in `anim`'s terms.
    pub fn desc(&self) -> anim::ik::IkDesc {
        anim::ik::IkDesc {
            goals: self.goals.clone(),
            solver: self.solver,
            tolerance: self.tolerance,
            max_iterations: self.max_iterations,
            passes: self.passes,
            angle_tolerance_deg: self.angle_tolerance_deg,
            max_residual: self.max_residual,
            max_angle_residual_deg: self.max_angle_residual_deg,
        }
    }
}

/// Marks the start and end of an inner field path inside a custom serde message; the job
/// parser joins it to the outer path (`clip` + `channels[0]` = `clip.channels[0]`).
pub const PATH_MARK: char = '\u{1f}';

/// Deserializes one variant's struct from `value`, keeping the path of a wrong field.
pub fn variant_from_value<T: serde::de::DeserializeOwned, E: serde::de::Error>(
    value: serde_json::Value,
) -> Result<T, E> {
    serde_path_to_error::deserialize(value).map_err(|e| {
        let path = e.path().to_string();
        let msg = e.into_inner().to_string();
        // A nested clip (an ik clip's `base`) has already marked its inner path: join them.
        let (path, msg) = match msg.strip_prefix(PATH_MARK).and_then(|m| m.split_once(PATH_MARK)) {
            Some((inner, rest)) if !(path == "." || path.is_empty()) => (format!("{path}.{inner}"), rest.to_string()),
            Some((inner, rest)) => (inner.to_string(), rest.to_string()),
            None => (path, msg),
        };
        if path == "." || path.is_empty() {
            E::custom(msg)
        } else {
            E::custom(format!("{PATH_MARK}{path}{PATH_MARK}{msg}"))
        }
    })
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
                return Err(D::Error::custom(format!("{PATH_MARK}kind{PATH_MARK}must be a string, got {other}")));
            }
            None => return Err(D::Error::custom("missing field `kind`")),
        };
        match kind.as_str() {
            "embedded" => variant_from_value(value).map(ClipSpec::Embedded),
            "keyframes" => variant_from_value(value).map(ClipSpec::Keyframes),
            "rest" => variant_from_value(value).map(ClipSpec::Rest),
            "ik" => variant_from_value(value).map(ClipSpec::Ik),
            "bvh" => variant_from_value(value).map(ClipSpec::Bvh),
            other => Err(D::Error::custom(format!(
                "{PATH_MARK}kind{PATH_MARK}unknown kind `{other}`, expected one of `embedded`, `keyframes`, `rest`, `ik`, `bvh`"
            ))),
        }
    }
}

impl Default for ClipSpec {
    fn default() -> Self {
        ClipSpec::Embedded(EmbeddedClipSpec::default())
    }
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum SkinningSpec {
    Rigid,
    #[default]
    Lbs,
    /// Dual quaternion skinning (Kavan et al. 2008), scale and shear blended linearly.
    Dqs,
}

/// Image size, sampling, camera, lights.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct RenderSpec {
    pub width: u32,
    pub height: u32,
    /// Samples per pixel.
    pub spp: u32,
    /// Longest path, in bounces.
    pub max_depth: u32,
    /// Seed of the sampler; with the frame number and pixel it fixes every sample.
    pub seed: u64,
    pub camera: CameraSpec,
    /// Lights; when empty, a default sun from the upper front left.
    pub lights: Vec<LightSpec>,
    /// A ground plane under the rig, or `null` for none.
    pub ground: Option<GroundSpec>,
    /// Constant radiance of the sky (linear RGB).
    pub environment: [f32; 3],
    /// Material overrides, applied in order (a later one wins): without `mesh` to every
    /// mesh, with `mesh` to the meshes of that glTF/rig mesh name.
    pub materials: Vec<MaterialSpec>,
}

/// A material that replaces the rig file's own (linear RGB, every value in [0, 1]).
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum MaterialSpec {
    /// Lambertian.
    Diffuse {
        #[serde(default)]
        mesh: Option<String>,
        albedo: [f32; 3],
    },
    /// glTF metallic-roughness: Lambertian base under a GGX specular layer.
    MetallicRoughness {
        #[serde(default)]
        mesh: Option<String>,
        base_color: [f32; 3],
        #[serde(default)]
        metallic: f32,
        #[serde(default = "default_roughness")]
        roughness: f32,
    },
}

fn default_roughness() -> f32 {
    0.5
}

impl MaterialSpec {
    /// The mesh name the override is limited to, if any.
    pub fn mesh(&self) -> Option<&str> {
        match self {
            MaterialSpec::Diffuse { mesh, .. } | MaterialSpec::MetallicRoughness { mesh, .. } => mesh.as_deref(),
        }
    }
}

impl Default for RenderSpec {
    fn default() -> Self {
        RenderSpec {
            width: 320,
            height: 240,
            spp: 16,
            max_depth: 5,
            seed: 0,
            camera: CameraSpec::default(),
            lights: Vec::new(),
            ground: Some(GroundSpec::default()),
            environment: [0.25, 0.27, 0.3],
            materials: Vec::new(),
        }
    }
}

/// The camera: placed by hand, or framing the clip automatically.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum CameraSpec {
    LookAt {
        from: [f32; 3],
        to: [f32; 3],
        #[serde(default = "default_up")]
        up: [f32; 3],
        #[serde(default = "default_fov")]
        fov_y_deg: f32,
    },
    /// Looks at the bounding box of the rig over all the job's frames, from `direction`
    /// (pointing from the subject toward the camera), far enough that the box's bounding
    /// sphere times `margin` fills the view.
    Auto {
        #[serde(default = "default_auto_direction")]
        direction: [f32; 3],
        #[serde(default = "default_fov")]
        fov_y_deg: f32,
        #[serde(default = "default_margin")]
        margin: f32,
    },
}

fn default_up() -> [f32; 3] {
    [0.0, 1.0, 0.0]
}
fn default_fov() -> f32 {
    35.0
}
fn default_auto_direction() -> [f32; 3] {
    [0.35, 0.3, 1.0]
}
fn default_margin() -> f32 {
    1.05
}

impl Default for CameraSpec {
    fn default() -> Self {
        CameraSpec::Auto { direction: default_auto_direction(), fov_y_deg: default_fov(), margin: default_margin() }
    }
}

/// A light source (linear RGB, y-up world space).
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum LightSpec {
    /// One-sided rectangle `center + s*u + t*v`, s, t in [-1/2, 1/2], emitting toward `u x v`.
    Rect { center: [f32; 3], u: [f32; 3], v: [f32; 3], radiance: [f32; 3] },
    /// Point light, intensity in W/sr.
    Point { position: [f32; 3], intensity: [f32; 3] },
    /// Distant light travelling along `direction`, with `irradiance` on a facing surface.
    Sun {
        direction: [f32; 3],
        irradiance: [f32; 3],
        #[serde(default = "default_sun_size")]
        angular_diameter_deg: f32,
    },
}

fn default_sun_size() -> f32 {
    0.53
}

/// A ground plane; at the lowest point the rig reaches over the job's frames unless
/// `height` is given.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct GroundSpec {
    pub height: Option<f32>,
    pub albedo: [f32; 3],
}

impl Default for GroundSpec {
    fn default() -> Self {
        GroundSpec { height: None, albedo: [0.5, 0.5, 0.5] }
    }
}

/// Checks run on every frame; a failed check makes the run exit with code 3.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct ChecksSpec {
    /// Fail a frame whose joint values leave their joints' limits by more than the tolerance.
    pub joint_limits: bool,
    pub joint_limit_tolerance_deg: f64,
    /// Fail a frame whose closed meshes' volume changes by more than this fraction of the
    /// rest volume (`null` disables the check). Open meshes are measured on their closed parts.
    pub max_volume_change: Option<f64>,
    /// Fail a frame where a joint region's volume (relative to its bone) changes by more
    /// than this fraction of its rest volume (`null` disables the check).
    pub max_local_volume_change: Option<f64>,
    /// Fail a frame where a bone's smallest cross-section radius falls below this fraction
    /// of its rest radius (`null` disables the check).
    pub min_cross_section_ratio: Option<f64>,
    /// Fail a frame where a mesh intersects itself or another mesh of the rig, beyond the
    /// intersections its rest pose already has.
    pub intersections: bool,
    /// Also fail faces that reach below this ground height (`null`: no ground check).
    pub ground_height: Option<f32>,
}

impl Default for ChecksSpec {
    fn default() -> Self {
        ChecksSpec {
            joint_limits: true,
            joint_limit_tolerance_deg: 0.5,
            max_volume_change: Some(0.05),
            max_local_volume_change: Some(0.10),
            min_cross_section_ratio: Some(0.5),
            intersections: true,
            ground_height: None,
        }
    }
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum PixelSpec {
    #[default]
    Half,
    Float,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum CompressionSpec {
    None,
    Rle,
    #[default]
    Zip,
    Piz,
    Pxr24,
}

/// Where and how frames are written.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct OutputSpec {
    /// Output folder (relative to the job file); `kinetrace render --out` overrides it.
    pub dir: String,
    /// Pixel type of the beauty channels (AOVs have their own fixed types).
    pub pixel: PixelSpec,
    pub compression: CompressionSpec,
    /// Write a tone-mapped PNG preview beside each EXR.
    pub png: bool,
    /// Exposure multiplier applied before tone mapping the preview.
    pub exposure: f32,
}

impl Default for OutputSpec {
    fn default() -> Self {
        OutputSpec {
            dir: "out".into(),
            pixel: PixelSpec::Half,
            compression: CompressionSpec::Zip,
            png: true,
            exposure: 1.0,
        }
    }
}

/// A value that is wrong, with the path of its field.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldError {
    pub field: String,
    pub message: String,
}

impl std::fmt::Display for FieldError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.field, self.message)
    }
}

fn fail<T>(field: impl Into<String>, message: impl Into<String>) -> Result<T, FieldError> {
    Err(FieldError { field: field.into(), message: message.into() })
}

fn finite3(v: &[f32; 3], field: &str) -> Result<(), FieldError> {
    if v.iter().all(|x| x.is_finite()) { Ok(()) } else { fail(field, "must be finite numbers") }
}

fn nonzero3(v: &[f32; 3], field: &str) -> Result<(), FieldError> {
    finite3(v, field)?;
    if v.iter().map(|x| x * x).sum::<f32>() > 1e-20 { Ok(()) } else { fail(field, "must not be the zero vector") }
}

fn non_negative3(v: &[f32; 3], field: &str) -> Result<(), FieldError> {
    finite3(v, field)?;
    if v.iter().all(|x| *x >= 0.0) { Ok(()) } else { fail(field, "must be >= 0 in every channel") }
}

fn in_range<T: PartialOrd + std::fmt::Display + Copy>(v: T, lo: T, hi: T, field: &str) -> Result<(), FieldError> {
    if v >= lo && v <= hi { Ok(()) } else { fail(field, format!("must be between {lo} and {hi}, got {v}")) }
}

impl JobSpec {
    /// Checks every value that serde cannot; the first problem is returned.
    pub fn validate(&self) -> Result<FrameSet, FieldError> {
        if self.version != 1 {
            return fail("version", format!("must be 1, got {}", self.version));
        }
        if self.name.is_empty()
            || self.name.len() > 128
            || !self.name.chars().all(|c| c.is_ascii_alphanumeric() || "_-.".contains(c))
            || self.name.starts_with('.')
        {
            return fail(
                "name",
                format!(
                    "must be 1 to 128 letters, digits, '_', '-' or '.' (not starting with '.'), got '{}'",
                    self.name
                ),
            );
        }
        if self.rig.path.trim().is_empty() {
            return fail("rig.path", "must name a rig file");
        }
        let frames = FrameSet::parse(&self.frames).or_else(|e| fail("frames", e.0))?;
        if !(self.fps.is_finite() && self.fps > 0.0 && self.fps <= 10_000.0) {
            return fail("fps", format!("must be > 0 and at most 10000, got {}", self.fps));
        }
        let (clip, clip_field) = match &self.clip {
            ClipSpec::Ik(ik) => match ik.base.as_deref() {
                Some(ClipSpec::Ik(_)) => return fail("clip.base", "an ik clip cannot be the base of another ik clip"),
                Some(base) => (base, "clip.base"),
                None => (&self.clip, "clip"),
            },
            c => (c, "clip"),
        };
        if let ClipSpec::Keyframes(k) = clip {
            match (&k.path, &k.channels) {
                (Some(_), Some(_)) => return fail(clip_field, "give either `path` or inline `channels`, not both"),
                (None, None) => return fail(clip_field, "a keyframes clip needs a `path` or inline `channels`"),
                _ => {}
            }
        }
        let r = &self.render;
        in_range(r.width, 1, 16384, "render.width")?;
        in_range(r.height, 1, 16384, "render.height")?;
        in_range(r.spp, 1, 65536, "render.spp")?;
        in_range(r.max_depth, 1, 1024, "render.max_depth")?;
        match &r.camera {
            CameraSpec::LookAt { from, to, up, fov_y_deg } => {
                finite3(from, "render.camera.from")?;
                finite3(to, "render.camera.to")?;
                nonzero3(up, "render.camera.up")?;
                if from == to {
                    return fail("render.camera.to", "must differ from render.camera.from");
                }
                let d = [to[0] - from[0], to[1] - from[1], to[2] - from[2]];
                let c = [d[1] * up[2] - d[2] * up[1], d[2] * up[0] - d[0] * up[2], d[0] * up[1] - d[1] * up[0]];
                if c.iter().map(|x| x * x).sum::<f32>() < 1e-12 * d.iter().map(|x| x * x).sum::<f32>() {
                    return fail("render.camera.up", "must not be parallel to the viewing direction");
                }
                in_range(*fov_y_deg, 1.0, 170.0, "render.camera.fov_y_deg")?;
            }
            CameraSpec::Auto { direction, fov_y_deg, margin } => {
                nonzero3(direction, "render.camera.direction")?;
                in_range(*fov_y_deg, 1.0, 170.0, "render.camera.fov_y_deg")?;
                in_range(*margin, 0.1, 100.0, "render.camera.margin")?;
            }
        }
        for (i, l) in r.lights.iter().enumerate() {
            let at = |f: &str| format!("render.lights[{i}].{f}");
            match l {
                LightSpec::Rect { center, u, v, radiance } => {
                    finite3(center, &at("center"))?;
                    nonzero3(u, &at("u"))?;
                    nonzero3(v, &at("v"))?;
                    non_negative3(radiance, &at("radiance"))?;
                    let n = [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]];
                    if n.iter().map(|x| x * x).sum::<f32>() < 1e-20 {
                        return fail(at("v"), "must not be parallel to u (the rectangle has no area)");
                    }
                }
                LightSpec::Point { position, intensity } => {
                    finite3(position, &at("position"))?;
                    non_negative3(intensity, &at("intensity"))?;
                }
                LightSpec::Sun { direction, irradiance, angular_diameter_deg } => {
                    nonzero3(direction, &at("direction"))?;
                    non_negative3(irradiance, &at("irradiance"))?;
                    in_range(*angular_diameter_deg, 0.0, 30.0, &at("angular_diameter_deg"))?;
                }
            }
        }
        if let Some(g) = &r.ground {
            if let Some(h) = g.height
                && !h.is_finite()
            {
                return fail("render.ground.height", "must be finite");
            }
            finite3(&g.albedo, "render.ground.albedo")?;
            if g.albedo.iter().any(|a| !(0.0..=1.0).contains(a)) {
                return fail("render.ground.albedo", "must be between 0 and 1 in every channel");
            }
        }
        non_negative3(&r.environment, "render.environment")?;
        for (i, m) in r.materials.iter().enumerate() {
            let at = |f: &str| format!("render.materials[{i}].{f}");
            let unit3 = |v: &[f32; 3], field: &str| {
                if v.iter().all(|c| (0.0..=1.0).contains(c)) {
                    Ok(())
                } else {
                    fail(at(field), format!("must be between 0 and 1 in every channel, got {v:?}"))
                }
            };
            match m {
                MaterialSpec::Diffuse { albedo, .. } => unit3(albedo, "albedo")?,
                MaterialSpec::MetallicRoughness { base_color, metallic, roughness, .. } => {
                    unit3(base_color, "base_color")?;
                    in_range(*metallic, 0.0, 1.0, &at("metallic"))?;
                    in_range(*roughness, 0.0, 1.0, &at("roughness"))?;
                }
            }
        }
        let c = &self.checks;
        if !(c.joint_limit_tolerance_deg.is_finite() && c.joint_limit_tolerance_deg >= 0.0) {
            return fail(
                "checks.joint_limit_tolerance_deg",
                format!("must be >= 0, got {}", c.joint_limit_tolerance_deg),
            );
        }
        if let Some(v) = c.max_volume_change
            && !(v.is_finite() && v >= 0.0)
        {
            return fail("checks.max_volume_change", format!("must be >= 0, got {v}"));
        }
        if let Some(v) = c.max_local_volume_change
            && !(v.is_finite() && v >= 0.0)
        {
            return fail("checks.max_local_volume_change", format!("must be >= 0, got {v}"));
        }
        if let Some(v) = c.min_cross_section_ratio
            && !(v.is_finite() && (0.0..=1.0).contains(&v))
        {
            return fail("checks.min_cross_section_ratio", format!("must be between 0 and 1, got {v}"));
        }
        if let Some(h) = c.ground_height
            && !h.is_finite()
        {
            return fail("checks.ground_height", format!("must be finite, got {h}"));
        }
        let o = &self.output;
        if o.dir.trim().is_empty() {
            return fail("output.dir", "must name a folder");
        }
        if !(o.exposure.is_finite() && o.exposure > 0.0) {
            return fail("output.exposure", format!("must be > 0, got {}", o.exposure));
        }
        Ok(frames)
    }
}

/// The JSON Schema of a job spec, pretty-printed.
pub fn json_schema() -> String {
    let schema = schemars::schema_for!(JobSpec);
    serde_json::to_string_pretty(&schema).expect("a schema always serialises")
}
