//! The scene description handed to the renderer: world-space geometry, materials, lights,
//! a camera. Everything is y-up, right-handed, in the units of the rig (metres by convention).

use glam::{Vec2, Vec3};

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
    /// The mesh does not move over the job (the caller promises bitwise-equal positions on
    /// every frame): its triangles go into a BVH built once and reused. A mesh flagged static
    /// that does move is still rendered correctly, at the cost of a rebuild.
    pub is_static: bool,
    /// Per vertex, the skeleton joint index of its dominant skinning influence (same length
    /// as `positions`); the film's `id.joint` AOV reads it at the pixel-centre hit.
    pub vertex_joints: Option<Vec<u32>>,
    /// Optional texture coordinates, set 0 (glTF `TEXCOORD_0`), one per vertex; `(0, 0)` is
    /// the top-left corner of a texture image. Textures of [`Material::Pbr`] read them.
    pub uvs: Option<Vec<Vec2>>,
    /// Optional texture coordinates, set 1 (glTF `TEXCOORD_1`), one per vertex.
    pub uvs1: Option<Vec<Vec2>>,
}

/// One named value per triangle of a mesh (`values[i]` belongs to `indices[i]`).
///
/// Channel names become EXR channel names, so they must be non-empty and differ from the
/// built-in channels (`R`, `G`, `B`, `A`, `Z`, `N.*`, `albedo.*`, `id.*`).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FaceChannel {
    /// The channel's name, also its EXR channel name (e.g. `check.intersection`).
    pub name: String,
    /// One finite value per triangle of the mesh.
    pub values: Vec<f32>,
}

/// Surface materials.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Material {
    /// Lambertian reflector with the given albedo (each channel in [0, 1]).
    Diffuse {
        /// Reflectance per channel, linear, in [0, 1].
        albedo: Vec3,
    },
    /// glTF 2.0 metallic-roughness: Lambertian base under a GGX specular layer (see the
    /// `ggx` module). `base_color` (linear, in [0, 1]), `metallic` and `roughness` in [0, 1].
    MetallicRoughness {
        /// Linear base colour, each channel in [0, 1]: the diffuse albedo of a dielectric,
        /// the specular colour of a metal.
        base_color: Vec3,
        /// 0 for a dielectric, 1 for a metal, blended linearly in between.
        metallic: f32,
        /// Perceptual roughness in [0, 1]; the GGX `alpha` is its square.
        roughness: f32,
    },
    /// glTF 2.0 metallic-roughness with textures, a normal map and emission (see
    /// [`PbrMaterial`]); resolved at each hit into the BSDF of `MetallicRoughness`.
    Pbr(PbrMaterial),
}

/// A texture used by a material: an index into [`Scene::textures`] and the texture
/// coordinate set it reads (0: [`TriangleMesh::uvs`], 1: [`TriangleMesh::uvs1`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TextureRef {
    /// Index into [`Scene::textures`].
    pub texture: u32,
    /// Texture coordinate set: 0 for [`TriangleMesh::uvs`], 1 for [`TriangleMesh::uvs1`].
    pub texcoord: u8,
}

/// glTF 2.0 metallic-roughness material (glTF 2.0 §3.9). Factors are linear; textures
/// multiply them: base colour by the sRGB-decoded RGB of `base_color_texture`, metallic by the
/// B and roughness by the G channel of `metallic_roughness_texture` (linear), emission by the
/// sRGB-decoded `emissive_texture`. `normal_texture` is a tangent-space normal map whose
/// decoded XY are scaled by `normal_scale`. A mesh triangle whose emission is non-zero is a
/// light (sampled by next-event estimation); it emits from its front face (counter-clockwise
/// winding) only, from both faces when `double_sided`. Reflection is two-sided either way.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PbrMaterial {
    /// Linear base colour factor, each channel in [0, 1].
    pub base_color: Vec3,
    /// Multiplies `base_color` by its sRGB-decoded RGB; None: the factor alone.
    pub base_color_texture: Option<TextureRef>,
    /// In [0, 1].
    pub metallic: f32,
    /// In [0, 1].
    pub roughness: f32,
    /// Multiplies `metallic` by its B and `roughness` by its G channel (linear); None: the factors
    /// alone.
    pub metallic_roughness_texture: Option<TextureRef>,
    /// Tangent-space normal map; None: the interpolated shading normal is used.
    pub normal_texture: Option<TextureRef>,
    /// glTF `normalTexture.scale`: multiplies the X and Y of the decoded normal.
    pub normal_scale: f32,
    /// Emitted radiance (linear, finite, >= 0): glTF `emissiveFactor` times
    /// `KHR_materials_emissive_strength`.
    pub emission: Vec3,
    /// Multiplies `emission` by its sRGB-decoded RGB; None: `emission` alone.
    pub emissive_texture: Option<TextureRef>,
    /// Emit from both faces, not only the front (counter-clockwise) one; reflection is two-sided
    /// either way.
    pub double_sided: bool,
}

impl Default for PbrMaterial {
    /// glTF's defaults: white, fully metallic, fully rough, no emission, one-sided.
    fn default() -> Self {
        Self {
            base_color: Vec3::ONE,
            base_color_texture: None,
            metallic: 1.0,
            roughness: 1.0,
            metallic_roughness_texture: None,
            normal_texture: None,
            normal_scale: 1.0,
            emission: Vec3::ZERO,
            emissive_texture: None,
            double_sided: false,
        }
    }
}

/// Light sources.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Light {
    /// One-sided rectangle: the points `center + s*u + t*v` for s, t in [-1/2, 1/2],
    /// emitting `radiance` toward `normalize(u x v)`.
    Rect {
        /// Centre of the rectangle, world space.
        center: Vec3,
        /// Full edge vector along one side.
        u: Vec3,
        /// Full edge vector along the other side (need not be perpendicular to `u`).
        v: Vec3,
        /// Emitted radiance per channel, linear, >= 0.
        radiance: Vec3,
    },
    /// Isotropic point light; `intensity` in W/sr per channel.
    Point {
        /// Position, world space.
        position: Vec3,
        /// Radiant intensity per channel, W/sr.
        intensity: Vec3,
    },
    /// Distant light arriving *along* `direction` (pointing from the sun toward the scene),
    /// with `irradiance` on a surface facing it, over a cone of `angular_diameter_deg`.
    Sun {
        /// Direction the light travels, from the sun toward the scene (need not be unit).
        direction: Vec3,
        /// Irradiance per channel on a surface facing the sun, W/m^2.
        irradiance: Vec3,
        /// Full apparent diameter of the sun's disk in degrees, in [0, 180); 0 is a hard,
        /// delta light (the real sun is about 0.53).
        angular_diameter_deg: f32,
    },
    /// Sphere emitting `radiance` uniformly outward from every point of its surface (black
    /// from inside); opaque, so it also blocks light from behind it.
    Sphere {
        /// Centre, world space.
        center: Vec3,
        /// Radius, scene units, > 0.
        radius: f32,
        /// Emitted radiance per channel, linear, >= 0.
        radiance: Vec3,
    },
}

/// An infinite horizontal ground plane at `y = height`, lit from above.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroundPlane {
    /// Height of the plane on the y axis (scene units).
    pub height: f32,
    /// Lambertian albedo, each channel in [0, 1].
    pub albedo: Vec3,
}

/// Radiance arriving from infinitely far away when a ray escapes the scene.
#[derive(Debug, Clone, PartialEq)]
pub enum Environment {
    /// The same radiance from every direction (reached by BSDF-sampled rays only).
    Constant(Vec3),
    /// An equirectangular image, importance-sampled by next-event estimation (see
    /// [`EnvironmentMap`](crate::EnvironmentMap) for the direction convention). Cheap to
    /// clone.
    Map(crate::EnvironmentMap),
}

impl Default for Environment {
    /// Black: nothing arrives from outside the scene.
    fn default() -> Self {
        Environment::Constant(Vec3::ZERO)
    }
}

/// A perspective camera: a pinhole, or a thin lens when `depth_of_field` is set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Camera position, world space.
    pub from: Vec3,
    /// The point the camera looks at (the view direction is `to - from`).
    pub to: Vec3,
    /// Up hint, world space; need not be perpendicular to the view direction, only not parallel.
    pub up: Vec3,
    /// Full vertical field of view in degrees.
    pub fov_y_deg: f32,
    /// Thin-lens depth of field; `None` is a pinhole (everything sharp).
    pub depth_of_field: Option<DepthOfField>,
}

impl Camera {
    /// A pinhole camera at `from` looking at `to`.
    pub fn look_at(from: Vec3, to: Vec3, up: Vec3, fov_y_deg: f32) -> Self {
        Self { from, to, up, fov_y_deg, depth_of_field: None }
    }
}

/// Thin-lens depth of field (pbrt-v4 §5.2.3): rays leave a disk of `aperture_radius` around
/// the camera position and converge on the plane of focus, `focus_distance` in front of the
/// camera along the view direction. Units are the scene's (metres by convention).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DepthOfField {
    /// Lens radius, `>= 0`; 0 renders exactly like a pinhole.
    pub aperture_radius: f32,
    /// Distance from the lens to the plane of focus along the view direction, `> 0`.
    pub focus_distance: f32,
}

/// Everything that is rendered.
#[derive(Debug, Clone, Default)]
pub struct Scene {
    /// The triangle meshes, world space.
    pub meshes: Vec<TriangleMesh>,
    /// Materials that [`TriangleMesh::material`] refers to.
    pub materials: Vec<Material>,
    /// Light sources, sampled by next-event estimation (emissive triangles are lights too).
    pub lights: Vec<Light>,
    /// The ground plane; None: no ground, and rays that miss the meshes reach the environment.
    pub ground: Option<GroundPlane>,
    /// Radiance from outside the scene (default black).
    pub environment: Environment,
    /// Textures that [`Material::Pbr`] materials refer to ([`TextureRef::texture`]). Cheap to
    /// clone: the texels are shared.
    pub textures: Vec<crate::texture::Texture>,
}
