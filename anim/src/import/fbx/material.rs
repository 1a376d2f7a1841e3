//! FBX materials as kinetrace's metallic-roughness materials, through ufbx's PBR mapping
//! (`material.pbr`, which ufbx fills from Phong/Lambert, Autodesk Standard Surface, Arnold
//! and Blender's Principled BSDF export alike): base colour (factor times colour, and its
//! texture; a texture replaces the colour it is connected to, as in FBX's own shading
//! model), metalness, roughness, normal map, emission colour times factor (and its
//! texture), double-sidedness is not in FBX (false).
//!
//! Textures are embedded (`content`, counted against the sandbox's byte budget) or external
//! files read through the sandbox from the FBX's folder: the relative file name the file
//! stores, else the bare file name next to the FBX (exporters store absolute paths of the
//! author's machine). A texture that cannot be found or decoded is left out with a warning,
//! as DCC tools do; a path that leaves the folder is never read.

use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;

use crate::error::Result;
use crate::import::Sandbox;
use crate::import::uri::escape_reason;
use crate::material::{MaterialLibrary, MeshMaterial, RigTexture, TextureImage, TextureRef, TextureSampler, WrapMode};

/// The library, and the library index of each ufbx material (by `typed_id`).
pub(crate) fn read_materials(
    scene: &ufbx::Scene,
    resources: Option<(&Sandbox, &Path)>,
    warnings: &mut Vec<String>,
) -> Result<(MaterialLibrary, HashMap<usize, usize>)> {
    let mut lib = MaterialLibrary::default();
    let mut index_of = HashMap::new();
    let mut texture_of: HashMap<usize, Option<usize>> = HashMap::new();
    for m in scene.materials.iter() {
        let pbr = &m.pbr;
        let mut tex = |map: &ufbx::MaterialMap, what: &str| -> Result<Option<TextureRef>> {
            let Some(t) = map.texture.as_ref().filter(|_| map.texture_enabled || map.texture.is_some()) else {
                return Ok(None);
            };
            let id = t.element.typed_id as usize;
            if let Some(&k) = texture_of.get(&id) {
                return Ok(k.map(|texture| TextureRef { texture, tex_coord: 0 }));
            }
            let k = match read_texture(t, resources)? {
                Ok(image) => {
                    lib.images.push(image);
                    let wrap = |w: ufbx::WrapMode| match w {
                        ufbx::WrapMode::Clamp => WrapMode::ClampToEdge,
                        _ => WrapMode::Repeat,
                    };
                    lib.textures.push(RigTexture {
                        image: lib.images.len() - 1,
                        sampler: TextureSampler {
                            wrap_s: wrap(t.wrap_u),
                            wrap_t: wrap(t.wrap_v),
                            ..Default::default()
                        },
                    });
                    Some(lib.textures.len() - 1)
                }
                Err(why) => {
                    warnings.push(format!(
                        "material '{}' {what} texture '{}': {why}; left out",
                        m.element.name, t.element.name
                    ));
                    None
                }
            };
            texture_of.insert(id, k);
            Ok(k.map(|texture| TextureRef { texture, tex_coord: 0 }))
        };
        let base_color_texture = tex(&pbr.base_color, "base colour")?;
        let normal = if pbr.normal_map.texture.is_some() { &pbr.normal_map } else { &m.fbx.normal_map };
        let normal_texture = tex(normal, "normal")?;
        let emissive_texture = tex(&pbr.emission_color, "emission")?;
        // A texture connected to a colour replaces it (FBX, unlike glTF, does not multiply
        // the two); the factor still scales it. A texture left out leaves the colour.
        let white = ufbx::Vec4 { x: 1.0, y: 1.0, z: 1.0, w: 1.0 };
        let c = if base_color_texture.is_some() { white } else { pbr.base_color.value_vec4 };
        let f = if pbr.base_factor.has_value { pbr.base_factor.value_vec4.x } else { 1.0 };
        let e = if emissive_texture.is_some() { white } else { pbr.emission_color.value_vec4 };
        let ef = if pbr.emission_factor.has_value { pbr.emission_factor.value_vec4.x } else { 1.0 };
        let unit = |x: f64| if x.is_finite() { x.clamp(0.0, 1.0) as f32 } else { 0.0 };
        let material = MeshMaterial {
            name: Some(m.element.name.to_string()),
            base_color_factor: [unit(c.x * f), unit(c.y * f), unit(c.z * f), 1.0],
            base_color_texture,
            metallic_factor: if pbr.metalness.has_value { unit(pbr.metalness.value_vec4.x) } else { 0.0 },
            roughness_factor: if pbr.roughness.has_value { unit(pbr.roughness.value_vec4.x) } else { 0.5 },
            metallic_roughness_texture: None,
            normal_texture,
            normal_scale: 1.0,
            emissive_factor: [unit(e.x * ef), unit(e.y * ef), unit(e.z * ef)],
            emissive_strength: 1.0,
            emissive_texture,
            double_sided: false,
        };
        index_of.insert(m.element.typed_id as usize, lib.materials.len());
        lib.materials.push(material);
    }
    Ok((lib, index_of))
}

/// The files the textures of `scene` would be read from, relative to the FBX's folder, in
/// the order the importer tries them (the stored relative name, then the bare file name);
/// embedded textures and names that would leave the folder are not listed.
pub(crate) fn external_texture_files(scene: &ufbx::Scene) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for t in scene.textures.iter().filter(|t| t.content.is_empty()) {
        for c in candidates(t) {
            if escape_reason(&c).is_none() && !out.contains(&c) {
                out.push(c);
            }
        }
    }
    out
}

/// Where a texture's file may be, relative to the FBX's folder (see the module docs).
fn candidates(t: &ufbx::Texture) -> [String; 2] {
    let rel = t.relative_filename.replace('\\', "/");
    let file = t.filename.replace('\\', "/");
    [rel, file.rsplit('/').next().unwrap_or("").to_string()]
}

/// The decoded image of `t`; `Ok(Err(why))` for a texture to leave out with a warning,
/// `Err` when reading it would break the sandbox's budget.
fn read_texture(
    t: &ufbx::Texture,
    resources: Option<(&Sandbox, &Path)>,
) -> Result<std::result::Result<TextureImage, String>> {
    let name =
        if t.relative_filename.is_empty() { t.element.name.to_string() } else { t.relative_filename.to_string() };
    let bytes: Vec<u8> = if !t.content.is_empty() {
        if let Some((sandbox, _)) = resources {
            sandbox.spend(t.content.len() as u64, &format!("embedded texture '{name}'"))?;
        }
        t.content.to_vec()
    } else {
        let Some((sandbox, folder)) = resources else {
            return Ok(Err("is an external file, but the FBX has no folder to resolve it in".into()));
        };
        let Some(found) =
            candidates(t).iter().filter(|c| escape_reason(c).is_none()).map(|c| folder.join(c)).find(|p| p.is_file())
        else {
            return Ok(Err(format!("file '{}' is not in the FBX's folder", t.filename)));
        };
        match sandbox.read(&found) {
            Ok(b) => b,
            Err(e) if e.kind == crate::ErrorKind::InvalidValue && e.message.contains("over its limit") => {
                return Err(e);
            }
            Err(e) => return Ok(Err(e.message)),
        }
    };
    let decoded = match image::load_from_memory(&bytes) {
        Ok(d) => d.to_rgba8(),
        Err(e) => return Ok(Err(format!("cannot decode the image (PNG and JPEG are supported): {e}"))),
    };
    let (width, height) = decoded.dimensions();
    if width == 0 || height == 0 {
        return Ok(Err(format!("the image is {width}x{height} texels")));
    }
    Ok(Ok(TextureImage { name, width, height, rgba: Arc::from(decoded.into_raw()) }))
}
