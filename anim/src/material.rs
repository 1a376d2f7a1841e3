//! Materials of a rig as plain data: glTF 2.0 metallic-roughness factors (§3.9), textures
//! with their samplers, and decoded RGBA8 images. The crate stays independent of the
//! renderer; the jobs layer maps these to the renderer's materials. Importers fill them
//! (see `import::gltf::material`).

use std::sync::Arc;


/// What a texture coordinate outside `[0, 1]` maps to (glTF `sampler.wrapS`/`wrapT`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum WrapMode {
    #[default]
    Repeat,
    ClampToEdge,
    MirroredRepeat,
}

/// Magnification filter (glTF `sampler.magFilter`; bilinear when absent).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum MagFilter {
    Nearest,
    #[default]
    Linear,
}

/// A glTF sampler.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct TextureSampler {
    pub wrap_s: WrapMode,
    pub wrap_t: WrapMode,
    pub mag_filter: MagFilter,
}

/// A decoded image: `width * height` RGBA8 texels, row-major, top row first. The texels are
/// shared (`Arc`) so renderers can hold them without copying.
#[derive(Clone, PartialEq)]
pub struct TextureImage {
    /// The image's name, URI or index, for messages.
    pub name: String,
    pub width: u32,
    pub height: u32,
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
    pub image: usize,
    pub sampler: TextureSampler,
}

/// A material's use of a texture: an index into [`MaterialLibrary::textures`] and the
/// texture coordinate set (0 or 1) it reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TextureRef {
    pub texture: usize,
    pub tex_coord: u32,
}

/// One glTF material; factors are linear, colours in [0, 1].
#[derive(Debug, Clone, PartialEq)]
pub struct MeshMaterial {
    pub name: Option<String>,
    /// RGBA; alpha is kept but not rendered.
    pub base_color_factor: [f32; 4],
    pub base_color_texture: Option<TextureRef>,
    pub metallic_factor: f32,
    pub roughness_factor: f32,
    pub metallic_roughness_texture: Option<TextureRef>,
    pub normal_texture: Option<TextureRef>,
    pub normal_scale: f32,
    pub emissive_factor: [f32; 3],
    /// `KHR_materials_emissive_strength`, 1 when absent.
    pub emissive_strength: f32,
    pub emissive_texture: Option<TextureRef>,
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
    pub materials: Vec<MeshMaterial>,
    pub textures: Vec<RigTexture>,
    pub images: Vec<TextureImage>,
}

