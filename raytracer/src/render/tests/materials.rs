//! Render tests of textured materials, normal maps and emissive triangles: the albedo and
//! normal AOVs show the textures, an emissive quad lights like an equal rect light, and NEE,
//! BSDF sampling and MIS agree on it.

use std::sync::Arc;

use glam::{Vec2, Vec3};

use crate::{
    Camera, Film, GroundPlane, Light, Material, PbrMaterial, RenderError, RenderSettings, Scene, SceneAccel,
    TextureRef, TriangleMesh,
    integrator::RectStrategy,
    render::{render, render_with_strategy, tests::centre_points},
    texture::{ColorSpace, Texture, TextureFilter, WrapMode, srgb_to_linear},
};

fn settings(width: u32, height: u32, spp: u32, max_depth: u32) -> RenderSettings {
    RenderSettings { width, height, spp, max_depth, seed: 99, frame: 3 }
}

/// A `2 half` square in the plane `y = height` with texture coordinates `u` along +x and `v`
/// along +z (`(0, 0)` at `(-half, -half)`), front face up (`up`) or down.
fn quad(height: f32, half: f32, up: bool, material: u32) -> TriangleMesh {
    let p = |x: f32, z: f32| Vec3::new(x, height, z);
    TriangleMesh {
        name: "quad".into(),
        positions: vec![p(-half, -half), p(half, -half), p(half, half), p(-half, half)],
        // (v1 - v0) x (v2 - v0) = x x (x + z) = -y for [0, 1, 2].
        indices: if up { vec![[0, 2, 1], [0, 3, 2]] } else { vec![[0, 1, 2], [0, 2, 3]] },
        uvs: Some(vec![Vec2::new(0.0, 0.0), Vec2::new(1.0, 0.0), Vec2::new(1.0, 1.0), Vec2::new(0.0, 1.0)]),
        material,
        ..Default::default()
    }
}

fn texture(width: u32, height: u32, texels: &[[u8; 4]], filter: TextureFilter) -> Texture {
    Texture::new(width, height, Arc::from(texels.concat()), WrapMode::ClampToEdge, WrapMode::ClampToEdge, filter)
        .unwrap()
}

fn tex(texture: u32) -> Option<TextureRef> {
    Some(TextureRef { texture, texcoord: 0 })
}

fn top_down() -> Camera {
    Camera::look_at(Vec3::new(0.0, 3.0, 0.0), Vec3::ZERO, Vec3::NEG_Z, 40.0)
}

#[test]
fn albedo_aov_shows_the_base_colour_texture() {
    // 2 x 2 texture, nearest: red / green on the top row (v < 1/2, z < 0), blue / grey below.
    let texels = [[255, 0, 0, 255], [0, 255, 0, 255], [0, 0, 255, 255], [128, 128, 128, 255]];
    let factor = Vec3::new(1.0, 0.5, 1.0);
    let scene = Scene {
        meshes: vec![quad(0.0, 1.0, true, 0)],
        materials: vec![Material::Pbr(PbrMaterial {
            base_color: factor,
            base_color_texture: tex(0),
            metallic: 0.0,
            ..Default::default()
        })],
        textures: vec![texture(2, 2, &texels, TextureFilter::Nearest)],
        environment: crate::Environment::Constant(Vec3::ONE),
        ..Default::default()
    };
    let accel = SceneAccel::build(&scene).unwrap();
    let camera = top_down();
    let film = render(&scene, &accel, &camera, &settings(16, 16, 1, 1)).unwrap();
    let grey = srgb_to_linear(128.0 / 255.0) as f32;
    let mut seen = [0; 4];
    for (i, p) in centre_points(&film, &camera).iter().enumerate() {
        let Some(p) = p else { continue };
        let (u, v) = ((p.x + 1.0) / 2.0, (p.z + 1.0) / 2.0);
        if (u - 0.5).abs() < 0.05 || (v - 0.5).abs() < 0.05 || !(0.0..1.0).contains(&u) || !(0.0..1.0).contains(&v) {
            continue; // Too close to a texel edge for the centre-point reconstruction.
        }
        let k = usize::from(u >= 0.5) + 2 * usize::from(v >= 0.5);
        let want = [Vec3::X, Vec3::Y, Vec3::Z, Vec3::splat(grey)][k] * factor;
        let got = Vec3::from(film.albedo[i]);
        assert!((got - want).abs().max_element() < 1e-6, "pixel {i} uv ({u}, {v}): {got} vs {want}");
        seen[k] += 1;
    }
    assert!(seen.iter().all(|&n| n > 10), "{seen:?}");
}

#[test]
fn normal_map_bends_the_shading_normal_in_the_uv_frame() {
    // Tangent-space normal (x, y, z) encoded as (2c - 1); T = +x (u), B = -dp/dv = -z.
    let encode = |n: Vec3| -> [u8; 4] {
        let c = (n * 0.5 + Vec3::splat(0.5)) * 255.0;
        [c.x.round() as u8, c.y.round() as u8, c.z.round() as u8, 255]
    };
    let decode = |b: [u8; 4]| Vec3::new(b[0] as f32, b[1] as f32, b[2] as f32) / 255.0 * 2.0 - Vec3::ONE;
    for (ts, scale) in
        [(Vec3::new(0.6, 0.0, 0.8), 1.0), (Vec3::new(0.0, 0.6, 0.8), 1.0), (Vec3::new(0.6, 0.0, 0.8), 0.5)]
    {
        let code = encode(ts);
        let scene = Scene {
            meshes: vec![quad(0.0, 1.0, true, 0)],
            materials: vec![Material::Pbr(PbrMaterial {
                normal_texture: tex(0),
                normal_scale: scale,
                ..Default::default()
            })],
            textures: vec![texture(1, 1, &[code], TextureFilter::Linear)],
            ..Default::default()
        };
        let accel = SceneAccel::build(&scene).unwrap();
        let film = render(&scene, &accel, &top_down(), &settings(8, 8, 1, 1)).unwrap();
        let d = decode(code) * Vec3::new(scale, scale, 1.0);
        let want = (d.x * Vec3::X + d.y * Vec3::NEG_Z + d.z * Vec3::Y).normalize();
        let got = Vec3::from(film.normal[film.index(4, 4)]);
        assert!((got - want).length() < 1e-4, "{ts} x{scale}: {got} vs {want}");
    }
    let normal_with = |code: [u8; 4], mirror: bool| {
        let mut mesh = quad(0.0, 1.0, true, 0);
        if mirror {
            // u runs along -x: the tangent flips, the bitangent (from v) does not.
            mesh.uvs.as_mut().unwrap().iter_mut().for_each(|t| t.x = 1.0 - t.x);
        }
        let scene = Scene {
            meshes: vec![mesh],
            materials: vec![Material::Pbr(PbrMaterial { normal_texture: tex(0), ..Default::default() })],
            textures: vec![texture(1, 1, &[code], TextureFilter::Linear)],
            ..Default::default()
        };
        let accel = SceneAccel::build(&scene).unwrap();
        let film = render(&scene, &accel, &top_down(), &settings(8, 8, 1, 1)).unwrap();
        Vec3::from(film.normal[film.index(4, 4)])
    };
    let code = encode(Vec3::new(0.6, 0.6, 0.52));
    let (plain, mirrored) = (normal_with(code, false), normal_with(code, true));
    assert!(plain.x > 0.4 && plain.z < -0.4 && mirrored.x < -0.4 && mirrored.z < -0.4, "{plain} {mirrored}");
    // A map normal below the tangent plane would bend past the geometric horizon: unused.
    assert_eq!(normal_with([255, 128, 0, 255], false), Vec3::Y);
}

#[test]
fn metallic_roughness_texture_reads_blue_and_green() {
    let m = Material::Pbr(PbrMaterial {
        base_color: Vec3::splat(0.5),
        metallic: 0.5,
        roughness: 1.0,
        metallic_roughness_texture: tex(0),
        ..Default::default()
    });
    let textures = [texture(1, 1, &[[0, 51, 255, 255]], TextureFilter::Nearest)];
    let r = crate::material::resolve(&m, &textures, |_| Some(Vec2::splat(0.5)));
    let Material::MetallicRoughness { base_color, metallic, roughness } = r.material else { panic!("{r:?}") };
    assert_eq!(base_color, Vec3::splat(0.5));
    assert!((metallic - 0.5).abs() < 1e-6 && (roughness - 0.2).abs() < 1e-6, "{metallic} {roughness}");
    assert_eq!(r.emission, Vec3::ZERO);
    assert!(r.normal_ts.is_none());
}

/// Mean beauty (red) of a frame.
fn mean(film: &Film) -> f64 {
    film.beauty.iter().map(|p| f64::from(p[0])).sum::<f64>() / film.pixel_count() as f64
}

fn lit_ground(
    lights: Vec<Light>,
    meshes: Vec<TriangleMesh>,
    materials: Vec<Material>,
    textures: Vec<Texture>,
) -> Scene {
    Scene {
        meshes,
        materials,
        lights,
        textures,
        ground: Some(GroundPlane { height: 0.0, albedo: Vec3::splat(0.5) }),
        ..Default::default()
    }
}

/// Renders the ground at y = 0 seen from the side; `max_depth` 2 keeps only the light's
/// direct illumination, so the emissive quad's own (black) reflection cannot matter.
fn render_ground(scene: &Scene, strategy: RectStrategy) -> f64 {
    let accel = SceneAccel::build(scene).unwrap();
    let camera = Camera::look_at(Vec3::new(0.0, 0.4, 3.0), Vec3::ZERO, Vec3::Y, 25.0);
    mean(&render_with_strategy(scene, &accel, &camera, &settings(12, 8, 512, 2), strategy).unwrap())
}

fn glow(emission: f32, texture: Option<TextureRef>, double_sided: bool) -> Material {
    Material::Pbr(PbrMaterial {
        base_color: Vec3::ZERO,
        metallic: 0.0,
        emission: Vec3::splat(emission),
        emissive_texture: texture,
        double_sided,
        ..Default::default()
    })
}

#[test]
fn emissive_quad_lights_like_an_equal_rect_light() {
    // A 1 x 1 quad at y = 1, radiance 4 toward the ground; the rect light faces down too
    // (u x v = x x z = -y).
    let rect = Light::Rect { center: Vec3::Y, u: Vec3::X, v: Vec3::Z, radiance: Vec3::splat(4.0) };
    let reference = render_ground(&lit_ground(vec![rect], vec![], vec![], vec![]), RectStrategy::Mis);
    assert!(reference > 0.05, "{reference}");
    let emissive = |up: bool, double_sided: bool| {
        lit_ground(vec![], vec![quad(1.0, 0.5, up, 0)], vec![glow(4.0, None, double_sided)], vec![])
    };
    let down = emissive(false, false);
    for (strategy, tol) in [(RectStrategy::Mis, 0.015), (RectStrategy::NeeOnly, 0.015), (RectStrategy::BsdfOnly, 0.04)]
    {
        let got = render_ground(&down, strategy);
        assert!((got - reference).abs() < tol * reference, "{strategy:?}: {got} vs rect {reference}");
    }
    // Facing away it is dark, unless double-sided.
    let away = render_ground(&emissive(true, false), RectStrategy::Mis);
    assert!(away < 1e-3 * reference, "{away}");
    let both = render_ground(&emissive(true, true), RectStrategy::Mis);
    assert!((both - reference).abs() < 0.015 * reference, "double-sided: {both} vs {reference}");
}

#[test]
fn textured_emission_lights_like_the_emitting_half() {
    // Emissive texture: white on the u < 1/2 half (x < 0), black on the other; nearest.
    let textures = vec![texture(2, 1, &[[255, 255, 255, 255], [0, 0, 0, 255]], TextureFilter::Nearest)];
    let scene = lit_ground(vec![], vec![quad(1.0, 0.5, false, 0)], vec![glow(4.0, tex(0), false)], textures);
    let rect =
        Light::Rect { center: Vec3::new(-0.25, 1.0, 0.0), u: 0.5 * Vec3::X, v: Vec3::Z, radiance: Vec3::splat(4.0) };
    let reference = render_ground(&lit_ground(vec![rect], vec![], vec![], vec![]), RectStrategy::Mis);
    for (strategy, tol) in [(RectStrategy::Mis, 0.02), (RectStrategy::NeeOnly, 0.02), (RectStrategy::BsdfOnly, 0.05)] {
        let got = render_ground(&scene, strategy);
        assert!((got - reference).abs() < tol * reference, "{strategy:?}: {got} vs rect {reference}");
    }
    // The camera sees the emitting half at its radiance (sRGB white decodes to exactly 1).
    let accel = SceneAccel::build(&scene).unwrap();
    let below = Camera::look_at(Vec3::new(-0.25, 0.2, 0.0), Vec3::new(-0.25, 1.0, 0.0), Vec3::Z, 10.0);
    let film = render(&scene, &accel, &below, &settings(4, 4, 4, 1)).unwrap();
    assert!(film.beauty.iter().all(|p| (p[0] - 4.0).abs() < 1e-5), "{:?}", film.beauty);
    assert_eq!(textures_mean(&scene), 0.5);
}

fn textures_mean(scene: &Scene) -> f32 {
    scene.textures[0].mean_rgb(ColorSpace::Srgb).x
}

#[test]
fn bad_texture_references_are_errors() {
    let camera = top_down();
    let s = settings(2, 2, 1, 1);
    let with = |m: PbrMaterial, mesh: TriangleMesh| Scene {
        meshes: vec![mesh],
        materials: vec![Material::Pbr(m)],
        textures: vec![texture(1, 1, &[[0; 4]], TextureFilter::Linear)],
        ..Default::default()
    };
    let check = |scene: Scene, needle: &str| {
        let accel = SceneAccel::build(&scene).unwrap();
        let err = render(&scene, &accel, &camera, &s).unwrap_err().to_string();
        assert!(err.contains(needle), "{err}");
    };
    check(with(PbrMaterial { base_color_texture: tex(3), ..Default::default() }, quad(0.0, 1.0, true, 0)), "texture 3");
    check(
        with(
            PbrMaterial { emissive_texture: Some(TextureRef { texture: 0, texcoord: 1 }), ..Default::default() },
            quad(0.0, 1.0, true, 0),
        ),
        "texture coordinate set 1",
    );
    check(with(PbrMaterial { emission: Vec3::splat(-1.0), ..Default::default() }, quad(0.0, 1.0, true, 0)), "emission");
    let mut no_uv = quad(0.0, 1.0, true, 0);
    no_uv.uvs = None;
    check(with(PbrMaterial { normal_texture: tex(0), ..Default::default() }, no_uv), "does not have");
    let mut short = quad(0.0, 1.0, true, 0);
    short.uvs = Some(vec![Vec2::ZERO; 3]);
    let err = SceneAccel::build(&with(PbrMaterial::default(), short)).unwrap_err();
    assert!(
        matches!(err, RenderError::InvalidMesh { .. }) && err.to_string().contains("3 texture coordinates"),
        "{err}"
    );
}

#[test]
fn strategies_agree_on_a_glossy_receiver() {
    // A rough metal floor (GGX) under the emissive quad: NEE-only, BSDF-only and MIS estimate
    // the same direct light, so the GGX densities and the emitter densities are consistent.
    let floor = Material::Pbr(PbrMaterial {
        base_color: Vec3::splat(0.8),
        metallic: 0.7,
        roughness: 0.45,
        ..Default::default()
    });
    let scene = Scene {
        meshes: vec![quad(0.0, 3.0, true, 0), quad(1.0, 0.5, false, 1)],
        materials: vec![floor, glow(4.0, None, false)],
        ..Default::default()
    };
    let accel = SceneAccel::build(&scene).unwrap();
    let camera = Camera::look_at(Vec3::new(0.0, 0.6, 2.0), Vec3::ZERO, Vec3::Y, 25.0);
    let s = settings(12, 8, 1024, 2);
    let run = |strategy| mean(&render_with_strategy(&scene, &accel, &camera, &s, strategy).unwrap());
    let mis = run(RectStrategy::Mis);
    assert!(mis > 0.05, "{mis}");
    let nee = run(RectStrategy::NeeOnly);
    let bsdf = run(RectStrategy::BsdfOnly);
    assert!((nee - mis).abs() < 0.02 * mis, "nee {nee} vs mis {mis}");
    assert!((bsdf - mis).abs() < 0.04 * mis, "bsdf {bsdf} vs mis {mis}");
}
