//! Materials of a rig as plain data: glTF 2.0 metallic-roughness factors (§3.9), textures
//! with their samplers, and decoded RGBA8 images. The crate stays independent of the
//! renderer; the jobs layer maps these to the renderer's materials. Importers fill them
//! (see `import::gltf::material`).

use std::sync::Arc;

/// What a texture coordinate outside `[0, 1]` maps to (glTF `sampler.wrapS`/`wrapT`).
///
/// The renderer has its twin, `raytracer::WrapMode`, on purpose: `anim` and `raytracer` know
/// nothing of each other (`tests/architecture.rs`), so the jobs core maps this one onto that
/// one in `jobs::scene::rig_textures`, with a `match` that stops compiling when either gains
/// a mode the other lacks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum WrapMode {
    /// Tile: the coordinate's fractional part is used (the glTF default).
    #[default]
    Repeat,
    /// Clamp the coordinate to `[0, 1]`, repeating the edge texel.
    ClampToEdge,
    /// Tile, flipping every other repetition.
    MirroredRepeat,
}

/// Magnification filter (glTF `sampler.magFilter`; bilinear when absent).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum MagFilter {
    /// The nearest texel.
    Nearest,
    /// Bilinear interpolation of the four nearest texels (the default).
    #[default]
    Linear,
}

/// A glTF sampler.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct TextureSampler {
    /// Wrap mode along u (glTF `wrapS`).
    pub wrap_s: WrapMode,
    /// Wrap mode along v (glTF `wrapT`).
    pub wrap_t: WrapMode,
    /// How the image is sampled when magnified.
    pub mag_filter: MagFilter,
}

/// A decoded image: `width * height` RGBA8 texels, row-major, top row first. The texels are
/// shared (`Arc`) so renderers can hold them without copying.
#[derive(Clone, PartialEq)]
pub struct TextureImage {
    /// The image's name, URI or index, for messages.
    pub name: String,
    /// Width in texels.
    pub width: u32,
    /// Height in texels.
    pub height: u32,
    /// `width * height * 4` bytes, RGBA8, row-major, top row first.
    pub rgba: Arc<[u8]>,
}

impl std::fmt::Debug for TextureImage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "TextureImage({:?}, {}x{})", self.name, self.width, self.height)
    }
}

/// A texture: an image of [`MaterialLibrary::images`] and how it is sampled.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RigTexture {
    /// Index into [`MaterialLibrary::images`].
    pub image: usize,
    /// How the image is sampled.
    pub sampler: TextureSampler,
}

/// A material's use of a texture: an index into [`MaterialLibrary::textures`] and the
/// texture coordinate set (0 or 1) it reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TextureRef {
    /// Index into [`MaterialLibrary::textures`].
    pub texture: usize,
    /// The texture coordinate set it reads (`TEXCOORD_0` or `TEXCOORD_1`).
    pub tex_coord: u32,
}

/// One glTF material; factors are linear, colours in [0, 1].
#[derive(Debug, Clone, PartialEq)]
pub struct MeshMaterial {
    /// The material's glTF `name`, if it has one.
    pub name: Option<String>,
    /// RGBA; alpha is kept but not rendered.
    pub base_color_factor: [f32; 4],
    /// Base colour texture (sRGB), multiplied by `base_color_factor`; None: factor only.
    pub base_color_texture: Option<TextureRef>,
    /// Metalness in [0, 1], 1 when absent.
    pub metallic_factor: f32,
    /// Perceptual roughness in [0, 1], 1 when absent.
    pub roughness_factor: f32,
    /// Metalness in the blue channel, roughness in green (glTF §3.9.2); scales the factors.
    pub metallic_roughness_texture: Option<TextureRef>,
    /// Tangent-space normal map; None: the interpolated shading normal is used.
    pub normal_texture: Option<TextureRef>,
    /// Scale of the normal map's x and y (glTF `normalTexture.scale`), 1 when absent.
    pub normal_scale: f32,
    /// Linear emitted radiance factor, black when absent.
    pub emissive_factor: [f32; 3],
    /// `KHR_materials_emissive_strength`, 1 when absent.
    pub emissive_strength: f32,
    /// Emissive texture (sRGB), multiplied by `emissive_factor`.
    pub emissive_texture: Option<TextureRef>,
    /// glTF `doubleSided` (false when absent): emission leaves both faces; the renderer reflects
    /// from both faces either way.
    pub double_sided: bool,
}

impl Default for MeshMaterial {
    /// The glTF defaults (§5.19, §5.20).
    fn default() -> Self {
        MeshMaterial {
            name: None,
            base_color_factor: [1.0; 4],
            base_color_texture: None,
            metallic_factor: 1.0,
            roughness_factor: 1.0,
            metallic_roughness_texture: None,
            normal_texture: None,
            normal_scale: 1.0,
            emissive_factor: [0.0; 3],
            emissive_strength: 1.0,
            emissive_texture: None,
            double_sided: false,
        }
    }
}

impl MeshMaterial {
    /// Every texture the material uses, with its glTF field path below `materials[i]`.
    pub fn texture_refs(&self) -> impl Iterator<Item = (&'static str, TextureRef)> {
        [
            ("pbrMetallicRoughness.baseColorTexture", self.base_color_texture),
            ("pbrMetallicRoughness.metallicRoughnessTexture", self.metallic_roughness_texture),
            ("normalTexture", self.normal_texture),
            ("emissiveTexture", self.emissive_texture),
        ]
        .into_iter()
        .filter_map(|(f, t)| t.map(|t| (f, t)))
    }
}

/// The materials of a rig with the textures and decoded images they use. Only textures and
/// images some material refers to are kept; indices are into these lists, not the file's.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MaterialLibrary {
    /// The rig's materials; meshes refer to them by index.
    pub materials: Vec<MeshMaterial>,
    /// Textures some material uses.
    pub textures: Vec<RigTexture>,
    /// Decoded images some texture uses.
    pub images: Vec<TextureImage>,
}
