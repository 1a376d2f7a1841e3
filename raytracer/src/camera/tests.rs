use super::*;

fn camera() -> Camera {
    Camera::look_at(Vec3::new(0.0, 0.0, 5.0), Vec3::ZERO, Vec3::Y, 90.0)
}

#[test]
fn centre_corners_and_handedness() {
    let c = CameraRays::new(&camera(), 200, 100).unwrap();
    let centre = c.direction(Vec2::new(100.0, 50.0));
    assert!((centre - Vec3::NEG_Z).length() < 1e-6);
    // Top-left raster corner: left (-x) and up (+y); aspect 2, tan(45 deg) = 1.
    let tl = c.direction(Vec2::ZERO);
    let expect = Vec3::new(-2.0, 1.0, -1.0).normalize();
    assert!((tl - expect).length() < 1e-6, "{tl}");
    // Image x to the right is world +x for a camera looking down -z.
    assert!(c.direction(Vec2::new(150.0, 50.0)).x > 0.0);
}

#[test]
fn degenerate_cameras_are_rejected() {
    let bad = [
        Camera { to: camera().from, ..camera() },
        Camera { up: Vec3::Z, ..camera() },
        Camera { fov_y_deg: 0.0, ..camera() },
        Camera { fov_y_deg: 180.0, ..camera() },
        Camera { from: Vec3::NAN, ..camera() },
    ];
    for cam in bad {
        assert!(CameraRays::new(&cam, 4, 4).is_err(), "{cam:?}");
    }
}

fn lens(aperture_radius: f32, focus_distance: f32) -> Camera {
    Camera { depth_of_field: Some(crate::DepthOfField { aperture_radius, focus_distance }), ..camera() }
}

#[test]
fn thin_lens_rays_meet_on_the_plane_of_focus() {
    // Camera at z = 5 looking down -z, focus 3: the plane z = 2.
    let c = CameraRays::new(&lens(0.25, 3.0), 200, 100).unwrap();
    let raster = Vec2::new(37.3, 80.9);
    let pinhole_dir = c.direction(raster);
    let target = c.origin() + pinhole_dir * (3.0 / pinhole_dir.dot(Vec3::NEG_Z));
    let mut spread: f32 = 0.0;
    for u in [Vec2::new(0.1, 0.2), Vec2::new(0.9, 0.5), Vec2::new(0.5, 0.5), Vec2::new(0.0, 0.99)] {
        let (o, d) = c.ray(raster, u);
        assert!((d.length() - 1.0).abs() < 1e-6);
        // The origin is on the lens disk: in the plane z = 5, within the radius.
        assert!((o.z - 5.0).abs() < 1e-6 && (o - c.origin()).length() <= 0.25 + 1e-6, "{o}");
        spread = spread.max((o - c.origin()).length());
        let hit = o + d * ((2.0 - o.z) / d.z);
        assert!((hit - target).length() < 1e-5, "{hit} vs {target}");
    }
    assert!(spread > 0.2, "lens samples should reach the rim, got {spread}");
    // The centre of the lens sample square is the centre of the lens: the pinhole ray.
    let (o, d) = c.ray(raster, Vec2::splat(0.5));
    assert_eq!(o, c.origin());
    assert!((d - pinhole_dir).length() < 1e-6);
}

#[test]
fn zero_aperture_takes_the_pinhole_path() {
    let pin = CameraRays::new(&camera(), 30, 20).unwrap();
    let zero = CameraRays::new(&lens(0.0, 1.0), 30, 20).unwrap();
    let raster = Vec2::new(3.25, 17.5);
    assert_eq!(zero.ray(raster, Vec2::new(0.9, 0.1)), (pin.origin(), pin.direction(raster)));
    assert_eq!(pin.ray(raster, Vec2::new(0.9, 0.1)), (pin.origin(), pin.direction(raster)));
}

#[test]
fn bad_depth_of_field_names_the_field() {
    for (cam, field) in [
        (lens(-0.1, 1.0), "aperture_radius"),
        (lens(f32::NAN, 1.0), "aperture_radius"),
        (lens(0.1, 0.0), "focus_distance"),
        (lens(0.1, f32::INFINITY), "focus_distance"),
    ] {
        let err = CameraRays::new(&cam, 4, 4).unwrap_err().to_string();
        assert!(err.contains(field), "{err}");
    }
}
