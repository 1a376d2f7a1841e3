use super::*;
use crate::geometry::make_ray;

fn rect() -> PreparedLight {
    // 2 x 1 rect at y = 1 facing down (u x v = x x z... = -y).
    let l = Light::Rect {
        center: Vec3::Y,
        u: Vec3::new(2.0, 0.0, 0.0),
        v: Vec3::new(0.0, 0.0, 1.0),
        radiance: Vec3::splat(3.0),
    };
    prepare(&l, 0).unwrap()
}

#[test]
fn rect_sample_density_matches_pdf_and_intersection() {
    let light = rect();
    assert!((light.normal_at(Vec3::ZERO) - Vec3::NEG_Y).length() < 1e-6);
    let p = Vec3::new(0.3, 0.0, 0.2);
    let s = light.sample(p, Vec2::new(0.25, 0.75)).unwrap();
    let (t, front) = light.intersect(&make_ray(p, s.wi, f32::INFINITY)).unwrap();
    assert!(front);
    assert!((t - s.dist).abs() < 1e-5);
    let pdf = light.pdf(p, s.wi, t);
    assert!((pdf - s.mis_pdf.unwrap()).abs() < 1e-4 * pdf);
    // From above, the back side is hit and nothing is sampled.
    let above = Vec3::new(0.0, 2.0, 0.0);
    assert!(light.sample(above, Vec2::splat(0.5)).is_none());
    assert_eq!(light.intersect(&make_ray(above, Vec3::NEG_Y, f32::INFINITY)).map(|h| h.1), Some(false));
    // Outside the parallelogram.
    assert!(light.intersect(&make_ray(Vec3::new(1.1, 0.0, 0.0), Vec3::Y, f32::INFINITY)).is_none());
}

#[test]
fn sun_cone_radiance_integrates_to_irradiance() {
    let l = Light::Sun { direction: Vec3::NEG_Y, irradiance: Vec3::splat(2.0), angular_diameter_deg: 10.0 };
    let sun = prepare(&l, 0).unwrap();
    // E = mean over samples of L cos / pdf on a surface facing the sun.
    let mut e = 0.0;
    let n = 32;
    for i in 0..n * n {
        let u = Vec2::new(((i % n) as f32 + 0.5) / n as f32, ((i / n) as f32 + 0.5) / n as f32);
        let s = sun.sample(Vec3::ZERO, u).unwrap();
        e += s.li_over_pdf.x * s.wi.y;
    }
    e /= (n * n) as f32;
    assert!((e - 2.0).abs() < 2e-3, "{e}");
}

#[test]
fn bad_lights_are_rejected() {
    let bad = [
        Light::Rect { center: Vec3::ZERO, u: Vec3::X, v: Vec3::X, radiance: Vec3::ONE },
        Light::Point { position: Vec3::ZERO, intensity: Vec3::new(-1.0, 0.0, 0.0) },
        Light::Sun { direction: Vec3::ZERO, irradiance: Vec3::ONE, angular_diameter_deg: 0.5 },
        Light::Sun { direction: Vec3::Y, irradiance: Vec3::ONE, angular_diameter_deg: f32::NAN },
        Light::Sphere { center: Vec3::ZERO, radius: 0.0, radiance: Vec3::ONE },
        Light::Sphere { center: Vec3::INFINITY, radius: 1.0, radiance: Vec3::ONE },
        Light::Sphere { center: Vec3::ZERO, radius: 1.0, radiance: Vec3::splat(f32::NAN) },
    ];
    for (i, l) in bad.iter().enumerate() {
        let err = prepare_lights(&[Light::Point { position: Vec3::Y, intensity: Vec3::ONE }, *l]).unwrap_err();
        assert!(err.to_string().contains("light #1"), "{i}: {err}");
    }
}

#[test]
fn sphere_irradiance_matches_the_analytic_value() {
    // A sphere of radiance L seen from distance d fills a cone of sin(theta_max) = r / d;
    // on a surface facing its centre E = L pi sin^2(theta_max) = pi L (r / d)^2.
    for (r, d) in [(0.5f32, 2.0f32), (0.05, 3.0), (1.0, 1.001)] {
        let l = Light::Sphere { center: Vec3::new(0.0, d, 0.0), radius: r, radiance: Vec3::splat(3.0) };
        let light = prepare(&l, 0).unwrap();
        assert!(light.has_surface());
        let n = 32;
        let mut e = 0.0f64;
        for i in 0..n * n {
            let u = Vec2::new(((i % n) as f32 + 0.5) / n as f32, ((i / n) as f32 + 0.5) / n as f32);
            let s = light.sample(Vec3::ZERO, u).unwrap();
            e += f64::from(s.li_over_pdf.x * s.wi.y);
            // The BSDF side of MIS sees the same density at the hit.
            let (t, front) = light.intersect(&make_ray(Vec3::ZERO, s.wi, f32::INFINITY)).unwrap();
            assert!(front && (t - s.dist).abs() < 1e-3 * t, "{t} {}", s.dist);
            let pdf = s.mis_pdf.unwrap();
            assert!((light.pdf(Vec3::ZERO, s.wi, t) - pdf).abs() <= 1e-5 * pdf);
        }
        e /= f64::from(n * n);
        let want = std::f64::consts::PI * 3.0 * f64::from(r / d).powi(2);
        assert!((e - want).abs() < 2e-3 * want, "r {r} d {d}: {e} vs {want}");
    }
}

#[test]
fn inside_a_sphere_light_nothing_is_lit() {
    // The surface emits outward only; from inside its back is seen.
    let l = Light::Sphere { center: Vec3::ZERO, radius: 2.0, radiance: Vec3::ONE };
    let light = prepare(&l, 0).unwrap();
    let p = Vec3::new(0.5, 0.2, -0.3);
    for i in 0..16 {
        assert!(light.sample(p, Vec2::new((i as f32 + 0.5) / 16.0, 0.3)).is_none());
    }
    let (_, front) = light.intersect(&make_ray(p, Vec3::X, f32::INFINITY)).unwrap();
    assert!(!front);
    let n = light.normal_at(Vec3::new(0.0, 2.0, 0.0));
    assert!((n - Vec3::Y).length() < 1e-6);
}
