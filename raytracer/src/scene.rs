//! The scene description handed to the renderer: world-space geometry, materials, lights,
//! a camera. Everything is y-up, right-handed, in the units of the rig (metres by convention).

use glam::Vec3;

/// One triangle mesh in world space, as produced by skinning (or a static mesh).
#[derive(Debug, Clone, Default)]
pub struct TriangleMesh {
    /// Name shown in errors and reports.
    pub name: String,
    /// World-space vertex positions.
    pub positions: Vec<Vec3>,
    /// Optional world-space vertex normals (same length as `positions`); when absent the
    /// geometric normal is used for shading.
    pub normals: Option<Vec<Vec3>>,
    /// Triangles as indices into `positions`.
    pub indices: Vec<[u32; 3]>,
    /// Index into [`Scene::materials`].
    pub material: u32,
    /// Named per-triangle values (deformation-check masks such as `check.intersection`);
    /// the film gets one channel per name found in any mesh, read at the pixel-centre hit.
    pub face_channels: Vec<FaceChannel>,
}

/// One named value per triangle of a mesh (`values[i]` belongs to `indices[i]`).
///
/// Channel names become EXR channel names, so they must be non-empty and differ from the
/// built-in channels (`R`, `G`, `B`, `A`, `Z`, `N.*`, `albedo.*`, `id.*`).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FaceChannel {
    pub name: String,
    /// One finite value per triangle of the mesh.
    pub values: Vec<f32>,
}

/// Surface materials.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Material {
    /// Lambertian reflector with the given albedo (each channel in [0, 1]).
    Diffuse { albedo: Vec3 },
    /// glTF 2.0 metallic-roughness: Lambertian base under a GGX specular layer (see the
    /// `ggx` module). `base_color` (linear, in [0, 1]), `metallic` and `roughness` in [0, 1].
    MetallicRoughness { base_color: Vec3, metallic: f32, roughness: f32 },
}

/// Light sources.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Light {
    /// One-sided rectangle: the points `center + s*u + t*v` for s, t in [-1/2, 1/2],
    /// emitting `radiance` toward `normalize(u x v)`.
    Rect { center: Vec3, u: Vec3, v: Vec3, radiance: Vec3 },
    /// Isotropic point light; `intensity` in W/sr per channel.
    Point { position: Vec3, intensity: Vec3 },
    /// Distant light arriving *along* `direction` (pointing from the sun toward the scene),
    /// with `irradiance` on a surface facing it, over a cone of `angular_diameter_deg`.
    Sun { direction: Vec3, irradiance: Vec3, angular_diameter_deg: f32 },
}

/// An infinite horizontal ground plane at `y = height`, lit from above.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroundPlane {
    pub height: f32,
    pub albedo: Vec3,
}

/// Radiance arriving from infinitely far away when a ray escapes the scene.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Environment {
    Constant(Vec3),
}

impl Default for Environment {
    /// Black: nothing arrives from outside the scene.
    fn default() -> Self {
        Environment::Constant(Vec3::ZERO)
    }
}

/// A pinhole perspective camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    pub from: Vec3,
    pub to: Vec3,
    pub up: Vec3,
    /// Full vertical field of view in degrees.
    pub fov_y_deg: f32,
}

/// Everything that is rendered.
#[derive(Debug, Clone, Default)]
pub struct Scene {
    pub meshes: Vec<TriangleMesh>,
    pub materials: Vec<Material>,
    pub lights: Vec<Light>,
    pub ground: Option<GroundPlane>,
    pub environment: Environment,
}
