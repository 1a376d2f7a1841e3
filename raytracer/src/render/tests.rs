//! End-to-end render tests: analytic scenes (furnace, point/sun/rect lighting, MIS),
//! determinism across thread counts, and input validation.

use std::f32::consts::PI;

use glam::Vec3;

use super::*;
use crate::{Environment, GroundPlane, Light, fixtures::*};

fn settings(width: u32, height: u32, spp: u32, max_depth: u32) -> RenderSettings {
    RenderSettings { width, height, spp, max_depth, seed: 1234, frame: 7 }
}

fn look(from: Vec3, to: Vec3, fov_y_deg: f32) -> Camera {
    Camera::look_at(from, to, Vec3::Y, fov_y_deg)
}

/// World point seen by the centre ray of each pixel (from the depth AOV).
pub(crate) fn centre_points(film: &Film, camera: &Camera) -> Vec<Option<Vec3>> {
    let cam = CameraRays::new(camera, film.width, film.height).unwrap();
    (0..film.pixel_count())
        .map(|i| {
            let (x, y) = (i as u32 % film.width, i as u32 / film.width);
            let d = film.depth[i];
            d.is_finite().then(|| cam.origin() + d * cam.direction(Vec2::new(x as f32 + 0.5, y as f32 + 0.5)))
        })
        .collect()
}

#[test]
fn white_furnace() {
    // An albedo-1 sphere in a unit constant environment: every path returns exactly 1
    // (BSDF weight = albedo = 1, roulette never kills with beta = 1), so each pixel's mean
    // is 1 up to round-off, with or without the sphere in it.
    let mut scene = empty_scene(1.0);
    scene.meshes.push(icosphere("ball", Vec3::ZERO, 1.0, 3, false));
    scene.environment = Environment::Constant(Vec3::ONE);
    let accel = SceneAccel::build(&scene).unwrap();
    let camera = look(Vec3::new(0.0, 0.0, 4.0), Vec3::ZERO, 40.0);
    let film = render(&scene, &accel, &camera, &settings(32, 32, 64, 64)).unwrap();
    let mut sphere_pixels = 0;
    for (i, b) in film.beauty.iter().enumerate() {
        for c in &b[..3] {
            assert!((c - 1.0).abs() < 5e-3, "pixel {i}: {b:?}");
        }
        sphere_pixels += usize::from(film.mesh_id[i] == 0);
    }
    assert!(sphere_pixels > 200, "{sphere_pixels}");
    assert_eq!(film.stats.nonfinite_samples, 0);
    assert_eq!(film.stats.camera_rays, 32 * 32 * 65);
    // The centre ray hits the sphere head-on at distance 3, normal toward the camera.
    let c = film.index(16, 16);
    assert!((film.depth[c] - 3.0).abs() < 0.02, "{}", film.depth[c]);
    assert!(film.normal[c][2] > 0.99);
    assert_eq!(film.albedo[c], [1.0; 3]);
    assert_eq!(film.beauty[c][3], 1.0);
    assert_eq!(film.beauty[0][3], 0.0);
}

#[test]
fn furnace_with_shading_normals_loses_little_energy() {
    // Smooth normals on a coarse sphere: samples that would pass below the geometric
    // surface end the path (see `material`), so silhouette pixels lose a few percent;
    // the sphere as a whole must stay within 1% of the furnace value.
    let mut scene = empty_scene(1.0);
    scene.meshes.push(icosphere("ball", Vec3::ZERO, 1.0, 2, true));
    scene.environment = Environment::Constant(Vec3::ONE);
    let accel = SceneAccel::build(&scene).unwrap();
    let camera = look(Vec3::new(0.0, 0.0, 4.0), Vec3::ZERO, 40.0);
    let film = render(&scene, &accel, &camera, &settings(32, 32, 64, 64)).unwrap();
    let on_sphere: Vec<f32> =
        (0..film.pixel_count()).filter(|&i| film.mesh_id[i] == 0).map(|i| film.beauty[i][0]).collect();
    let mean = on_sphere.iter().sum::<f32>() / on_sphere.len() as f32;
    assert!(mean > 0.99 && mean <= 1.0 + 1e-6, "{mean}");
    assert!(film.beauty.iter().all(|b| b[0] <= 1.0 + 1e-5));
}

fn busy_scene() -> Scene {
    let mut scene = empty_scene(0.7);
    scene.meshes.push(icosphere("smooth", Vec3::new(0.0, 1.0, 0.0), 1.0, 3, true));
    scene.meshes.push(floor_quad("floor", 0.01, 1.5));
    scene.ground = Some(GroundPlane { height: 0.0, albedo: Vec3::new(0.5, 0.4, 0.3) });
    scene.environment = Environment::Constant(Vec3::new(0.1, 0.2, 0.3));
    scene.lights = vec![
        Light::Point { position: Vec3::new(2.0, 3.0, 1.0), intensity: Vec3::splat(20.0) },
        Light::Rect { center: Vec3::new(-1.5, 2.5, 0.0), u: Vec3::X, v: Vec3::Z, radiance: Vec3::splat(5.0) },
        Light::Sun { direction: Vec3::new(-0.3, -1.0, -0.2), irradiance: Vec3::splat(2.0), angular_diameter_deg: 0.53 },
    ];
    scene
}

#[test]
fn thread_count_does_not_change_a_bit() {
    let scene = busy_scene();
    let camera = look(Vec3::new(0.5, 1.5, 5.0), Vec3::new(0.0, 0.8, 0.0), 45.0);
    // Not a multiple of the tile size, so edge tiles are exercised too.
    let s = settings(37, 21, 8, 8);
    let run = |threads| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let accel = SceneAccel::build(&scene).unwrap();
            render(&scene, &accel, &camera, &s).unwrap()
        })
    };
    let (a, b) = (run(1), run(2));
    let bits = |f: &Film| f.beauty.iter().flatten().map(|v| v.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&a), bits(&b));
    assert_eq!(a, b); // AOVs and stats too.
    assert!(a.beauty.iter().any(|p| p[0] > 0.0));
    // A different seed or frame gives a different (noisy) image.
    let accel = SceneAccel::build(&scene).unwrap();
    let c = render(&scene, &accel, &camera, &RenderSettings { frame: 8, ..s }).unwrap();
    assert_ne!(bits(&a), bits(&c));
}

#[test]
fn bvh_build_is_thread_count_independent() {
    // 20k triangles: above obvhs' 4000-node threshold for the parallel PLOC search.
    let mut scene = empty_scene(0.5);
    scene.meshes.push(icosphere("a", Vec3::ZERO, 1.0, 5, false));
    scene.meshes.push(icosphere("b", Vec3::new(0.5, 0.2, 0.0), 0.7, 4, false));
    let build = |threads| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| SceneAccel::build(&scene).unwrap())
    };
    let (a, b) = (build(1), build(2));
    assert_eq!(a.triangle_count(), 20480 + 5120);
    assert_eq!(a.slot_origins(), b.slot_origins());
    assert!(a.wide().unwrap().to_bits() == b.wide().unwrap().to_bits());
}

/// Outgoing radiance of an albedo-`albedo` Lambertian point `p` (normal +y) lit by a point
/// light: `L = albedo / pi * I cos(theta) / r^2`.
fn point_lit(p: Vec3, light: Vec3, intensity: f32, albedo: f32) -> f32 {
    let d = light - p;
    let r2 = d.length_squared();
    albedo / PI * intensity * (d.y / r2.sqrt()) / r2
}

#[test]
fn point_light_on_a_plane_matches_the_analytic_radiance() {
    let mut scene = empty_scene(0.5);
    scene.ground = Some(GroundPlane { height: 0.0, albedo: Vec3::splat(0.5) });
    let light = Vec3::new(0.5, 2.0, 0.0);
    scene.lights = vec![Light::Point { position: light, intensity: Vec3::new(10.0, 5.0, 1.0) }];
    let accel = SceneAccel::build(&scene).unwrap();
    assert_eq!(accel.triangle_count(), 0);
    let camera = look(Vec3::new(0.0, 1.0, 3.0), Vec3::ZERO, 1.0);
    let film = render(&scene, &accel, &camera, &settings(8, 8, 16, 2)).unwrap();
    for (i, p) in centre_points(&film, &camera).into_iter().enumerate() {
        let p = p.expect("every pixel sees the ground");
        let want = point_lit(p, light, 10.0, 0.5);
        let got = film.beauty[i];
        assert!((got[0] - want).abs() < 5e-3 * want, "pixel {i}: {got:?} vs {want}");
        assert!((got[1] - 0.5 * want).abs() < 5e-3 * want);
        assert_eq!(got[3], 1.0);
        assert_eq!(film.mesh_id[i], u32::MAX);
        assert_eq!(film.normal[i], [0.0, 1.0, 0.0]);
    }
    // max_depth 1: only direct emission, and the ground does not emit.
    let film = render(&scene, &accel, &camera, &settings(8, 8, 4, 1)).unwrap();
    assert!(film.beauty.iter().all(|p| p[0] == 0.0 && p[3] == 1.0));
}

#[test]
fn occluded_point_light_casts_a_shadow() {
    let mut scene = empty_scene(0.5);
    scene.ground = Some(GroundPlane { height: 0.0, albedo: Vec3::splat(0.5) });
    scene.lights = vec![Light::Point { position: Vec3::new(0.0, 2.0, 0.0), intensity: Vec3::ONE }];
    scene.meshes.push(floor_quad("blocker", 1.0, 0.3));
    let accel = SceneAccel::build(&scene).unwrap();
    let camera = look(Vec3::new(0.0, 1.0, 3.0), Vec3::ZERO, 1.0);
    let film = render(&scene, &accel, &camera, &settings(4, 4, 4, 2)).unwrap();
    assert!(film.beauty.iter().all(|p| p[..3] == [0.0; 3]), "{:?}", film.beauty[0]);
}

#[test]
fn sun_lights_a_plane() {
    for diameter in [0.0, 5.0] {
        let mut scene = empty_scene(0.5);
        scene.ground = Some(GroundPlane { height: 0.0, albedo: Vec3::splat(0.8) });
        scene.lights =
            vec![Light::Sun { direction: Vec3::NEG_Y, irradiance: Vec3::splat(3.0), angular_diameter_deg: diameter }];
        let accel = SceneAccel::build(&scene).unwrap();
        let camera = look(Vec3::new(0.0, 1.0, 3.0), Vec3::ZERO, 10.0);
        let film = render(&scene, &accel, &camera, &settings(8, 8, 16, 2)).unwrap();
        // L = albedo / pi * E (the cone's irradiance on a facing surface is E by
        // construction of the disk radiance).
        let want = 0.8 / PI * 3.0;
        for p in &film.beauty {
            assert!((p[0] - want).abs() < 2e-3 * want, "{diameter}: {p:?} vs {want}");
        }
    }
}

#[test]
fn rect_light_seen_directly_from_front_and_back() {
    let radiance = Vec3::new(2.0, 3.0, 4.0);
    for (v, expect) in [(Vec3::Y, radiance), (Vec3::NEG_Y, Vec3::ZERO)] {
        let mut scene = empty_scene(0.5);
        // u x v = +z (toward the camera) for v = +y.
        scene.lights = vec![Light::Rect { center: Vec3::ZERO, u: Vec3::X, v, radiance }];
        let accel = SceneAccel::build(&scene).unwrap();
        let camera = look(Vec3::new(0.0, 0.0, 3.0), Vec3::ZERO, 5.0);
        let film = render(&scene, &accel, &camera, &settings(4, 4, 4, 1)).unwrap();
        for (i, p) in film.beauty.iter().enumerate() {
            assert_eq!(Vec3::new(p[0], p[1], p[2]), expect, "{v}");
            assert_eq!(p[3], 1.0);
            assert!((film.depth[i] - 3.0).abs() < 1e-2, "{}", film.depth[i]);
            assert_eq!(film.mesh_id[i], u32::MAX);
        }
    }
}

/// Point-to-parallel-rectangle form factor for a receiver under a corner of a `a x b`
/// rectangle at height `h` (e.g. Howell's catalogue of configuration factors, B-3):
/// `F = 1/(2 pi) [ X/sqrt(1+X^2) atan(Y/sqrt(1+X^2)) + Y/sqrt(1+Y^2) atan(X/sqrt(1+Y^2)) ]`,
/// `X = a / h`, `Y = b / h`.
fn corner_form_factor(a: f64, b: f64, h: f64) -> f64 {
    let (x, y) = (a / h, b / h);
    let sx = (1.0 + x * x).sqrt();
    let sy = (1.0 + y * y).sqrt();
    (x / sx * (y / sx).atan() + y / sy * (x / sy).atan()) / (2.0 * std::f64::consts::PI)
}

/// Radiance of a Lambertian point `p` on y = 0 under a downward rect light covering
/// `[-w/2, w/2]^2` at height `h`: `L = albedo * Le * F` (irradiance `E = pi Le F`), with `F`
/// summed over the four sub-rectangles that have a corner above `p`.
fn rect_lit(p: Vec3, w: f64, h: f64, le: f64, albedo: f64) -> f64 {
    let (px, pz) = (f64::from(p.x), f64::from(p.z));
    let half = w / 2.0;
    let f: f64 = [(half - px, half - pz), (px + half, half - pz), (half - px, pz + half), (px + half, pz + half)]
        .iter()
        .map(|&(a, b)| corner_form_factor(a, b, h))
        .sum();
    albedo * le * f
}

#[test]
fn mis_nee_and_bsdf_sampling_agree_with_analytic_rect_irradiance() {
    for w in [0.5f32, 8.0] {
        let mut scene = empty_scene(0.5);
        scene.ground = Some(GroundPlane { height: 0.0, albedo: Vec3::splat(0.5) });
        // u x v = x x z = -y: the light faces the ground.
        scene.lights =
            vec![Light::Rect { center: Vec3::Y, u: w * Vec3::X, v: w * Vec3::Z, radiance: Vec3::splat(4.0) }];
        let accel = SceneAccel::build(&scene).unwrap();
        let camera = look(Vec3::new(0.0, 0.5, 3.0), Vec3::ZERO, 2.0);
        let s = settings(8, 8, 1024, 2);
        for (strategy, tol) in
            [(RectStrategy::Mis, 0.01), (RectStrategy::NeeOnly, 0.01), (RectStrategy::BsdfOnly, 0.03)]
        {
            let film = render_with_strategy(&scene, &accel, &camera, &s, strategy).unwrap();
            let pts = centre_points(&film, &camera);
            let want: f64 = pts.iter().map(|p| rect_lit(p.unwrap(), f64::from(w), 1.0, 4.0, 0.5)).sum::<f64>() / 64.0;
            let got: f64 = film.beauty.iter().map(|p| f64::from(p[0])).sum::<f64>() / 64.0;
            assert!((got - want).abs() < tol * want, "w {w} {strategy:?}: {got} vs {want}");
        }
    }
}

#[test]
fn overflowing_samples_are_dropped_and_counted() {
    let mut scene = empty_scene(0.5);
    scene.ground = Some(GroundPlane { height: 0.0, albedo: Vec3::splat(0.5) });
    scene.lights =
        vec![Light::Rect { center: Vec3::Y, u: 4.0 * Vec3::X, v: 4.0 * Vec3::Z, radiance: Vec3::splat(f32::MAX) }];
    let accel = SceneAccel::build(&scene).unwrap();
    let camera = look(Vec3::new(0.0, 0.5, 3.0), Vec3::ZERO, 2.0);
    let film = render(&scene, &accel, &camera, &settings(2, 2, 4, 3)).unwrap();
    assert!(film.stats.nonfinite_samples > 0);
    assert!(film.beauty.iter().flatten().all(|v| v.is_finite()));
}

#[test]
fn bad_settings_and_scenes_are_errors() {
    let scene = busy_scene();
    let accel = SceneAccel::build(&scene).unwrap();
    let camera = look(Vec3::new(0.0, 1.0, 5.0), Vec3::ZERO, 45.0);
    let err = render(&scene, &accel, &camera, &settings(0, 4, 1, 1)).unwrap_err();
    assert!(err.to_string().contains("width"), "{err}");
    let err = render(&scene, &accel, &camera, &settings(4, 4, 0, 1)).unwrap_err();
    assert!(err.to_string().contains("spp"), "{err}");
    let bad_cam = Camera { fov_y_deg: -1.0, ..camera };
    assert!(render(&scene, &accel, &bad_cam, &settings(4, 4, 1, 1)).is_err());
    let mut bad = scene.clone();
    bad.lights.push(Light::Point { position: Vec3::NAN, intensity: Vec3::ONE });
    let err = render(&bad, &accel, &camera, &settings(4, 4, 1, 1)).unwrap_err();
    assert!(err.to_string().contains("light #3"), "{err}");
    let mut bad = scene.clone();
    bad.materials.clear();
    assert!(matches!(render(&bad, &accel, &camera, &settings(4, 4, 1, 1)), Err(RenderError::AccelMismatch { .. })));
    let mut bad = scene;
    bad.environment = Environment::Constant(Vec3::splat(f32::INFINITY));
    assert!(render(&bad, &accel, &camera, &settings(4, 4, 1, 1)).is_err());
}

#[test]
fn face_channels_reach_the_film_from_the_centre_hit() {
    // Two quads side by side seen from above: the left one flags its triangles, the right
    // one has no channels; the ground under both and the sky around hold 0.
    let mut scene = empty_scene(0.5);
    let mut left = floor_quad("left", 0.0, 0.5);
    left.positions.iter_mut().for_each(|p| p.x -= 0.6);
    left.face_channels = vec![
        crate::FaceChannel { name: "check.intersection".into(), values: vec![1.0, 1.0] },
        crate::FaceChannel { name: "check.volume".into(), values: vec![-0.25, 0.5] },
    ];
    let mut right = floor_quad("right", 0.0, 0.5);
    right.positions.iter_mut().for_each(|p| p.x += 0.6);
    scene.meshes = vec![left, right];
    let accel = SceneAccel::build(&scene).unwrap();
    assert_eq!(accel.face_channel_names(), ["check.intersection", "check.volume"]);
    let camera = Camera::look_at(Vec3::new(0.0, 4.0, 0.0), Vec3::ZERO, Vec3::NEG_Z, 40.0);
    let film = render(&scene, &accel, &camera, &settings(24, 12, 1, 1)).unwrap();
    let names: Vec<&str> = film.face_channels.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(names, ["check.intersection", "check.volume"]);
    let (mut left_px, mut right_px) = (0, 0);
    for i in 0..film.pixel_count() {
        let (flag, vol) = (film.face_channels[0].values[i], film.face_channels[1].values[i]);
        match film.mesh_id[i] {
            0 => {
                left_px += 1;
                assert_eq!(flag, 1.0);
                assert!(vol == -0.25 || vol == 0.5, "{vol}");
            }
            _ => {
                right_px += usize::from(film.mesh_id[i] == 1);
                assert_eq!((flag, vol), (0.0, 0.0), "pixel {i}");
            }
        }
    }
    assert!(left_px > 10 && right_px > 10, "{left_px} {right_px}");
    // Both triangles of the left quad show up.
    assert!(film.face_channels[1].values.contains(&-0.25) && film.face_channels[1].values.contains(&0.5));
}

// Render tests of one feature each.
mod camera;
mod lights;
mod materials;
mod stages;
