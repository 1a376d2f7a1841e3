//! glTF materials end to end: a textured glTF asset goes through the rig loader, the jobs
//! scene and the renderer, and the albedo AOV must show its base colour texture. Each mesh
//! pixel is checked against an independent reconstruction: the pixel-centre ray is
//! intersected with the skinned triangles here (brute force), the hit's texture coordinates
//! interpolated from the rig's TEXCOORD_0, and the decoded image sampled bilinearly after
//! sRGB decoding (glTF 2.0 §3.9.2), times the base colour factor.
//!
//! Assets: `$KINETRACE_ASSETS`, else `<CARGO_MANIFEST_DIR>/../../shared/assets`. Without them
//! the tests print where they looked and pass, unless `$CI` is set, where they fail.

use std::path::PathBuf;

use crate::camera::{ClipBounds, plan_camera};
use crate::evaluate::Evaluator;
use crate::scene::{SceneAssets, build_scene, plan_lights};
use crate::spec::{MaterialSpec, RenderSpec};
use anim::material::{MagFilter, TextureImage, WrapMode};
use anim::skinning::Skinning;
use anim::{Clip, Rig};
use glam::{Vec2, Vec3};
use raytracer::{Camera, Environment, Film, RenderSettings, SceneAccel};

fn assets() -> Option<PathBuf> {
    test_support::require_asset(&["gltf"])
}

const WIDTH: u32 = 48;
const HEIGHT: u32 = 64;

/// Renders the rig's rest pose with the given material overrides: the film, the camera and
/// the world-space triangles of mesh 0.
fn render(rig: &Rig, overrides: Vec<MaterialSpec>) -> (Film, Camera, Vec<[Vec3; 3]>) {
    let mut eval = Evaluator::new(rig, &Clip::Rest, Skinning::Lbs);
    eval.evaluate(0.0, true);
    let (lo, hi) = eval.bounds().expect("the rig has vertices");
    let spec = RenderSpec {
        width: WIDTH,
        height: HEIGHT,
        spp: 1,
        max_depth: 1,
        ground: None,
        materials: overrides,
        ..Default::default()
    };
    let camera = plan_camera(&spec.camera, &ClipBounds { min: lo, max: hi }, WIDTH as f32 / HEIGHT as f32)
        .expect("the default camera is automatic");
    let lights = plan_lights(&spec);
    let assets = SceneAssets::new(rig, &spec);
    let scene = build_scene(rig, &assets, &eval, &spec, None, &lights, &Environment::Constant(Vec3::splat(0.5)), &[]);
    let accel = SceneAccel::build(&scene).unwrap();
    let settings = RenderSettings { width: WIDTH, height: HEIGHT, spp: 1, max_depth: 1, seed: 1, frame: 0 };
    let film = raytracer::render(&scene, &accel, &camera, &settings).unwrap();
    let m = &scene.meshes[0];
    let tris = m.indices.iter().map(|t| t.map(|i| m.positions[i as usize])).collect();
    (film, camera, tris)
}

/// The pinhole ray through the centre of pixel `(x, y)` (pixel (0, 0) top-left, vertical
/// field of view), as the renderer defines its camera.
fn pixel_ray(camera: &Camera, x: u32, y: u32) -> Vec3 {
    let forward = (camera.to - camera.from).normalize();
    let right = forward.cross(camera.up).normalize();
    let up = right.cross(forward);
    let tan = (camera.fov_y_deg.to_radians() * 0.5).tan();
    let ndc_x = 2.0 * (x as f32 + 0.5) / WIDTH as f32 - 1.0;
    let ndc_y = 1.0 - 2.0 * (y as f32 + 0.5) / HEIGHT as f32;
    (forward + ndc_x * tan * (WIDTH as f32 / HEIGHT as f32) * right + ndc_y * tan * up).normalize()
}

/// Closest triangle hit (Möller-Trumbore): `(t, triangle, b1, b2)` with
/// `P = (1 - b1 - b2) v0 + b1 v1 + b2 v2`.
fn closest_hit(o: Vec3, d: Vec3, tris: &[[Vec3; 3]]) -> Option<(f32, usize, f32, f32)> {
    let mut best: Option<(f32, usize, f32, f32)> = None;
    for (i, [a, b, c]) in tris.iter().enumerate() {
        let (e1, e2) = (*b - *a, *c - *a);
        let p = d.cross(e2);
        let det = e1.dot(p);
        if det.abs() < 1e-12 {
            continue;
        }
        let s = o - *a;
        let u = s.dot(p) / det;
        let q = s.cross(e1);
        let v = d.dot(q) / det;
        let t = e2.dot(q) / det;
        if u >= 0.0 && v >= 0.0 && u + v <= 1.0 && t > 0.0 && best.is_none_or(|bt| t < bt.0) {
            best = Some((t, i, u, v));
        }
    }
    best
}

fn srgb(c: u8) -> f32 {
    let c = f64::from(c) / 255.0;
    (if c <= 0.04045 { c / 12.92 } else { ((c + 0.055) / 1.055).powf(2.4) }) as f32
}

/// Bilinear lookup with repeat wrapping (both test assets use REPEAT, LINEAR), decoding
/// before filtering.
fn sample(img: &TextureImage, uv: Vec2) -> Vec3 {
    let (w, h) = (img.width as i64, img.height as i64);
    let texel = |x: i64, y: i64| {
        let o = 4 * (y.rem_euclid(h) * w + x.rem_euclid(w)) as usize;
        Vec3::new(srgb(img.rgba[o]), srgb(img.rgba[o + 1]), srgb(img.rgba[o + 2]))
    };
    let (x, y) = (uv.x * w as f32 - 0.5, uv.y * h as f32 - 0.5);
    let (x0, y0) = (x.floor(), y.floor());
    let (fx, fy) = (x - x0, y - y0);
    let (x0, y0) = (x0 as i64, y0 as i64);
    let top = texel(x0, y0) * (1.0 - fx) + texel(x0 + 1, y0) * fx;
    let bottom = texel(x0, y0 + 1) * (1.0 - fx) + texel(x0 + 1, y0 + 1) * fx;
    top * (1.0 - fy) + bottom * fy
}

fn check_textured_albedo(file: &str) {
    let Some(dir) = assets() else { return };
    let rig = anim::load_rig(&dir.join("gltf").join(file)).unwrap();
    let mesh = &rig.meshes[0];
    let material = &rig.materials.materials[mesh.material.expect("the primitive has a material")];
    let tex = material.base_color_texture.expect("a base colour texture");
    assert_eq!(tex.tex_coord, 0);
    let texture = rig.materials.textures[tex.texture];
    assert_eq!((texture.sampler.wrap_s, texture.sampler.wrap_t), (WrapMode::Repeat, WrapMode::Repeat));
    assert_eq!(texture.sampler.mag_filter, MagFilter::Linear);
    let image = &rig.materials.images[texture.image];
    let uvs = mesh.texcoords[0].as_ref().expect("TEXCOORD_0");
    let factor = Vec3::from_slice(&material.base_color_factor[..3]);

    let (film, camera, tris) = render(&rig, Vec::new());
    let (mut checked, mut matched) = (0, 0);
    let mut albedos: Vec<Vec3> = Vec::new();
    for y in 0..HEIGHT {
        for x in 0..WIDTH {
            let i = film.index(x, y);
            if film.mesh_id[i] != 0 {
                continue;
            }
            let got = Vec3::from(film.albedo[i]);
            albedos.push(got);
            let Some((t, tri, b1, b2)) = closest_hit(camera.from, pixel_ray(&camera, x, y), &tris) else { continue };
            checked += 1;
            assert!(
                (t - film.depth[i]).abs() < 1e-3 * t.max(1.0),
                "{file} pixel ({x}, {y}): depth {t} vs {}",
                film.depth[i]
            );
            let [i0, i1, i2] = mesh.indices[tri].map(|k| k as usize);
            let uv = (1.0 - b1 - b2) * uvs[i0] + b1 * uvs[i1] + b2 * uvs[i2];
            let want = factor * sample(image, uv);
            matched += usize::from((got - want).abs().max_element() < 2e-3);
        }
    }
    // A few pixels may see a different triangle across a shared edge (the two intersectors
    // round differently); everything else must match the texture.
    assert!(checked > 300, "{file}: only {checked} mesh pixels");
    assert!(matched as f64 >= 0.97 * checked as f64, "{file}: {matched} of {checked} pixels match the texture");
    // The albedo varies across the mesh (it is a texture, not one colour).
    let lum = |c: &Vec3| c.dot(Vec3::new(0.2126, 0.7152, 0.0722));
    let (lo, hi) = albedos.iter().map(lum).fold((f32::INFINITY, 0.0f32), |(a, b), l| (a.min(l), b.max(l)));
    assert!(hi - lo > 0.2, "{file}: albedo luminance only spans {lo}..{hi}");

    // An override replaces the whole material, textures included.
    let (film, _, _) = render(&rig, vec![MaterialSpec::Diffuse { mesh: None, albedo: [0.2, 0.3, 0.4] }]);
    for (i, a) in film.albedo.iter().enumerate() {
        if film.mesh_id[i] == 0 {
            assert_eq!(*a, [0.2, 0.3, 0.4], "{file}: overridden pixel {i}");
        }
    }
}

#[test]
fn cesium_man_albedo_shows_its_base_colour_texture() {
    // A JPEG in a data URI.
    check_textured_albedo("CesiumMan-embedded-pre2020.gltf");
}

#[test]
fn fox_albedo_shows_its_base_colour_texture() {
    // A PNG in a buffer view of the .glb.
    check_textured_albedo("Fox.glb");
}

#[test]
fn cesium_man_renders_through_run_job() {
    // The whole pipeline (load, checks, scene, BVH, render, EXR) with the textured material.
    let Some(dir) = assets() else { return };
    let rig = dir.join("gltf/CesiumMan-embedded-pre2020.gltf");
    let text = serde_json::json!({
        "version": 1,
        "name": "cesium_textured",
        "rig": {"path": rig.display().to_string()},
        "frames": "3",
        "fps": 24,
        "render": {"width": 24, "height": 32, "spp": 2, "max_depth": 3},
        "output": {"png": false}
    })
    .to_string();
    let (spec, _) = crate::spec::parse_spec(&text, "cesium.job.json").unwrap();
    let job = crate::load::load_spec(spec, None, dir.clone()).unwrap();
    let out = tempfile::tempdir().unwrap();
    let opts = crate::RunOptions { out_dir: Some(out.path().to_path_buf()), threads: Some(2), ..Default::default() };
    let report = crate::run_job(&job, &opts, &crate::NoProgress).unwrap();
    assert_eq!(report.frames.len(), 1);
    let frame = &report.frames[0];
    assert_eq!(frame.nonfinite_samples, 0);
    assert!(frame.triangles > 1000, "{}", frame.triangles);
    assert!(out.path().join(&frame.exr).is_file());
}
