//! Render tests of the camera features: thin-lens depth of field (sharp at the focus
//! distance, circle of confusion as the thin-lens formula predicts) and motion blur over
//! scene slices (smearing, stratified slice choice, degenerate cases equal to `render`).

use glam::Vec3;

use crate::render::*;
use crate::{DepthOfField, Environment, Light, Material, TriangleMesh, fixtures::*};

fn settings(width: u32, height: u32, spp: u32, max_depth: u32) -> RenderSettings {
    RenderSettings { width, height, spp, max_depth, seed: 99, frame: 3 }
}

fn bits(f: &Film) -> Vec<u32> {
    f.beauty.iter().flatten().map(|v| v.to_bits()).collect()
}

#[test]
fn zero_aperture_is_bit_identical_to_the_pinhole() {
    let mut scene = empty_scene(0.6);
    scene.meshes.push(icosphere("ball", Vec3::ZERO, 1.0, 2, true));
    scene.environment = Environment::Constant(Vec3::new(0.2, 0.3, 0.4));
    scene.lights = vec![Light::Point { position: Vec3::new(2.0, 3.0, 2.0), intensity: Vec3::splat(10.0) }];
    let accel = SceneAccel::build(&scene).unwrap();
    let pinhole = Camera::look_at(Vec3::new(0.0, 0.5, 4.0), Vec3::ZERO, Vec3::Y, 40.0);
    let lens = Camera { depth_of_field: Some(DepthOfField { aperture_radius: 0.0, focus_distance: 2.5 }), ..pinhole };
    let s = settings(24, 20, 8, 4);
    let a = render(&scene, &accel, &pinhole, &s).unwrap();
    let b = render(&scene, &accel, &lens, &s).unwrap();
    assert_eq!(bits(&a), bits(&b));
    assert_eq!(a, b);
    // A real aperture changes the picture (the sphere is 4 units away, focus at 2.5).
    let c = Camera { depth_of_field: Some(DepthOfField { aperture_radius: 0.2, focus_distance: 2.5 }), ..pinhole };
    assert_ne!(bits(&a), bits(&render(&scene, &accel, &c, &s).unwrap()));
}

/// A small square emitter of half-size `half` facing a camera at the origin that looks
/// down -z, `z` units away, against a black sky.
fn emitter_at(z: f32, half: f32) -> Scene {
    let mut scene = empty_scene(0.5);
    scene.lights = vec![Light::Rect {
        center: Vec3::new(0.0, 0.0, -z),
        u: Vec3::X * (2.0 * half),
        v: Vec3::Y * (2.0 * half),
        radiance: Vec3::ONE,
    }];
    scene
}

/// Energy-weighted variance of the beauty's red channel along x, in pixels^2.
fn variance_x(film: &Film) -> f64 {
    let (mut w, mut sx, mut sxx) = (0.0, 0.0, 0.0);
    for (i, b) in film.beauty.iter().enumerate() {
        let x = f64::from(i as u32 % film.width) + 0.5;
        let v = f64::from(b[0]);
        w += v;
        sx += v * x;
        sxx += v * x * x;
    }
    assert!(w > 0.0, "the emitter is not in the picture");
    let mean = sx / w;
    sxx / w - mean * mean
}

#[test]
fn focus_plane_is_sharp_and_the_circle_of_confusion_matches_the_thin_lens() {
    // Emitter at depth 4, square of 0.05 (about 2 px). Image 96 px high, 30 degrees: the
    // image plane at distance 1 spans 2 tan(15 deg), so 1 unit there is `ppu` pixels.
    let (z, radius, fov, size) = (4.0f32, 0.1f32, 30.0f32, 96u32);
    let scene = emitter_at(z, 0.025);
    let accel = SceneAccel::build(&scene).unwrap();
    let ppu = f64::from(size) / (2.0 * f64::from((fov.to_radians() * 0.5).tan()));
    let cam = |dof| Camera { depth_of_field: dof, ..Camera::look_at(Vec3::ZERO, Vec3::NEG_Z, Vec3::Y, fov) };
    let s = settings(size, size, 256, 1);
    let pinhole = variance_x(&render(&scene, &accel, &cam(None), &s).unwrap());
    let focused = variance_x(
        &render(&scene, &accel, &cam(Some(DepthOfField { aperture_radius: radius, focus_distance: z })), &s).unwrap(),
    );
    // In focus: the footprint is the pinhole's (square plus the pixel box), no wider.
    assert!((focused - pinhole).abs() < 0.01 * pinhole, "focused {focused} vs pinhole {pinhole}");
    for focus in [2.0f32, 8.0] {
        let dof = DepthOfField { aperture_radius: radius, focus_distance: focus };
        let blurred = variance_x(&render(&scene, &accel, &cam(Some(dof)), &s).unwrap());
        // A uniform disk of radius R has variance R^2 / 4 along x; variances of the
        // convolved footprint add, so R = 2 sqrt(blurred - pinhole).
        let measured = 4.0 * (blurred - pinhole).max(0.0).sqrt();
        let predicted = 2.0 * f64::from(radius) * (1.0 / f64::from(z) - 1.0 / f64::from(focus)).abs() * ppu;
        assert!(predicted > 4.0, "{predicted}");
        let rel = (measured - predicted).abs() / predicted;
        assert!(rel < 0.03, "focus {focus}: circle of confusion {measured:.3} px, thin lens {predicted:.3} px");
    }
}

/// A 1 x 1 square facing +z, centred on (`x`, 0, 0).
fn square_at(x: f32) -> Scene {
    let mut scene = empty_scene(0.8);
    scene.materials = vec![Material::Diffuse { albedo: Vec3::splat(0.8) }];
    scene.meshes.push(TriangleMesh {
        name: "square".into(),
        positions: vec![
            Vec3::new(x - 0.5, -0.5, 0.0),
            Vec3::new(x + 0.5, -0.5, 0.0),
            Vec3::new(x + 0.5, 0.5, 0.0),
            Vec3::new(x - 0.5, 0.5, 0.0),
        ],
        indices: vec![[0, 1, 2], [0, 2, 3]],
        ..Default::default()
    });
    scene.environment = Environment::Constant(Vec3::splat(0.5));
    scene
}

#[test]
fn motion_blur_smears_a_moving_square() {
    // The square moves from x = -1 to x = +1 over 8 slices; the frame itself has it at 0.
    let camera = Camera::look_at(Vec3::new(0.0, 0.0, 5.0), Vec3::ZERO, Vec3::Y, 40.0);
    let frame = square_at(0.0);
    let frame_accel = SceneAccel::build(&frame).unwrap();
    let scenes: Vec<Scene> = (0..8).map(|k| square_at(-1.0 + 2.0 * (k as f32 + 0.5) / 8.0)).collect();
    let accels: Vec<SceneAccel> = scenes.iter().map(|s| SceneAccel::build(s).unwrap()).collect();
    let slices: Vec<SceneSlice> =
        scenes.iter().zip(&accels).map(|(scene, accel)| SceneSlice { scene, accel, camera: &camera }).collect();
    let fs = SceneSlice { scene: &frame, accel: &frame_accel, camera: &camera };
    let s = settings(64, 32, 32, 2);
    let sharp = render_motion(fs, &[], &s).unwrap();
    let blurred = render_motion(fs, &slices, &s).unwrap();
    let row = |f: &Film| -> Vec<f32> { (0..64).map(|x| f.beauty[f.index(x, 16)][3]).collect() };
    let partial = |a: &[f32]| a.iter().filter(|&&v| v > 0.02 && v < 0.98).count();
    let (sharp_row, blur_row) = (row(&sharp), row(&blurred));
    // Without blur only the two edge pixels may be partly covered.
    assert!(partial(&sharp_row) <= 2, "{sharp_row:?}");
    // The square is 1 wide and its centre sweeps 1.75: each side has a ramp of partly
    // covered pixels (about 8.8 px per unit at this distance).
    assert!(partial(&blur_row) >= 16, "{blur_row:?}");
    // Pixel 32 spans x in [0, 0.11]: the slices centred at -0.375 .. 0.375 (four of eight)
    // cover all of it and the others none, and each slice gets 4 of the 32 samples.
    assert_eq!(sharp_row[32], 1.0);
    assert_eq!(blur_row[32], 0.5);
    let covered = |a: &[f32]| a.iter().map(|&v| f64::from(v)).sum::<f64>();
    // Coverage is conserved: the blurred row integrates to the same square width.
    assert!((covered(&sharp_row) - covered(&blur_row)).abs() < 0.05 * covered(&sharp_row));
    // Alpha rises monotonically (up to sampling noise) on the left ramp.
    let left: Vec<f32> = blur_row[..32].to_vec();
    assert!(left.windows(4).all(|w| w[3] + 0.1 >= w[0]), "{left:?}");
    // The AOVs are the frame's: the mesh id covers only the frame's square.
    assert_eq!(blurred.mesh_id, sharp.mesh_id);
    assert_eq!(blurred.depth, sharp.depth);
}

#[test]
fn slices_are_stratified_per_pixel() {
    // Eight slices with sky radiance 0, 1, ..., 7 and nothing else: with 16 samples each
    // pixel sees every slice exactly twice, so every pixel is exactly 3.5.
    let camera = Camera::look_at(Vec3::ZERO, Vec3::NEG_Z, Vec3::Y, 40.0);
    let scenes: Vec<Scene> = (0..8)
        .map(|k| Scene { environment: Environment::Constant(Vec3::splat(k as f32)), ..empty_scene(0.5) })
        .collect();
    let accels: Vec<SceneAccel> = scenes.iter().map(|s| SceneAccel::build(s).unwrap()).collect();
    let slices: Vec<SceneSlice> =
        scenes.iter().zip(&accels).map(|(scene, accel)| SceneSlice { scene, accel, camera: &camera }).collect();
    let film = render_motion(slices[0], &slices, &settings(8, 8, 16, 1)).unwrap();
    for b in &film.beauty {
        assert_eq!(b[0], 3.5, "{b:?}");
    }
}

#[test]
fn degenerate_motion_is_the_still_render() {
    let mut scene = square_at(0.2);
    scene.lights = vec![Light::Point { position: Vec3::new(1.0, 2.0, 3.0), intensity: Vec3::splat(8.0) }];
    let accel = SceneAccel::build(&scene).unwrap();
    let camera = Camera::look_at(Vec3::new(0.3, 0.2, 4.0), Vec3::ZERO, Vec3::Y, 35.0);
    let s = settings(20, 16, 8, 3);
    let still = render(&scene, &accel, &camera, &s).unwrap();
    let frame = SceneSlice { scene: &scene, accel: &accel, camera: &camera };
    // One slice, the frame itself (steps = 1), and four identical slices (shutter = 0).
    let one = render_motion(frame, &[frame], &s).unwrap();
    let copies: Vec<SceneAccel> = (0..4).map(|_| SceneAccel::build(&scene).unwrap()).collect();
    let four: Vec<SceneSlice> =
        copies.iter().map(|accel| SceneSlice { scene: &scene, accel, camera: &camera }).collect();
    let zero_shutter = render_motion(frame, &four, &s).unwrap();
    assert_eq!(still, one);
    assert_eq!(bits(&still), bits(&zero_shutter));
    // A bad slice is reported with its index.
    let bad_cam = Camera { fov_y_deg: 0.0, ..camera };
    let bad = [frame, SceneSlice { camera: &bad_cam, ..frame }];
    let err = render_motion(frame, &bad, &s).unwrap_err().to_string();
    assert!(err.contains("motion slice 1") && err.contains("fov_y_deg"), "{err}");
}
