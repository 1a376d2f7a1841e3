//! glTF 2.0 metallic-roughness materials (glTF 2.0 §3.9) of a rig's primitives: factors,
//! textures with their samplers, decoded images, and each primitive's texture coordinates.
//!
//! The types are plain data so the crate stays independent of the renderer; the jobs layer
//! maps them to the renderer's materials. Images (PNG or JPEG, from `data:` URIs, files next to
//! the glTF, read through the job's sandbox, or buffer views of a `.glb`) are decoded once per rig into RGBA8.
//!
//! What is read per material: `pbrMetallicRoughness.baseColorFactor` (alpha ignored: the
//! renderer has no transparency), `baseColorTexture`, `metallicFactor`, `roughnessFactor`,
//! `metallicRoughnessTexture` (B = metalness, G = roughness), `normalTexture` (+ `scale`),
//! `emissiveFactor`, `emissiveTexture`, `KHR_materials_emissive_strength.emissiveStrength`
//! and `doubleSided`. Samplers: `wrapS`/`wrapT` and `magFilter` (no mipmaps, so `minFilter`
//! is not used). Not read: `occlusionTexture` (a path tracer computes occlusion),
//! `alphaMode`/`alphaCutoff`, TANGENT attributes (normal maps use a per-triangle frame from the
//! texture coordinates), other extensions.
//!
//! Everything is checked before the `gltf` crate can trip over it (`Image::source` unwraps a
//! missing `uri`/`mimeType`; buffer views are sliced unchecked by its importer), and errors name
//! the field, e.g. `materials[2].pbrMetallicRoughness.baseColorTexture.texCoord`.

use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;

use glam::Vec2;
use gltf::accessor::{DataType, Dimensions};

use super::{Expect, check_accessor};
use crate::error::{Error, ErrorKind, Result};
use crate::import::Sandbox;
use crate::material::{
    MagFilter, MaterialLibrary, MeshMaterial, RigTexture, TextureImage, TextureRef, TextureSampler, WrapMode,
};
use crate::mesh::SkinnedMesh;

/// Reads every material of `doc` and decodes the images they use. External image files are
/// read through `resources` (the sandbox and the glTF's folder), as buffers are.
pub(crate) fn load_materials(
    doc: &gltf::Document,
    buffers: &[gltf::buffer::Data],
    resources: Option<(&Sandbox, &Path)>,
) -> Result<MaterialLibrary> {
    let mut lib = MaterialLibrary::default();
    let mut texture_of: HashMap<usize, usize> = HashMap::new();
    let mut image_of: HashMap<usize, usize> = HashMap::new();
    for m in doc.materials() {
        let Some(mi) = m.index() else { continue };
        let at = |f: &str| format!("materials[{mi}].{f}");
        let pbr = m.pbr_metallic_roughness();
        let mut tex = |info: Option<(gltf::Texture, u32)>, field: &str| -> Result<Option<TextureRef>> {
            let Some((t, tex_coord)) = info else { return Ok(None) };
            if tex_coord > 1 {
                return Err(Error::field(
                    at(&format!("{field}.texCoord")),
                    format!("texture coordinate set {tex_coord} is not supported (only 0 and 1)"),
                )
                .kind(ErrorKind::Unsupported));
            }
            let texture = match texture_of.get(&t.index()) {
                Some(&k) => k,
                None => {
                    let src = t.source();
                    let image = match image_of.get(&src.index()) {
                        Some(&k) => k,
                        None => {
                            let img = decode_image(doc, &src, buffers, resources)
                                .map_err(|e| e.with_note(&format!("used by {}", at(field))))?;
                            lib.images.push(img);
                            image_of.insert(src.index(), lib.images.len() - 1);
                            lib.images.len() - 1
                        }
                    };
                    lib.textures.push(RigTexture { image, sampler: sampler(&t.sampler()) });
                    texture_of.insert(t.index(), lib.textures.len() - 1);
                    lib.textures.len() - 1
                }
            };
            Ok(Some(TextureRef { texture, tex_coord }))
        };
        let base_color_texture = tex(
            pbr.base_color_texture().map(|i| (i.texture(), i.tex_coord())),
            "pbrMetallicRoughness.baseColorTexture",
        )?;
        let metallic_roughness_texture = tex(
            pbr.metallic_roughness_texture().map(|i| (i.texture(), i.tex_coord())),
            "pbrMetallicRoughness.metallicRoughnessTexture",
        )?;
        let normal = m.normal_texture();
        let normal_texture = tex(normal.as_ref().map(|n| (n.texture(), n.tex_coord())), "normalTexture")?;
        let emissive_texture = tex(m.emissive_texture().map(|i| (i.texture(), i.tex_coord())), "emissiveTexture")?;
        let unit = |v: f32, f: &str| -> Result<()> {
            if (0.0..=1.0).contains(&v) { Ok(()) } else { Err(Error::field(at(f), format!("{v} is not in [0, 1]"))) }
        };
        let base_color_factor = pbr.base_color_factor();
        for v in base_color_factor {
            unit(v, "pbrMetallicRoughness.baseColorFactor")?;
        }
        unit(pbr.metallic_factor(), "pbrMetallicRoughness.metallicFactor")?;
        unit(pbr.roughness_factor(), "pbrMetallicRoughness.roughnessFactor")?;
        let emissive_factor = m.emissive_factor();
        for v in emissive_factor {
            unit(v, "emissiveFactor")?;
        }
        let emissive_strength = m.emissive_strength().unwrap_or(1.0);
        if !(emissive_strength.is_finite() && emissive_strength >= 0.0) {
            return Err(Error::field(
                at("extensions.KHR_materials_emissive_strength.emissiveStrength"),
                format!("{emissive_strength} must be finite and >= 0"),
            ));
        }
        let normal_scale = normal.as_ref().map_or(1.0, |n| n.scale());
        if !normal_scale.is_finite() {
            return Err(Error::field(at("normalTexture.scale"), format!("{normal_scale} is not finite")));
        }
        lib.materials.push(MeshMaterial {
            name: m.name().map(str::to_string),
            base_color_factor,
            base_color_texture,
            metallic_factor: pbr.metallic_factor(),
            roughness_factor: pbr.roughness_factor(),
            metallic_roughness_texture,
            normal_texture,
            normal_scale,
            emissive_factor,
            emissive_strength,
            emissive_texture,
            double_sided: m.double_sided(),
        });
    }
    Ok(lib)
}

fn sampler(s: &gltf::texture::Sampler) -> TextureSampler {
    use gltf::texture::{MagFilter as G, WrappingMode as W};
    let wrap = |w: W| match w {
        W::Repeat => WrapMode::Repeat,
        W::ClampToEdge => WrapMode::ClampToEdge,
        W::MirroredRepeat => WrapMode::MirroredRepeat,
    };
    let mag_filter = match s.mag_filter() {
        Some(G::Nearest) => MagFilter::Nearest,
        Some(G::Linear) | None => MagFilter::Linear,
    };
    TextureSampler { wrap_s: wrap(s.wrap_s()), wrap_t: wrap(s.wrap_t()), mag_filter }
}

impl Error {
    /// Appends `(note)` to the message.
    fn with_note(mut self, note: &str) -> Self {
        self.message = format!("{} ({note})", self.message);
        self
    }
}

/// The encoded bytes of image `img`, then decoded to RGBA8.
fn decode_image(
    doc: &gltf::Document,
    img: &gltf::Image,
    buffers: &[gltf::buffer::Data],
    resources: Option<(&Sandbox, &Path)>,
) -> Result<TextureImage> {
    let i = img.index();
    let json = &doc.as_json().images[i];
    let field = |f: &str| format!("images[{i}].{f}");
    // `Image::source` unwraps `mimeType` with a buffer view and `uri` without one.
    match (&json.buffer_view, &json.uri) {
        (Some(_), _) if json.mime_type.is_none() => {
            return Err(Error::field(field("mimeType"), "is required when the image is in a buffer view"));
        }
        (None, None) => return Err(Error::field(format!("images[{i}]"), "has neither a uri nor a bufferView")),
        _ => {}
    }
    let (bytes, name, from): (std::borrow::Cow<[u8]>, String, String) = match img.source() {
        gltf::image::Source::View { view, .. } => {
            let data = buffers.get(view.buffer().index()).map_or(&[][..], |d| &d.0[..]);
            let range = view.offset()..view.offset().saturating_add(view.length());
            let bytes = data.get(range).ok_or_else(|| {
                Error::field(
                    field("bufferView"),
                    format!("buffer view {} runs past the end of its buffer ({} bytes)", view.index(), data.len()),
                )
            })?;
            (bytes.into(), img.name().map_or_else(|| format!("image {i}"), str::to_string), field("bufferView"))
        }
        gltf::image::Source::Uri { uri, .. } => {
            let no_folder = Sandbox::empty();
            let (sandbox, folder) = resources.unwrap_or((&no_folder, Path::new("")));
            let bytes = sandbox.read_uri(folder, uri).map_err(|e| e.under(field("uri")))?;
            let shown = if uri.starts_with("data:") { format!("image {i} (data URI)") } else { uri.to_string() };
            (bytes.into(), img.name().map_or(shown, str::to_string), field("uri"))
        }
    };
    let decoded = image::load_from_memory(&bytes).map_err(|e| {
        Error::field(from.clone(), format!("cannot decode the image (PNG and JPEG are supported): {e}"))
    })?;
    let rgba = decoded.to_rgba8();
    let (width, height) = rgba.dimensions();
    if width == 0 || height == 0 {
        return Err(Error::field(from, format!("the image is {width}x{height} texels")));
    }
    Ok(TextureImage { name, width, height, rgba: Arc::from(rgba.into_raw()) })
}

const TEXCOORD: Expect = Expect {
    what: "TEXCOORD_n",
    types: &[DataType::F32, DataType::U8, DataType::U16],
    dims: &[Dimensions::Vec2],
    normalized_ints: Some(true),
};

/// Gives `mesh` the material of `prim` and its texture coordinates: `TEXCOORD_0` when present,
/// `TEXCOORD_1` when the material reads it. Fails when the material reads a set the primitive
/// does not have.
pub(crate) fn attach_material(
    mesh: &mut SkinnedMesh,
    prim: &gltf::Primitive,
    buffers: &[gltf::buffer::Data],
    lib: &MaterialLibrary,
) -> Result<()> {
    let get = |b: gltf::Buffer| buffers.get(b.index()).map(|d| &d.0[..]);
    let material_index = prim.material().index();
    let material = material_index.and_then(|i| lib.materials.get(i));
    let n = mesh.positions.len();
    for set in 0..2u32 {
        let used = material.into_iter().flat_map(|m| m.texture_refs()).find(|(_, t)| t.tex_coord == set);
        let Some(acc) = prim.get(&gltf::Semantic::TexCoords(set)) else {
            if let Some((field, _)) = used {
                return Err(Error::new(format!(
                    "materials[{}].{field}.texCoord is {set}, but the primitive has no TEXCOORD_{set}",
                    material_index.unwrap_or(0)
                )));
            }
            continue;
        };
        if set == 1 && used.is_none() {
            continue;
        }
        check_accessor(&acc, &TEXCOORD, buffers)?;
        let uv: Vec<Vec2> = prim
            .reader(get)
            .read_tex_coords(set)
            .ok_or_else(|| Error::new(format!("cannot read TEXCOORD_{set}")))?
            .into_f32()
            .map(Vec2::from)
            .collect();
        if uv.len() != n {
            return Err(Error::new(format!("has {} TEXCOORD_{set} values for {n} positions", uv.len())));
        }
        if let Some(v) = uv.iter().position(|t| !t.is_finite()) {
            return Err(Error::new(format!("vertex {v} has a non-finite TEXCOORD_{set}")));
        }
        mesh.texcoords[set as usize] = Some(uv);
    }
    mesh.material = material.and(material_index);
    Ok(())
}

#[cfg(test)]
#[path = "material_tests.rs"]
mod tests;
