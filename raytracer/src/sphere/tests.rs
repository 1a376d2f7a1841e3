use super::*;
use crate::geometry::make_ray;

fn grid(n: u32) -> impl Iterator<Item = Vec2> {
    (0..n * n).map(move |i| Vec2::new(((i % n) as f32 + 0.5) / n as f32, ((i / n) as f32 + 0.5) / n as f32))
}

#[test]
fn cone_samples_hit_the_visible_side_and_match_the_pdf() {
    let s = SphereShape { center: Vec3::new(0.3, 2.0, -0.4), radius: 0.5 };
    for p in [Vec3::ZERO, Vec3::new(0.3, 200.0, -0.4), Vec3::new(5.0, 2.0, 1.0)] {
        for u in grid(8) {
            let sp = s.sample(p, u).unwrap();
            let y = p + sp.dist * sp.wi;
            assert!((y.distance(s.center) - s.radius).abs() < 1e-4 * s.radius.max(1.0));
            assert!(sp.front && sp.wi.dot(y - s.center) < 0.0, "the sampled point faces the receiver");
            let (t, front) = s.intersect(&make_ray(p, sp.wi, f32::INFINITY)).unwrap();
            assert!(front);
            assert!((t - sp.dist).abs() < 1e-4 * t, "{t} vs {}", sp.dist);
            assert!((s.pdf(p, sp.wi, t) - sp.pdf).abs() <= 1e-6 * sp.pdf);
        }
    }
}

#[test]
fn solid_angle_of_the_cone_is_covered() {
    // E[1 / pdf] = solid angle = 2 pi (1 - cos theta_max), also for a tiny, far sphere.
    for (r, d) in [(0.5f32, 2.0f32), (0.01, 50.0)] {
        let s = SphereShape { center: Vec3::new(0.0, d, 0.0), radius: r };
        let mut sum = 0.0f64;
        for u in grid(16) {
            sum += 1.0 / f64::from(s.sample(Vec3::ZERO, u).unwrap().pdf);
        }
        let omega = sum / 256.0;
        let theta_max = f64::from(r / d).asin();
        let want = 2.0 * std::f64::consts::PI * (1.0 - theta_max.cos());
        assert!((omega - want).abs() < 1e-3 * want, "{r} {d}: {omega} vs {want}");
    }
}

#[test]
fn inside_the_sphere_samples_by_area() {
    let s = SphereShape { center: Vec3::ZERO, radius: 1.0 };
    let p = Vec3::new(0.2, -0.1, 0.3);
    // E[1 / pdf] over area samples = the full sphere of directions, 4 pi.
    let mut sum = 0.0f64;
    for u in grid(64) {
        let sp = s.sample(p, u).unwrap();
        let (t, front) = s.intersect(&make_ray(p, sp.wi, f32::INFINITY)).unwrap();
        assert!(!front && !sp.front, "from inside only the back of the surface is seen");
        assert!((t - sp.dist).abs() < 1e-4 * t);
        assert!((s.pdf(p, sp.wi, t) - sp.pdf).abs() <= 1e-3 * sp.pdf);
        sum += 1.0 / f64::from(sp.pdf);
    }
    let omega = sum / 4096.0;
    assert!((omega - 4.0 * std::f64::consts::PI).abs() < 0.02, "{omega}");
}

#[test]
fn rays_miss_beside_and_behind() {
    let s = SphereShape { center: Vec3::new(0.0, 0.0, -5.0), radius: 1.0 };
    assert!(s.intersect(&make_ray(Vec3::new(1.01, 0.0, 0.0), Vec3::NEG_Z, f32::INFINITY)).is_none());
    assert!(s.intersect(&make_ray(Vec3::ZERO, Vec3::Z, f32::INFINITY)).is_none());
    assert!(s.intersect(&make_ray(Vec3::ZERO, Vec3::NEG_Z, 3.9)).is_none());
    let (t, front) = s.intersect(&make_ray(Vec3::ZERO, Vec3::NEG_Z, f32::INFINITY)).unwrap();
    assert!((t - 4.0).abs() < 1e-5 && front);
}
