//! The `render` settings of a job: image, sampling, materials, camera, lights, ground.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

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
