//! Materials, textures and texture coordinates of small hand-written glTFs (JSON with base64
//! `data:` URIs), good and bad.

use std::path::Path;

use serde_json::{Value, json};

use super::*;
use crate::import::gltf::load_gltf_bytes;

/// A 2x2 RGBA PNG: red, green / blue, half-transparent white.
fn png() -> Vec<u8> {
    let texels: Vec<u8> = [[255, 0, 0, 255], [0, 255, 0, 255], [0, 0, 255, 255], [255, 255, 255, 128]].concat();
    let img = image::RgbaImage::from_raw(2, 2, texels).unwrap();
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png).unwrap();
    out.into_inner()
}

fn data_uri(mime: &str, bytes: &[u8]) -> String {
    format!("data:{mime};base64,{}", base64::encode(bytes))
}

/// One triangle: positions (36 bytes), float UVs (24 bytes), u8 normalized UVs (12 bytes,
/// stride 4), then the PNG. Material 0 has a base colour texture.
fn doc() -> Value {
    let mut buf = Vec::new();
    for p in [[0.0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]] {
        p.iter().for_each(|v| buf.extend(v.to_le_bytes()));
    }
    for t in [[0.0f32, 0.0], [1.0, 0.0], [0.0, 1.0]] {
        t.iter().for_each(|v| buf.extend(v.to_le_bytes()));
    }
    buf.extend([0u8, 0, 9, 9, 255, 0, 9, 9, 0, 51, 9, 9]);
    let png = png();
    let png_offset = buf.len();
    buf.extend(&png);
    json!({
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"name": "tri", "mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "TEXCOORD_0": 1}, "material": 0}]}],
        "buffers": [{"byteLength": buf.len(), "uri": data_uri("application/octet-stream", &buf)}],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": 36},
            {"buffer": 0, "byteOffset": 36, "byteLength": 24},
            {"buffer": 0, "byteOffset": 60, "byteLength": 12, "byteStride": 4},
            {"buffer": 0, "byteOffset": png_offset, "byteLength": png.len()}
        ],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
             "min": [0.0, 0.0, 0.0], "max": [1.0, 1.0, 0.0]},
            {"bufferView": 1, "componentType": 5126, "count": 3, "type": "VEC2"},
            {"bufferView": 2, "componentType": 5121, "normalized": true, "count": 3, "type": "VEC2"}
        ],
        "materials": [{
            "name": "skin",
            "pbrMetallicRoughness": {
                "baseColorFactor": [0.5, 0.25, 1.0, 1.0],
                "baseColorTexture": {"index": 0},
                "metallicFactor": 0.0,
                "roughnessFactor": 0.7
            },
            "emissiveFactor": [1.0, 0.5, 0.0],
            "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 3.0}},
            "doubleSided": true
        }],
        "extensionsUsed": ["KHR_materials_emissive_strength"],
        "textures": [{"source": 0, "sampler": 0}],
        "samplers": [{"wrapS": 33071, "wrapT": 33648, "magFilter": 9728}],
        "images": [{"uri": data_uri("image/png", &png)}]
    })
}

fn load(doc: &Value) -> crate::Result<crate::Rig> {
    load_gltf_bytes(doc.to_string().as_bytes(), None, Path::new("mat.gltf"))
}

fn expect_err(doc: &Value, needles: &[&str]) {
    let err = load(doc).unwrap_err().to_string();
    for n in needles {
        assert!(err.contains(n), "`{n}` missing in: {err}");
    }
}

#[test]
fn textured_material_and_uvs_load() {
    let rig = load(&doc()).unwrap();
    let mesh = &rig.meshes[0];
    assert_eq!(mesh.material, Some(0));
    assert_eq!(mesh.texcoords[0].as_deref(), Some(&[Vec2::ZERO, Vec2::X, Vec2::Y][..]));
    assert!(mesh.texcoords[1].is_none());
    assert_eq!(mesh.base_color, [0.5, 0.25, 1.0]);
    let lib = &rig.materials;
    let m = &lib.materials[0];
    assert_eq!(m.name.as_deref(), Some("skin"));
    assert_eq!(m.base_color_factor, [0.5, 0.25, 1.0, 1.0]);
    assert_eq!((m.metallic_factor, m.roughness_factor), (0.0, 0.7));
    assert_eq!(m.emissive_factor, [1.0, 0.5, 0.0]);
    assert_eq!(m.emissive_strength, 3.0);
    assert!(m.double_sided);
    assert_eq!(m.base_color_texture, Some(TextureRef { texture: 0, tex_coord: 0 }));
    assert_eq!(m.normal_texture, None);
    let sampler = TextureSampler {
        wrap_s: WrapMode::ClampToEdge,
        wrap_t: WrapMode::MirroredRepeat,
        mag_filter: MagFilter::Nearest,
    };
    assert_eq!(lib.textures, vec![RigTexture { image: 0, sampler }]);
    let img = &lib.images[0];
    assert_eq!((img.width, img.height), (2, 2));
    assert_eq!(&img.rgba[..8], &[255, 0, 0, 255, 0, 255, 0, 255]);
    assert_eq!(&img.rgba[12..], &[255, 255, 255, 128]);
}

#[test]
fn normalized_byte_uvs_buffer_view_images_and_defaults() {
    let mut d = doc();
    d["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_0"] = json!(2);
    // The same PNG from a buffer view (as in a .glb), used by two textures with one sampler
    // missing (defaults: repeat, linear): one image, two textures.
    d["images"][0] = json!({"bufferView": 3, "mimeType": "image/png"});
    d["textures"] = json!([{"source": 0, "sampler": 0}, {"source": 0}]);
    d["materials"][0]["normalTexture"] = json!({"index": 1, "scale": 0.5});
    d["materials"][0]["pbrMetallicRoughness"]["metallicRoughnessTexture"] = json!({"index": 0});
    let rig = load(&d).unwrap();
    let uv = rig.meshes[0].texcoords[0].as_ref().unwrap();
    assert_eq!(&uv[..2], &[Vec2::new(0.0, 0.0), Vec2::new(1.0, 0.0)]);
    assert!((uv[2] - Vec2::new(0.0, 0.2)).length() < 1e-6, "{}", uv[2]);
    let lib = &rig.materials;
    assert_eq!(lib.images.len(), 1);
    assert_eq!(lib.textures.len(), 2);
    assert_eq!(lib.textures[1].sampler, TextureSampler::default());
    assert_eq!(lib.materials[0].normal_scale, 0.5);
    assert_eq!(lib.materials[0].normal_texture, Some(TextureRef { texture: 1, tex_coord: 0 }));
    assert_eq!(lib.materials[0].metallic_roughness_texture, Some(TextureRef { texture: 0, tex_coord: 0 }));
    assert_eq!(&lib.images[0].rgba[..4], &[255, 0, 0, 255]);
    // Without a material: no material, the glTF default base colour, UVs still read.
    let mut d = doc();
    d["meshes"][0]["primitives"][0].as_object_mut().unwrap().remove("material");
    let rig = load(&d).unwrap();
    assert_eq!(rig.meshes[0].material, None);
    assert_eq!(rig.meshes[0].base_color, [1.0; 3]);
    assert!(rig.meshes[0].texcoords[0].is_some());
}

#[test]
fn texcoord_one_is_read_only_when_used() {
    let mut d = doc();
    d["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_1"] = json!(2);
    let rig = load(&d).unwrap();
    assert!(rig.meshes[0].texcoords[1].is_none());
    d["materials"][0]["emissiveTexture"] = json!({"index": 0, "texCoord": 1});
    let rig = load(&d).unwrap();
    let uv1 = rig.meshes[0].texcoords[1].as_ref().unwrap()[2];
    assert!((uv1 - Vec2::new(0.0, 0.2)).length() < 1e-6, "{uv1}");
    assert_eq!(rig.materials.materials[0].emissive_texture, Some(TextureRef { texture: 0, tex_coord: 1 }));
}

#[test]
fn bad_materials_name_the_field() {
    let set = |f: &dyn Fn(&mut Value)| {
        let mut d = doc();
        f(&mut d);
        d
    };
    expect_err(
        &set(&|d| d["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"]["index"] = json!(7)),
        &["materials[0].pbrMetallicRoughness.baseColorTexture.index"],
    );
    expect_err(&set(&|d| d["textures"][0]["source"] = json!(5)), &["textures[0].source"]);
    expect_err(&set(&|d| d["textures"][0]["sampler"] = json!(5)), &["textures[0].sampler"]);
    expect_err(&set(&|d| d["samplers"][0]["wrapS"] = json!(1234)), &["samplers[0].wrapS"]);
    expect_err(&set(&|d| d["meshes"][0]["primitives"][0]["material"] = json!(3)), &["material"]);
    expect_err(
        &set(&|d| d["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"]["texCoord"] = json!(2)),
        &["materials[0].pbrMetallicRoughness.baseColorTexture.texCoord", "only 0 and 1"],
    );
    expect_err(
        &set(&|d| d["materials"][0]["normalTexture"] = json!({"index": 0, "texCoord": 1})),
        &["mesh 0 primitive 0", "materials[0].normalTexture.texCoord is 1", "no TEXCOORD_1"],
    );
    expect_err(
        &set(&|d| d["materials"][0]["pbrMetallicRoughness"]["metallicFactor"] = json!(1.5)),
        &["materials[0].pbrMetallicRoughness.metallicFactor", "1.5 is not in [0, 1]"],
    );
    expect_err(
        &set(&|d| d["materials"][0]["emissiveFactor"] = json!([2.0, 0.0, 0.0])),
        &["materials[0].emissiveFactor"],
    );
    expect_err(
        &set(&|d| d["materials"][0]["extensions"]["KHR_materials_emissive_strength"]["emissiveStrength"] = json!(-1.0)),
        &["materials[0].extensions.KHR_materials_emissive_strength.emissiveStrength"],
    );
    expect_err(&set(&|d| d["accessors"][1]["type"] = json!("VEC3")), &["accessor 1", "TEXCOORD_n", "Vec3"]);
    expect_err(
        &set(&|d| {
            d["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_0"] = json!(2);
            d["accessors"][2]["normalized"] = json!(false);
        }),
        &["accessor 2", "must be normalized"],
    );
}

#[test]
fn bad_images_name_the_image_and_its_user() {
    let set = |f: &dyn Fn(&mut Value)| {
        let mut d = doc();
        f(&mut d);
        d
    };
    expect_err(
        &set(&|d| d["images"][0]["uri"] = json!(data_uri("image/png", b"not a png at all"))),
        &["images[0].uri", "cannot decode", "used by materials[0].pbrMetallicRoughness.baseColorTexture"],
    );
    expect_err(&set(&|d| d["images"][0]["uri"] = json!("data:image/png;base64,@@@")), &["images[0].uri", "base64"]);
    expect_err(&set(&|d| d["images"][0]["uri"] = json!("tex.png")), &["images[0].uri", "no folder"]);
    expect_err(&set(&|d| d["images"][0] = json!({"bufferView": 3})), &["images[0].mimeType", "required"]);
    expect_err(&set(&|d| d["images"][0] = json!({})), &["images[0]", "neither a uri nor a bufferView"]);
    expect_err(
        &set(&|d| d["images"][0]["uri"] = json!("http://example.com/a.png")),
        &["is a URL; a glTF may read only data URIs"],
    );
    // A buffer view past the end of its buffer.
    expect_err(
        &set(&|d| {
            d["images"][0] = json!({"bufferView": 3, "mimeType": "image/png"});
            let len = d["bufferViews"][3]["byteLength"].as_u64().unwrap();
            d["bufferViews"][3]["byteLength"] = json!(len + 100);
        }),
        &["images[0].bufferView", "runs past the end"],
    );
}

#[test]
fn external_image_files_resolve_next_to_the_gltf() {
    let dir = std::env::temp_dir().join(format!("kinetrace-anim-material-{}", std::process::id()));
    std::fs::create_dir_all(dir.join("tex dir")).unwrap();
    std::fs::write(dir.join("tex dir/skin.png"), png()).unwrap();
    let mut d = doc();
    d["images"][0]["uri"] = json!("tex%20dir/skin.png");
    let path = dir.join("rig.gltf");
    std::fs::write(&path, d.to_string()).unwrap();
    let rig = crate::import::gltf::load_gltf_rig(&path).unwrap();
    assert_eq!(rig.materials.images[0].name, "tex%20dir/skin.png");
    assert_eq!(&rig.materials.images[0].rgba[4..8], &[0, 255, 0, 255]);
    d["images"][0]["uri"] = json!("missing.png");
    std::fs::write(&path, d.to_string()).unwrap();
    let err = crate::import::gltf::load_gltf_rig(&path).unwrap_err().to_string();
    assert!(err.contains("rig.gltf") && err.contains("images[0].uri") && err.contains("missing.png"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}
