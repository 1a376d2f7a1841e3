//! The job spec: one versioned JSON document that says what to render and check.
//!
//! Parsing has two steps. Serde checks the shape (unknown fields, wrong types) and
//! `serde_path_to_error` names the field; then [`JobSpec::validate`] checks the values
//! (ranges, finite numbers, frame ranges) and names the field the same way
//! (`render.spp: must be between 1 and 65536, got 0`). Relative paths resolve against the
//! folder of the job file. The JSON Schema printed by `kinetrace schema` is generated from
//! these types, so the two cannot drift apart.

mod clip;
mod environment;
mod inner_path;
mod render;
mod shape;
mod validate;

pub use clip::*;
pub use environment::*;
pub use render::*;
pub use validate::parse_spec;

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// A render-and-check job: a rig, a clip, frames, settings.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct JobSpec {
    /// Spec format version; must be 1.
    pub version: u32,
    /// Job name; also the prefix of every output file (`<name>.0001.exr`). Letters, digits, `_`, `-`, `.`.
    pub name: String,
    /// The rig to animate and render (required).
    pub rig: RigSpec,
    /// What drives the rig. Default: the rig file's own first animation.
    #[serde(default)]
    pub clip: ClipSpec,
    /// Frames to render: `7`, `1-48`, `1-48:2`, `1-48x2`, or a comma list of those.
    pub frames: String,
    /// Frames per second: frame `f` samples the clip at time `f / fps` seconds.
    #[serde(default = "default_fps")]
    pub fps: f64,
    /// Skinning method for every mesh whose rig file asks for none (an FBX or USD mesh that
    /// asks for dual quaternions gets them).
    #[serde(default)]
    pub skinning: SkinningSpec,
    /// Skinning method per mesh (glTF node or JSON body name), overriding `skinning` and the
    /// rig file's own method.
    #[serde(default, skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    pub skinning_by_mesh: std::collections::BTreeMap<String, SkinningSpec>,
    /// Image size, sampling, camera, lights and materials. Default: every render field's
    /// own default.
    #[serde(default)]
    pub render: RenderSpec,
    /// Deformation checks run on every frame. Default: each check's own default (see its
    /// fields).
    #[serde(default)]
    pub checks: ChecksSpec,
    /// Output folder and file formats. Default: EXR (half, ZIP) with PNG previews in `out`.
    #[serde(default)]
    pub output: OutputSpec,
}

fn default_fps() -> f64 {
    24.0
}

/// The rig file: `.gltf`/`.glb` or `.fbx` (skins and animations), `.bvh` (skeleton with a generated
/// capsule skin; its motion is the embedded clip) or `.json` (kinetrace's rig description).
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RigSpec {
    /// The rig file, relative to the job file; its extension picks the format.
    pub path: String,
}

/// How a mesh's vertices follow the joints that influence them.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum SkinningSpec {
    /// Each vertex follows only its most heavily weighted joint.
    Rigid,
    /// Linear blend skinning (the default): the weighted sum of the joints' matrices, as
    /// glTF 2.0 §3.7.3 specifies.
    #[default]
    Lbs,
    /// Dual quaternion skinning (Kavan et al. 2008), scale and shear blended linearly.
    Dqs,
}

impl From<SkinningSpec> for anim::skinning::Skinning {
    fn from(s: SkinningSpec) -> Self {
        match s {
            SkinningSpec::Rigid => Self::Rigid,
            SkinningSpec::Lbs => Self::Lbs,
            SkinningSpec::Dqs => Self::Dqs,
        }
    }
}

/// Checks run on every frame; a failed check makes the run exit with code 3.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct ChecksSpec {
    /// Fail a frame whose joint values leave their joints' limits by more than the tolerance.
    pub joint_limits: bool,
    /// How far, in degrees (>= 0), a joint may leave its limits before `joint_limits` fails
    /// the frame. Default 0.5.
    pub joint_limit_tolerance_deg: f64,
    /// Fail a frame whose closed meshes' volume changes by more than this fraction of the
    /// rest volume (`null` disables the check). Open meshes are measured on their closed parts.
    /// Default 10%, the local regions' allowance: the mesh's volume is the sum of its
    /// regions', so a mesh whose every region keeps within 10% keeps within 10% (CesiumMan's
    /// and RecursiveSkeletons' own animations lose 5.0-5.9% under LBS, invisibly).
    pub max_volume_change: Option<f64>,
    /// Fail a frame where a joint region's volume (relative to its bone) changes by more
    /// than this fraction of its rest volume (`null` disables the check).
    pub max_local_volume_change: Option<f64>,
    /// Fail a frame where a bone's smallest cross-section radius falls below this fraction
    /// of its rest radius (`null` disables the check).
    pub min_cross_section_ratio: Option<f64>,
    /// Fail a frame where a mesh intersects itself or another mesh of the rig, beyond the
    /// intersections its rest pose already has (per pair of joints: only the crossing length
    /// beyond the rest pose's between the same two joints counts).
    pub intersections: bool,
    /// How much interpenetration of *collisions* fails a frame (body parts that are apart on
    /// the skin, or two meshes, crossing: a hand into a thigh): the total length of the
    /// intersection curves (where the surfaces cross) as a fraction of the model's size (the
    /// diagonal of its rest-pose bounding box), so the limit means the same at any mesh
    /// resolution. Smaller crossings are reported but pass; `null` fails any. Folds are
    /// judged by `max_fold_length`.
    pub max_intersection_length: Option<f64>,
    /// How much *folding* fails a frame, on the same scale. A fold is a crossing within one
    /// joint's region or between two regions that touch on the skin (an armpit, the back of a
    /// knee, a hip crease): how a linear-blend skin bends, on game-ready art as much as on a
    /// broken rig (the sample Fox's run folds along 79% of its size, CesiumMan's walk 34%).
    /// Folds are always reported with their length; `null` (the default) judges them by the
    /// local volume and cross-section checks only, which measure what a fold collapses.
    /// Crossings between regions that do not touch (a hand into a thigh, one leg through the
    /// other) are judged by `max_intersection_length`.
    pub max_fold_length: Option<f64>,
    /// Also fail faces that reach below this ground height (`null`: no ground check).
    /// The `floor` check takes it as the floor when `floor_height` is not given.
    pub ground_height: Option<f32>,
    /// Motion check: fail the frames of a contact phase (a foot, toe or paw planted: low,
    /// vertically still) that travels horizontally farther than this fraction of the
    /// character's size (its leg length, thigh plus shin, or half its rest height when it
    /// has no humanoid legs). `null` disables the check. Default 0.25.
    pub foot_slide: Option<f64>,
    /// Motion check: fail frames where the skin (or, without one, a contact's sole) is
    /// below the floor by more than this fraction of the character's size, or where the
    /// character hovers (airborne longer than `hover_seconds` while its hips do not fall
    /// ballistically). `null` disables the check. Default 0.1.
    pub floor: Option<f64>,
    /// The floor's height for the `floor` check (rig units). Default: `ground_height`, else
    /// estimated from the clip (the median lowest point where a contact stands still).
    pub floor_height: Option<f64>,
    /// How long (seconds, >= 0) the character may be airborne without falling before the
    /// `floor` check calls it hovering. Default 0.25.
    pub hover_seconds: f64,
    /// Motion check: fail frames where a joint's angular acceleration (the root's linear
    /// one) exceeds its own median over the job's frames by this many robust standard
    /// deviations (MAD), beyond absolute floors, for at most a few frames. `null` disables
    /// the check. Default 12.
    pub pop: Option<f64>,
    /// Motion check: fail frames where a joint's jitter (the median, over half a second, of
    /// its position's residual after a 0.1 s Savitzky-Golay smoothing) exceeds this fraction
    /// of the character's size. `null` disables the check. Default 0.006. Not judged below 60 fps
    /// (a warning says so): a coarser sampling cannot tell noise from fast motion.
    pub jitter: Option<f64>,
    /// The contact joints of `foot_slide` and `floor`, by name. Default: found by structure
    /// (a humanoid's ankles and toes, else the lowest leaves of the rest pose, four paws on
    /// a quadruped).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub contacts: Vec<String>,
}

/// Default of [`ChecksSpec::max_intersection_length`] (see its calibration in the checks
/// module docs).
pub const DEFAULT_MAX_INTERSECTION_LENGTH: f64 = 0.02;

/// Default of [`ChecksSpec::foot_slide`].
pub const DEFAULT_FOOT_SLIDE: f64 = 0.25;
/// Default of [`ChecksSpec::floor`].
pub const DEFAULT_FLOOR: f64 = 0.1;
/// Default of [`ChecksSpec::pop`].
pub const DEFAULT_POP: f64 = 12.0;
/// Default of [`ChecksSpec::jitter`].
pub const DEFAULT_JITTER: f64 = 0.006;

impl Default for ChecksSpec {
    fn default() -> Self {
        ChecksSpec {
            joint_limits: true,
            joint_limit_tolerance_deg: 0.5,
            max_volume_change: Some(0.10),
            max_local_volume_change: Some(0.10),
            min_cross_section_ratio: Some(0.5),
            intersections: true,
            max_intersection_length: Some(DEFAULT_MAX_INTERSECTION_LENGTH),
            max_fold_length: None,
            ground_height: None,
            foot_slide: Some(DEFAULT_FOOT_SLIDE),
            floor: Some(DEFAULT_FLOOR),
            floor_height: None,
            hover_seconds: 0.25,
            pop: Some(DEFAULT_POP),
            jitter: Some(DEFAULT_JITTER),
            contacts: Vec::new(),
        }
    }
}

/// Pixel type of the beauty channels in the EXR files.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum PixelSpec {
    /// 16-bit floating point (the default): half the size, ample for a beauty image.
    #[default]
    Half,
    /// 32-bit floating point.
    Float,
}

impl From<PixelSpec> for raytracer::PixelType {
    fn from(p: PixelSpec) -> Self {
        match p {
            PixelSpec::Half => Self::Half,
            PixelSpec::Float => Self::Float,
        }
    }
}

/// OpenEXR compression of the written files (all lossless except `pxr24`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum CompressionSpec {
    /// Uncompressed.
    None,
    /// Run-length encoding: fast, small gains.
    Rle,
    /// zlib over blocks of 16 scan lines (the default).
    #[default]
    Zip,
    /// Wavelet compression, good on noisy images.
    Piz,
    /// Rounds 32-bit floats to 24 bits, then zlib: lossy for every 32-bit float channel
    /// (`float` beauty, depth and the other float AOVs); half and integer channels are exact.
    Pxr24,
}

impl From<CompressionSpec> for raytracer::Compression {
    fn from(c: CompressionSpec) -> Self {
        match c {
            CompressionSpec::None => Self::None,
            CompressionSpec::Rle => Self::Rle,
            CompressionSpec::Zip => Self::Zip,
            CompressionSpec::Piz => Self::Piz,
            CompressionSpec::Pxr24 => Self::Pxr24,
        }
    }
}

/// When the check overlay image is written.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum OverlaySpec {
    /// Only for frames where a check failed (the default).
    #[default]
    Failed,
    /// For every frame.
    Always,
    /// Never.
    Never,
}

/// Where and how frames are written.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct OutputSpec {
    /// Output folder (relative to the job file); `kinetrace render --out` overrides it.
    pub dir: String,
    /// Pixel type of the beauty channels (AOVs have their own fixed types).
    pub pixel: PixelSpec,
    /// Compression of the EXR files. Default `zip`.
    pub compression: CompressionSpec,
    /// Write a tone-mapped PNG preview beside each EXR (`<name>.<frame>.png`, the clean
    /// beauty image).
    pub png: bool,
    /// When to write the check overlay `<name>.<frame>.checks.png` (the preview with the
    /// faces that failed a check tinted): `failed` (default: frames where a check failed),
    /// `always`, or `never`. Needs `png`.
    pub check_overlay: OverlaySpec,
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
            check_overlay: OverlaySpec::Failed,
            exposure: 1.0,
        }
    }
}

/// The JSON Schema of a job spec, pretty-printed.
pub fn json_schema() -> String {
    let schema = schemars::schema_for!(JobSpec);
    serde_json::to_string_pretty(&schema).expect("a schema always serialises")
}

#[cfg(test)]
mod tests;
