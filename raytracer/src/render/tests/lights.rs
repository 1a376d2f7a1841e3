//! Render tests of sphere lights and environment maps: analytic irradiance, agreement of
//! NEE-only, BSDF-only and MIS estimates, the white furnace, the map's direction convention.

use std::f64::consts::PI;

use glam::{Vec2, Vec3};

use crate::{
    Camera, Environment, EnvironmentMap, Film, GroundPlane, Light, RenderSettings, SceneAccel,
    camera::CameraRays,
    fixtures::{empty_scene, icosphere},
    integrator::RectStrategy,
    render::{render, render_with_strategy},
};

fn settings(width: u32, height: u32, spp: u32, max_depth: u32) -> RenderSettings {
    RenderSettings { width, height, spp, max_depth, seed: 99, frame: 3 }
}

/// World point seen by the centre ray of each pixel (from the depth AOV).
fn centre_points(film: &Film, camera: &Camera) -> Vec<Vec3> {
    let cam = CameraRays::new(camera, film.width, film.height).unwrap();
    (0..film.pixel_count())
        .map(|i| {
            let (x, y) = (i as u32 % film.width, i as u32 / film.width);
            cam.origin() + film.depth[i] * cam.direction(Vec2::new(x as f32 + 0.5, y as f32 + 0.5))
        })
        .collect()
}

fn red(film: &Film) -> Vec<f64> {
    film.beauty.iter().map(|p| f64::from(p[0])).collect()
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

fn rmse(got: &[f64], want: &[f64]) -> f64 {
    (got.iter().zip(want).map(|(g, w)| (g - w).powi(2)).sum::<f64>() / got.len() as f64).sqrt()
}

const STRATEGIES: [(RectStrategy, f64); 3] =
    [(RectStrategy::Mis, 0.01), (RectStrategy::NeeOnly, 0.01), (RectStrategy::BsdfOnly, 0.03)];

#[test]
fn sphere_light_strategies_agree_with_the_analytic_radiance() {
    // A Lambertian sphere that the receiver sees whole acts like a point source of intensity
    // pi r^2 L: E = pi L (r / d)^2 cos(beta), so the ground reflects
    // albedo / pi * E = albedo L r^2 cos(beta) / d^2.
    let (c, r, le, albedo) = (Vec3::new(0.3, 1.5, -0.2), 0.4f32, 4.0f32, 0.5f32);
    let mut scene = empty_scene(0.5);
    scene.ground = Some(GroundPlane { height: 0.0, albedo: Vec3::splat(albedo) });
    scene.lights = vec![Light::Sphere { center: c, radius: r, radiance: Vec3::splat(le) }];
    let accel = SceneAccel::build(&scene).unwrap();
    let camera = Camera::look_at(Vec3::new(0.0, 0.5, 3.0), Vec3::ZERO, Vec3::Y, 4.0);
    let want_at = |p: Vec3| {
        let d = c - p;
        f64::from(albedo * le * r * r * (d.y / d.length()) / d.length_squared())
    };
    for (strategy, tol) in STRATEGIES {
        let film = render_with_strategy(&scene, &accel, &camera, &settings(8, 8, 1024, 2), strategy).unwrap();
        let want: Vec<f64> = centre_points(&film, &camera).into_iter().map(want_at).collect();
        let (got, want) = (mean(&red(&film)), mean(&want));
        assert!((got - want).abs() < tol * want, "{strategy:?}: {got} vs {want}");
    }
}

#[test]
fn sphere_light_is_seen_directly_and_blocks_other_lights() {
    let radiance = Vec3::new(1.0, 2.0, 3.0);
    let mut scene = empty_scene(0.5);
    scene.lights = vec![Light::Sphere { center: Vec3::ZERO, radius: 1.0, radiance }];
    let accel = SceneAccel::build(&scene).unwrap();
    let camera = Camera::look_at(Vec3::new(0.0, 0.0, 4.0), Vec3::ZERO, Vec3::Y, 5.0);
    let film = render(&scene, &accel, &camera, &settings(4, 4, 4, 1)).unwrap();
    for (i, p) in film.beauty.iter().enumerate() {
        assert_eq!(Vec3::new(p[0], p[1], p[2]), radiance);
        assert!((film.depth[i] - 3.0).abs() < 0.02, "{}", film.depth[i]);
        assert!(film.normal[i][2] > 0.99, "{:?}", film.normal[i]);
    }
    // A dark sphere between a point light and the ground casts a shadow on it.
    let mut scene = empty_scene(0.5);
    scene.ground = Some(GroundPlane { height: 0.0, albedo: Vec3::splat(0.5) });
    scene.lights = vec![
        Light::Point { position: Vec3::new(0.0, 3.0, 0.0), intensity: Vec3::ONE },
        Light::Sphere { center: Vec3::new(0.0, 1.5, 0.0), radius: 0.5, radiance: Vec3::ZERO },
    ];
    let accel = SceneAccel::build(&scene).unwrap();
    let camera = Camera::look_at(Vec3::new(0.0, 0.5, 3.0), Vec3::ZERO, Vec3::Y, 1.0);
    let film = render(&scene, &accel, &camera, &settings(4, 4, 4, 2)).unwrap();
    assert!(film.beauty.iter().all(|p| p[..3] == [0.0; 3]), "{:?}", film.beauty[0]);
}

#[test]
fn white_furnace_with_a_constant_map() {
    // The map counterpart of the constant-environment furnace: every texel 1, albedo 1. With
    // NEE and MIS the estimate is no longer zero-variance (about 1% per pixel at 64 spp), but
    // it converges to 1 in every pixel: 4096 spp on 8 x 8 pixels. The sphere fills the frame
    // (silhouette pixels, where a few samples hit it at grazing angles, are covered by the
    // constant-environment furnace).
    let mut scene = empty_scene(1.0);
    scene.meshes.push(icosphere("ball", Vec3::ZERO, 1.0, 3, false));
    scene.environment = Environment::Map(EnvironmentMap::from_texels(16, 8, vec![[1.0; 3]; 128]).unwrap());
    let accel = SceneAccel::build(&scene).unwrap();
    let camera = Camera::look_at(Vec3::new(0.0, 0.0, 2.5), Vec3::ZERO, Vec3::Y, 30.0);
    let film = render(&scene, &accel, &camera, &settings(8, 8, 4096, 64)).unwrap();
    let mut errs: Vec<f32> = film.beauty.iter().map(|b| (b[0] - 1.0).abs()).collect();
    errs.sort_by(f32::total_cmp);
    let m = mean(&red(&film));
    eprintln!("map furnace: mean {m} median |error| {} max {}", errs[32], errs[63]);
    for (i, b) in film.beauty.iter().enumerate() {
        assert_eq!(film.mesh_id[i], 0, "pixel {i} misses the sphere");
        for c in &b[..3] {
            assert!((c - 1.0).abs() < 5e-3, "pixel {i}: {b:?}");
        }
    }
}

/// A 16 x 8 map, dim everywhere but one bright texel in the upper hemisphere.
fn bright_texel_map() -> (EnvironmentMap, Vec<[f32; 3]>) {
    let (w, h) = (16, 8);
    let texels: Vec<[f32; 3]> =
        (0..w * h).map(|i| if i == w + 5 { [200.0, 150.0, 100.0] } else { [0.05, 0.06, 0.07] }).collect();
    (EnvironmentMap::from_texels(w as u32, h as u32, texels.clone()).unwrap(), texels)
}

/// Irradiance on an upward surface from a piecewise-constant `w x h` map: per texel
/// `L dphi (sin^2 theta_1 - sin^2 theta_0) / 2` (the integral of cos(theta) sin(theta)),
/// upper-hemisphere rows only.
fn map_irradiance(texels: &[[f32; 3]], w: usize, h: usize) -> f64 {
    let mut e = 0.0;
    for (i, t) in texels.iter().enumerate() {
        let (row, dphi) = (i / w, 2.0 * PI / w as f64);
        let (t0, t1) = (PI * row as f64 / h as f64, PI * (row + 1) as f64 / h as f64);
        if t1 <= PI / 2.0 + 1e-12 {
            e += f64::from(t[0]) * dphi * (t1.sin().powi(2) - t0.sin().powi(2)) / 2.0;
        }
    }
    e
}

#[test]
fn bright_texel_strategies_agree_and_mis_beats_bsdf_sampling() {
    let albedo = 0.5;
    let (map, texels) = bright_texel_map();
    let mut scene = empty_scene(0.5);
    scene.ground = Some(GroundPlane { height: 0.0, albedo: Vec3::splat(albedo) });
    scene.environment = Environment::Map(map);
    let accel = SceneAccel::build(&scene).unwrap();
    let camera = Camera::look_at(Vec3::new(0.0, 0.5, 3.0), Vec3::ZERO, Vec3::Y, 4.0);
    let want = f64::from(albedo) / PI * map_irradiance(&texels, 16, 8);
    for (strategy, tol) in STRATEGIES {
        let film = render_with_strategy(&scene, &accel, &camera, &settings(8, 8, 1024, 2), strategy).unwrap();
        let got = mean(&red(&film));
        assert!((got - want).abs() < tol * want, "{strategy:?}: {got} vs {want}");
    }
    // At equal samples, MIS and NEE are far less noisy than BSDF sampling alone.
    let error = |strategy| {
        let film = render_with_strategy(&scene, &accel, &camera, &settings(16, 16, 16, 2), strategy).unwrap();
        rmse(&red(&film), &vec![want; 256]) / want
    };
    let (mis, nee, bsdf) = (error(RectStrategy::Mis), error(RectStrategy::NeeOnly), error(RectStrategy::BsdfOnly));
    eprintln!("relative rmse at 16 spp: mis {mis:.4} nee {nee:.4} bsdf {bsdf:.4}");
    assert!(mis < 0.5 * bsdf && nee < 0.5 * bsdf, "mis {mis} nee {nee} bsdf {bsdf}");
}

#[test]
fn map_lights_a_sphere_from_the_expected_sides() {
    // Left half of the image (u < 1/2: directions with x > 0) red, right half blue. Seen from
    // +z, the sphere's right side (+x) faces the red half, its left side the blue half.
    let (w, h) = (8u32, 4u32);
    let texels: Vec<[f32; 3]> =
        (0..w * h).map(|i| if i % w < w / 2 { [1.0, 0.0, 0.0] } else { [0.0, 0.0, 1.0] }).collect();
    let map = EnvironmentMap::from_texels(w, h, texels).unwrap();
    for (rotation_deg, right_is_red) in [(0.0, true), (180.0, false)] {
        let mut scene = empty_scene(0.8);
        scene.meshes.push(icosphere("ball", Vec3::ZERO, 1.0, 3, true));
        let mut rotated = map.clone();
        rotated.rotation_deg = rotation_deg;
        scene.environment = Environment::Map(rotated);
        let accel = SceneAccel::build(&scene).unwrap();
        let camera = Camera::look_at(Vec3::new(0.0, 0.0, 4.0), Vec3::ZERO, Vec3::Y, 35.0);
        let film = render(&scene, &accel, &camera, &settings(24, 24, 16, 2)).unwrap();
        let (mut right, mut left) = (Vec3::ZERO, Vec3::ZERO);
        for y in 0..24 {
            for x in 0..24 {
                let i = film.index(x, y);
                let b = Vec3::new(film.beauty[i][0], film.beauty[i][1], film.beauty[i][2]);
                if film.mesh_id[i] == 0 && x >= 16 {
                    right += b;
                } else if film.mesh_id[i] == 0 && x < 8 {
                    left += b;
                }
            }
        }
        assert!(right.length() > 0.0 && left.length() > 0.0);
        let (warm, cool) = if right_is_red { (right, left) } else { (left, right) };
        assert!(warm.x > 2.0 * warm.z && cool.z > 2.0 * cool.x, "rotation {rotation_deg}: right {right} left {left}");
    }
}

/// Environment-map NEE with MIS against BSDF sampling alone, on a small outdoor-like scene
/// where light sampling must win: a sphere on a ground under a sky map whose 2 x 2 texel sun
/// (about 40 degrees up) carries ~97% of the map's power, so BSDF rays rarely find it and
/// its light arrives as fireflies. The noise of each strategy is measured without a
/// reference image: two renders with different seeds differ by sqrt(2) times the per-pixel
/// standard deviation, so `rmse(a, b) / sqrt(2) / mean` is the relative noise. Cheap (24 x 16
/// pixels, 16 spp, 0.05 s in a debug build). Measured: MIS 0.061, BSDF sampling 6.98 (ratio
/// 0.009); the assertion asks for a factor 10, so only a real loss of the map's light
/// sampling (or of its MIS weights) fails it.
#[test]
fn envmap_mis_is_far_less_noisy_than_bsdf_sampling_under_a_small_sun() {
    let (w, h) = (128u32, 64u32);
    // Sky: horizon-to-zenith blue gradient, a dim ground half, the sun.
    let texels: Vec<[f32; 3]> = (0..w * h)
        .map(|i| {
            let (x, y) = (i % w, i / w);
            let elevation = 90.0 - 180.0 * (y as f32 + 0.5) / h as f32;
            if (x == 20 || x == 21) && (y == 17 || y == 18) {
                [20000.0, 18000.0, 15000.0]
            } else if elevation > 0.0 {
                let t = elevation / 90.0;
                [0.3 + 0.2 * (1.0 - t), 0.45 + 0.2 * (1.0 - t), 0.9]
            } else {
                [0.05, 0.05, 0.05]
            }
        })
        .collect();
    let mut scene = empty_scene(0.7);
    scene.meshes.push(icosphere("ball", Vec3::new(0.0, 1.0, 0.0), 1.0, 2, true));
    scene.ground = Some(GroundPlane { height: 0.0, albedo: Vec3::splat(0.5) });
    scene.environment = Environment::Map(EnvironmentMap::from_texels(w, h, texels).unwrap());
    let accel = SceneAccel::build(&scene).unwrap();
    let camera = Camera::look_at(Vec3::new(0.0, 1.5, 5.0), Vec3::new(0.0, 0.8, 0.0), Vec3::Y, 40.0);
    let render_seed = |strategy, seed| {
        let s = RenderSettings { seed, ..settings(24, 16, 16, 3) };
        let film = render_with_strategy(&scene, &accel, &camera, &s, strategy).unwrap();
        film.beauty.iter().flat_map(|p| p[..3].iter().map(|&v| f64::from(v))).collect::<Vec<f64>>()
    };
    let noise = |strategy| {
        let (a, b) = (render_seed(strategy, 1), render_seed(strategy, 2));
        let scale = 0.5 * (mean(&a) + mean(&b));
        rmse(&a, &b) / std::f64::consts::SQRT_2 / scale
    };
    let (mis, bsdf) = (noise(RectStrategy::Mis), noise(RectStrategy::BsdfOnly));
    eprintln!("relative noise at 16 spp under a small sun: mis {mis:.4} bsdf {bsdf:.4} (ratio {:.3})", mis / bsdf);
    assert!(mis.is_finite() && bsdf.is_finite() && mis > 0.0);
    assert!(mis < 0.1 * bsdf, "mis {mis} bsdf {bsdf}");
}
