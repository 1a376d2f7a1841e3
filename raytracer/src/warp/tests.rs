use super::*;

fn grid(n: u32) -> impl Iterator<Item = Vec2> {
    (0..n * n).map(move |i| Vec2::new(((i % n) as f32 + 0.5) / n as f32, ((i / n) as f32 + 0.5) / n as f32))
}

#[test]
fn cosine_hemisphere_integrates_cosine() {
    // E[cos / pdf] = pi (the integral of cos over the hemisphere).
    let n = 128;
    let mut sum = 0.0f64;
    for u in grid(n) {
        let w = cosine_hemisphere(u);
        assert!((w.length() - 1.0).abs() < 1e-4 && w.z >= 0.0);
        sum += f64::from(w.z / cosine_hemisphere_pdf(w.z).max(1e-12));
    }
    let mean = sum / f64::from(n * n);
    assert!((mean - std::f64::consts::PI).abs() < 1e-2, "{mean}");
}

#[test]
fn cone_stays_in_the_cone() {
    let theta_max = 0.3f32;
    let omc = 2.0 * (theta_max * 0.5).sin().powi(2);
    for u in grid(32) {
        let w = uniform_cone(u, omc);
        assert!((w.length() - 1.0).abs() < 1e-5);
        assert!(w.z >= theta_max.cos() - 1e-5);
    }
}

#[test]
fn power_heuristic_sums_to_one() {
    let (a, b) = (0.3, 1.7);
    assert!((power_heuristic(a, b) + power_heuristic(b, a) - 1.0).abs() < 1e-6);
    assert_eq!(power_heuristic(f32::INFINITY, 1.0), 1.0);
    assert_eq!(power_heuristic(0.0, 0.0), 0.0);
}

#[test]
fn quarter_sin_cos_matches_f64_and_the_disk_stays_a_disk() {
    for i in -1000..=1000 {
        let a = std::f32::consts::FRAC_PI_4 * i as f32 / 1000.0;
        let (s, c) = sin_cos_quarter(a);
        let (s64, c64) = f64::from(a).sin_cos();
        assert!((f64::from(s) - s64).abs() < 3e-7 && (f64::from(c) - c64).abs() < 3e-7, "{a}: {s} {c}");
    }
    // Every point of the square lands in the unit disk, the square's edge on its edge.
    for u in grid(64).chain([Vec2::new(0.0, 0.3), Vec2::new(1.0, 1.0), Vec2::new(0.5, 0.0)]) {
        let d = concentric_disk(u);
        assert!(d.length() <= 1.0 + 1e-6, "{u} -> {d}");
        let o = 2.0 * u - Vec2::ONE;
        if o.x.abs().max(o.y.abs()) == 1.0 {
            assert!((d.length() - 1.0).abs() < 1e-6, "{u} -> {d}");
        }
    }
}
