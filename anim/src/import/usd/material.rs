//! `UsdPreviewSurface` materials as kinetrace materials.
//!
//! A mesh's material is the one `material:binding` resolves to (openusd's
//! `compute_bound_material`, ancestors and collection bindings included); its surface shader
//! must be a `UsdPreviewSurface`. What is read: `diffuseColor`, `emissiveColor`,
//! `metallic`, `roughness` as values or as a connected `UsdUVTexture` (its `inputs:file`,
//! `inputs:scale` as the factor, `inputs:wrapS`/`wrapT`), and `normal` as a texture. The
//! texture's `rgb` (diffuse, emissive, normal), `b` (metallic) and `g` (roughness) outputs
//! map onto the glTF-style channels kinetrace renders, so `metallic` and `roughness` read
//! from one texture only when it is the same image. Not read: `opacity`, `ior`, `clearcoat`,
//! `specularColor`, `displacement`, `occlusion`, texture transforms (`UsdTransform2d`).
//!
//! openusd 0.6.0 returns a texture's `inputs:file` as authored, not anchored to the layer
//! that authored it (a TODO in `schemas/shade/preview.rs`); here it is anchored to the
//! strongest layer of the attribute's property stack, as USD's asset path resolution does,
//! and read through the sandbox resolver (so a texture inside a `.usdz` is found there).

use std::collections::HashMap;
use std::sync::Arc;

use openusd::schemas::shade::MaterialBindingAPI;
use openusd::sdf::Value;
use openusd::usd::Stage;

use super::resolver::SandboxResolver;
use super::values::{number, usd_err};
use crate::error::{Error, Result};
use crate::material::{MaterialLibrary, MeshMaterial, RigTexture, TextureImage, TextureRef, TextureSampler, WrapMode};

/// The materials of a stage, read once each.
pub(crate) struct Materials<'a> {
    stage: &'a Stage,
    resolver: &'a SandboxResolver,
    /// Material prim path -> index in the library.
    index: HashMap<String, usize>,
    /// Image identifier -> index in the library.
    images: HashMap<String, usize>,
    pub(crate) library: MaterialLibrary,
}

/// A connected texture: where its file is and how it is sampled.
struct Texture {
    file: String,
    anchor: String,
    scale: Option<[f32; 4]>,
    sampler: TextureSampler,
}

impl<'a> Materials<'a> {
    pub(crate) fn new(stage: &'a Stage, resolver: &'a SandboxResolver) -> Materials<'a> {
        Materials {
            stage,
            resolver,
            index: HashMap::new(),
            images: HashMap::new(),
            library: MaterialLibrary::default(),
        }
    }

    /// The library index of the material bound to `mesh`, if it has a UsdPreviewSurface.
    pub(crate) fn bound(&mut self, mesh: &str, warnings: &mut Vec<String>) -> Result<Option<usize>> {
        let Some(api) = MaterialBindingAPI::get(self.stage, mesh).map_err(|e| usd_err(mesh, e))? else {
            return Ok(None);
        };
        let Some(material) =
            api.compute_bound_material("").map_err(|e| usd_err(&format!("{mesh}: material:binding"), e))?
        else {
            return Ok(None);
        };
        let key = material.as_str().to_string();
        if let Some(&i) = self.index.get(&key) {
            return Ok(Some(i));
        }
        let read = self.read(&key, warnings).map_err(|e| Error::new(format!("Material {key}: {}", e.message)))?;
        let Some(m) = read else { return Ok(None) };
        self.library.materials.push(m);
        let i = self.library.materials.len() - 1;
        self.index.insert(key, i);
        Ok(Some(i))
    }

    fn read(&mut self, material: &str, warnings: &mut Vec<String>) -> Result<Option<MeshMaterial>> {
        let surface = self.stage.attribute(format!("{material}.outputs:surface").as_str());
        let Some(source) = surface.connections().map_err(|e| usd_err("outputs:surface", e))?.into_iter().next() else {
            warnings.push(format!("Material {material} has no outputs:surface connection; default material used"));
            return Ok(None);
        };
        let shader = source.prim_path().as_str().to_string();
        let id = self.stage.attribute(format!("{shader}.info:id").as_str()).get::<Value>().ok().flatten();
        if id.as_ref().and_then(Value::as_str) != Some("UsdPreviewSurface") {
            warnings.push(format!(
                "Material {material}: the surface shader {shader} is not a UsdPreviewSurface; default material used"
            ));
            return Ok(None);
        }
        let mut m = MeshMaterial {
            name: material.rsplit('/').next().map(str::to_string),
            // UsdPreviewSurface's defaults: diffuseColor 0.18, metallic 0, roughness 0.5.
            base_color_factor: [0.18, 0.18, 0.18, 1.0],
            metallic_factor: 0.0,
            roughness_factor: 0.5,
            double_sided: true,
            ..MeshMaterial::default()
        };
        match self.input(&shader, "diffuseColor")? {
            Input::Value(v) => m.base_color_factor = [v[0], v[1], v[2], 1.0],
            Input::Texture(t) => {
                m.base_color_factor = t.scale.map_or([1.0; 4], |s| [s[0], s[1], s[2], 1.0]);
                m.base_color_texture = Some(self.texture(&t)?);
            }
            Input::Unset => {}
        }
        match self.input(&shader, "emissiveColor")? {
            Input::Value(v) => m.emissive_factor = [v[0], v[1], v[2]],
            Input::Texture(t) => {
                m.emissive_factor = t.scale.map_or([1.0; 3], |s| [s[0], s[1], s[2]]);
                m.emissive_texture = Some(self.texture(&t)?);
            }
            Input::Unset => {}
        }
        for (name, is_metal) in [("metallic", true), ("roughness", false)] {
            match self.input(&shader, name)? {
                Input::Value(v) if is_metal => m.metallic_factor = v[0],
                Input::Value(v) => m.roughness_factor = v[0],
                Input::Texture(t) => {
                    let r = self.texture(&t)?;
                    if m.metallic_roughness_texture.is_some_and(|o| o.texture != r.texture) {
                        warnings.push(format!(
                            "Material {material}: metallic and roughness come from different textures; only metallic's is used"
                        ));
                    } else {
                        m.metallic_roughness_texture = Some(r);
                    }
                    if is_metal { m.metallic_factor = 1.0 } else { m.roughness_factor = 1.0 }
                }
                Input::Unset => {}
            }
        }
        if let Input::Texture(t) = self.input(&shader, "normal")? {
            m.normal_texture = Some(self.texture(&t)?);
        }
        Ok(Some(m))
    }

    /// An input's value (up to four numbers) or the UsdUVTexture connected to it.
    fn input(&self, shader: &str, name: &str) -> Result<Input> {
        let attr = self.stage.attribute(format!("{shader}.inputs:{name}").as_str());
        let conns = attr.connections().map_err(|e| usd_err(&format!("{shader}.inputs:{name}"), e))?;
        if let Some(src) = conns.first() {
            let tex = src.prim_path().as_str().to_string();
            let id = self.stage.attribute(format!("{tex}.info:id").as_str()).get::<Value>().ok().flatten();
            if id.as_ref().and_then(Value::as_str) != Some("UsdUVTexture") {
                return Ok(Input::Unset);
            }
            let file_attr = self.stage.attribute(format!("{tex}.inputs:file").as_str());
            let file = match file_attr.get::<Value>().map_err(|e| usd_err(&format!("{tex}.inputs:file"), e))? {
                Some(Value::AssetPath(a)) => a.as_str().to_string(),
                Some(Value::String(s)) => s,
                _ => return Err(Error::new(format!("UsdUVTexture {tex} has no inputs:file asset"))),
            };
            let anchor = file_attr
                .property_stack()
                .map_err(|e| usd_err(&format!("{tex}.inputs:file"), e))?
                .into_iter()
                .next()
                .map(|(layer, _)| layer)
                .unwrap_or_default();
            let scale = match self.stage.attribute(format!("{tex}.inputs:scale").as_str()).get::<Value>().ok().flatten()
            {
                Some(Value::Vec4f(v)) => Some([v.x, v.y, v.z, v.w]),
                Some(Value::Vec4d(v)) => Some([v.x as f32, v.y as f32, v.z as f32, v.w as f32]),
                _ => None,
            };
            let wrap = |n: &str| -> WrapMode {
                let v = self.stage.attribute(format!("{tex}.inputs:{n}").as_str()).get::<Value>().ok().flatten();
                match v.as_ref().and_then(Value::as_str) {
                    Some("clamp") => WrapMode::ClampToEdge,
                    Some("mirror") => WrapMode::MirroredRepeat,
                    _ => WrapMode::Repeat,
                }
            };
            let sampler = TextureSampler { wrap_s: wrap("wrapS"), wrap_t: wrap("wrapT"), ..TextureSampler::default() };
            return Ok(Input::Texture(Texture { file, anchor, scale, sampler }));
        }
        Ok(match attr.get::<Value>().map_err(|e| usd_err(&format!("{shader}.inputs:{name}"), e))? {
            Some(Value::Vec3f(v)) => Input::Value([v.x, v.y, v.z]),
            Some(Value::Vec3d(v)) => Input::Value([v.x as f32, v.y as f32, v.z as f32]),
            Some(v) => match number(&v) {
                Some(x) => Input::Value([x as f32; 3]),
                None => Input::Unset,
            },
            None => Input::Unset,
        })
    }

    /// The library texture for a connected UsdUVTexture, its image decoded once.
    fn texture(&mut self, t: &Texture) -> Result<TextureRef> {
        let key = format!("{}|{}", t.anchor, t.file);
        let image = match self.images.get(&key) {
            Some(&i) => i,
            None => {
                let bytes = self.resolver.read_asset(&t.file, &t.anchor)?;
                let decoded = image::load_from_memory(&bytes).map_err(|e| {
                    Error::new(format!("texture '{}' cannot be decoded (PNG and JPEG are supported): {e}", t.file))
                })?;
                let rgba = decoded.to_rgba8();
                let (width, height) = rgba.dimensions();
                self.library.images.push(TextureImage {
                    name: t.file.clone(),
                    width,
                    height,
                    rgba: Arc::from(rgba.into_raw()),
                });
                let i = self.library.images.len() - 1;
                self.images.insert(key, i);
                i
            }
        };
        self.library.textures.push(RigTexture { image, sampler: t.sampler });
        Ok(TextureRef { texture: self.library.textures.len() - 1, tex_coord: 0 })
    }
}

enum Input {
    Unset,
    Value([f32; 3]),
    Texture(Texture),
}
