//! The `render` settings of a job: image, sampling, materials, camera, lights, ground.

use glam::Vec3;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::EnvironmentSpec;

/// The widest and tallest image, in pixels (validation and the JSON Schema share these bounds).
pub const MAX_IMAGE_SIDE: u32 = 16384;
/// The most samples per pixel.
pub const MAX_SPP: u32 = 65536;
/// The longest path, in bounces.
pub const MAX_DEPTH: u32 = 1024;
/// A camera's vertical field of view, degrees.
pub const FOV_Y_DEG: (f32, f32) = (1.0, 170.0);
/// The automatic camera's margin.
pub const AUTO_MARGIN: (f32, f32) = (0.1, 100.0);

/// Image size, sampling, camera, lights.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct RenderSpec {
    /// Image width in pixels, 1 to 16384. Default 320.
    #[schemars(range(min = 1, max = MAX_IMAGE_SIDE))]
    pub width: u32,
    /// Image height in pixels, 1 to 16384. Default 240.
    #[schemars(range(min = 1, max = MAX_IMAGE_SIDE))]
    pub height: u32,
    /// Samples per pixel, 1 to 65536. Default 16.
    #[schemars(range(min = 1, max = MAX_SPP))]
    pub spp: u32,
    /// Longest path, in bounces, 1 to 1024. Default 5.
    #[schemars(range(min = 1, max = MAX_DEPTH))]
    pub max_depth: u32,
    /// Seed of the sampler; with the frame number and pixel it fixes every sample. Default 0.
    pub seed: u64,
    /// The camera. Default: `auto`, framing the rig over all the job's frames.
    pub camera: CameraSpec,
    /// Motion blur over the shutter interval; `null` (the default) renders each frame at
    /// its own instant.
    pub motion_blur: Option<MotionBlurSpec>,
    /// Lights; when empty, a default sun from the upper front left (none when `environment`
    /// is a map: the map then lights the scene alone).
    pub lights: Vec<LightSpec>,
    /// A ground plane under the rig, or `null` for none.
    pub ground: Option<GroundSpec>,
    /// The sky: a constant radiance `[r, g, b]` (linear RGB) or an equirectangular EXR map
    /// `{"type": "map", "path": ..., "intensity": 1, "rotation_deg": 0}`.
    pub environment: EnvironmentSpec,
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
        /// Limit the override to the meshes of this glTF/rig mesh name; `null` (the
        /// default) applies it to every mesh.
        #[serde(default)]
        mesh: Option<String>,
        /// Diffuse reflectance, linear RGB, each channel in [0, 1].
        albedo: [f32; 3],
    },
    /// glTF metallic-roughness: Lambertian base under a GGX specular layer.
    MetallicRoughness {
        /// Limit the override to the meshes of this glTF/rig mesh name; `null` (the
        /// default) applies it to every mesh.
        #[serde(default)]
        mesh: Option<String>,
        /// glTF `baseColorFactor`: linear RGB, each channel in [0, 1].
        base_color: [f32; 3],
        /// glTF `metallicFactor` in [0, 1]: 0 is a dielectric, 1 a metal. Default 0.
        #[serde(default)]
        metallic: f32,
        /// glTF `roughnessFactor` in [0, 1] (perceptual roughness; GGX alpha is its
        /// square). Default 0.5.
        #[serde(default = "default_roughness")]
        roughness: f32,
    },
}

fn default_roughness() -> f32 {
    0.5
}

impl From<&MaterialSpec> for raytracer::Material {
    fn from(m: &MaterialSpec) -> Self {
        match m {
            MaterialSpec::Diffuse { albedo, .. } => Self::Diffuse { albedo: Vec3::from(*albedo) },
            MaterialSpec::MetallicRoughness { base_color, metallic, roughness, .. } => Self::MetallicRoughness {
                base_color: Vec3::from(*base_color),
                metallic: *metallic,
                roughness: *roughness,
            },
        }
    }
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
            motion_blur: None,
            lights: Vec::new(),
            ground: Some(GroundSpec::default()),
            environment: EnvironmentSpec::default(),
            materials: Vec::new(),
        }
    }
}

/// Motion blur: each frame averages the rig (and the camera) over the shutter interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct MotionBlurSpec {
    /// Open time of the shutter as a fraction of the frame interval `1 / fps`, centred on
    /// the frame's time, in [0, 1] (0.5 is a 180-degree shutter).
    #[serde(default = "default_shutter")]
    pub shutter: f64,
    /// Poses (time slices) evaluated inside the interval, 1 to 64, at the stratum centres
    /// `t + shutter / fps * ((k + 0.5) / steps - 0.5)`; each gets its own BVH.
    #[serde(default = "default_motion_steps")]
    pub steps: u32,
}

fn default_shutter() -> f64 {
    0.5
}
fn default_motion_steps() -> u32 {
    8
}

/// Thin-lens depth of field.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct DepthOfFieldSpec {
    /// Radius of the lens, in rig units (>= 0; 0 is a pinhole).
    pub aperture_radius: f32,
    /// Distance from the camera to the plane of focus along the view direction, rig units
    /// (> 0). Defaults to the distance to `to` (look_at), to the clip's centre (auto), or
    /// to the depth of the clip's bounding-box centre in front of the camera (gltf).
    #[serde(default)]
    pub focus_distance: Option<f32>,
}

/// The camera: placed by hand, framing the clip automatically, or a camera of the glTF rig.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum CameraSpec {
    /// A camera placed by hand at `from`, looking at `to`.
    LookAt {
        /// Position of the camera, world space (rig units).
        from: [f32; 3],
        /// The point looked at, world space; must differ from `from`.
        to: [f32; 3],
        /// The world direction that is up in the image; must not be parallel to the view
        /// direction. Default `[0, 1, 0]`.
        #[serde(default = "default_up")]
        up: [f32; 3],
        /// Vertical field of view in degrees, 1 to 170. Default 35.
        #[serde(default = "default_fov")]
        #[schemars(range(min = FOV_Y_DEG.0, max = FOV_Y_DEG.1))]
        fov_y_deg: f32,
        /// Thin-lens depth of field; `null` (the default) is a pinhole camera.
        #[serde(default)]
        depth_of_field: Option<DepthOfFieldSpec>,
    },
    /// Looks at the bounding box of the rig over all the job's frames, from `direction`
    /// (pointing from the subject toward the camera), far enough that the box's bounding
    /// sphere times `margin` fills the view.
    Auto {
        /// Direction from the subject toward the camera (any non-zero length). Default
        /// `[0.35, 0.3, 1]`: mostly along +z, a little toward +x and from above.
        #[serde(default = "default_auto_direction")]
        direction: [f32; 3],
        /// Vertical field of view in degrees, 1 to 170. Default 35.
        #[serde(default = "default_fov")]
        #[schemars(range(min = FOV_Y_DEG.0, max = FOV_Y_DEG.1))]
        fov_y_deg: f32,
        /// Factor on the bounding sphere's radius that must fit the view, 0.1 to 100 (above
        /// 1 leaves a border). Default 1.05.
        #[serde(default = "default_margin")]
        #[schemars(range(min = AUTO_MARGIN.0, max = AUTO_MARGIN.1))]
        margin: f32,
        /// Thin-lens depth of field; `null` (the default) is a pinhole camera.
        #[serde(default)]
        depth_of_field: Option<DepthOfFieldSpec>,
    },
    /// A camera of the glTF rig, by the camera's name or its node's; it follows its node's
    /// animation, looking down the node's -Z with +Y up (glTF 2.0 §3.10), with the file's
    /// `yfov`. The image keeps the job's width and height.
    Gltf {
        /// Name of the glTF camera, or of the node that holds it.
        name: String,
        /// Thin-lens depth of field; `null` (the default) is a pinhole camera.
        #[serde(default)]
        depth_of_field: Option<DepthOfFieldSpec>,
    },
}

impl CameraSpec {
    /// The depth of field, whatever the kind of camera.
    pub fn depth_of_field(&self) -> Option<&DepthOfFieldSpec> {
        match self {
            CameraSpec::LookAt { depth_of_field, .. }
            | CameraSpec::Auto { depth_of_field, .. }
            | CameraSpec::Gltf { depth_of_field, .. } => depth_of_field.as_ref(),
        }
    }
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
        CameraSpec::Auto {
            direction: default_auto_direction(),
            fov_y_deg: default_fov(),
            margin: default_margin(),
            depth_of_field: None,
        }
    }
}

/// A light source (linear RGB, y-up world space).
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum LightSpec {
    /// One-sided rectangle `center + s*u + t*v`, s, t in [-1/2, 1/2], emitting toward `u x v`.
    Rect {
        /// Centre of the rectangle, world space.
        center: [f32; 3],
        /// First edge, non-zero: the rectangle runs from `center - u/2` to `center + u/2` along it.
        u: [f32; 3],
        /// Second edge, not parallel to `u`; the light emits toward `u x v`.
        v: [f32; 3],
        /// Emitted radiance, linear RGB, each channel >= 0.
        radiance: [f32; 3],
    },
    /// Point light, intensity in W/sr.
    Point {
        /// Position of the light, world space.
        position: [f32; 3],
        /// Radiant intensity, linear RGB in W/sr, each channel >= 0.
        intensity: [f32; 3],
    },
    /// Distant light travelling along `direction`, with `irradiance` on a facing surface.
    Sun {
        /// Direction the light travels (from the sun toward the scene), non-zero.
        direction: [f32; 3],
        /// Irradiance on a surface facing the sun, linear RGB, each channel >= 0.
        irradiance: [f32; 3],
        /// Apparent diameter of the sun's disc in degrees, 0 to 30 (0: a hard shadow).
        /// Default 0.53, the real sun's.
        #[serde(default = "default_sun_size")]
        angular_diameter_deg: f32,
    },
    /// Sphere emitting `radiance` outward from its whole surface; opaque (it shadows other
    /// lights).
    Sphere {
        /// Centre of the sphere, world space.
        center: [f32; 3],
        /// Radius in rig units, above 0 and at most 1e6.
        radius: f32,
        /// Emitted radiance, linear RGB, each channel >= 0.
        radiance: [f32; 3],
    },
}

fn default_sun_size() -> f32 {
    0.53
}

impl From<&LightSpec> for raytracer::Light {
    /// The renderer's light; a sun's direction is normalised.
    fn from(l: &LightSpec) -> Self {
        match *l {
            LightSpec::Rect { center, u, v, radiance } => Self::Rect {
                center: Vec3::from(center),
                u: Vec3::from(u),
                v: Vec3::from(v),
                radiance: Vec3::from(radiance),
            },
            LightSpec::Point { position, intensity } => {
                Self::Point { position: Vec3::from(position), intensity: Vec3::from(intensity) }
            }
            LightSpec::Sun { direction, irradiance, angular_diameter_deg } => Self::Sun {
                direction: Vec3::from(direction).normalize(),
                irradiance: Vec3::from(irradiance),
                angular_diameter_deg,
            },
            LightSpec::Sphere { center, radius, radiance } => {
                Self::Sphere { center: Vec3::from(center), radius, radiance: Vec3::from(radiance) }
            }
        }
    }
}

/// A ground plane; at the lowest point the rig reaches over the job's frames unless
/// `height` is given.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct GroundSpec {
    /// Height (y) of the plane in world space; `null` (the default) puts it at the lowest
    /// point the rig reaches over the job's frames.
    pub height: Option<f32>,
    /// Diffuse reflectance of the ground, linear RGB in [0, 1]. Default `[0.5, 0.5, 0.5]`.
    pub albedo: [f32; 3],
}

impl Default for GroundSpec {
    fn default() -> Self {
        GroundSpec { height: None, albedo: [0.5, 0.5, 0.5] }
    }
}
