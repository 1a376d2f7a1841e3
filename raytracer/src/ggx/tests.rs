use super::*;

fn dir(theta: f32) -> Vec3 {
    Vec3::new(theta.sin(), 0.0, theta.cos())
}

/// Directional albedo `int f cos dwi` by importance sampling, with `n x n` stratified samples.
fn albedo_sampled(g: &Ggx, wo: Vec3, n: usize) -> Vec3 {
    let mut sum = Vec3::ZERO;
    for i in 0..n {
        for j in 0..n {
            let u = Vec2::new((i as f32 + 0.5) / n as f32, (j as f32 + 0.5) / n as f32);
            if let Some(wi) = g.sample(wo, u)
                && let Some((f, pdf)) = g.eval(wo, wi)
            {
                sum += f / pdf;
            }
        }
    }
    sum / (n * n) as f32
}

/// `(int f cos dwi, int pdf dwi)` by a midpoint rule over (theta, phi), independent of
/// sampling: d omega = sin theta d theta d phi.
fn quadrature(g: &Ggx, wo: Vec3, n: usize) -> (Vec3, f32) {
    let (mut f_sum, mut pdf_sum) = (Vec3::ZERO, 0.0f64);
    let (dt, dp) = (0.5 * PI / n as f32, 2.0 * PI / (4 * n) as f32);
    for i in 0..n {
        let theta = (i as f32 + 0.5) * dt;
        let (s, z) = theta.sin_cos();
        for j in 0..4 * n {
            let phi = (j as f32 + 0.5) * dp;
            if let Some((f, pdf)) = g.eval(wo, Vec3::new(s * phi.cos(), s * phi.sin(), z)) {
                f_sum += f * s;
                pdf_sum += f64::from(pdf * s);
            }
        }
    }
    (f_sum * dt * dp, pdf_sum as f32 * dt * dp)
}

fn albedo_quadrature(g: &Ggx, wo: Vec3, n: usize) -> Vec3 {
    quadrature(g, wo, n).0
}

#[test]
fn sampling_density_matches_eval_and_integrates_to_one() {
    for (m, r) in [(0.0, 0.5), (1.0, 0.3), (0.5, 0.8)] {
        let g = Ggx::new(Vec3::new(0.9, 0.6, 0.3), m, r);
        for theta in [0.1f32, 0.7, 1.3] {
            let wo = dir(theta);
            let a = albedo_sampled(&g, wo, 256);
            let (b, total) = quadrature(&g, wo, 500);
            assert!((a - b).abs().max_element() < 0.01, "m {m} r {r} theta {theta}: {a} vs {b}");
            // The specular part's visible-normal reflections can point below the horizon
            // (those samples are rejected, more so at grazing `wo`), so the pdf
            // integrates to at most 1.
            let floor = if theta < 0.5 && r < 0.6 { 0.97 } else { 1.0 - g.p_spec() };
            assert!(total <= 1.005 && total > floor, "m {m} r {r} theta {theta}: pdf integrates to {total}");
        }
    }
}

#[test]
fn directional_albedo_is_bounded() {
    // White, non-absorbing metal: energy loss grows with roughness, never a gain.
    let mut last = 1.0;
    for (r, min, max) in [(0.05, 0.995, 1.0), (0.3, 0.98, 1.0), (0.6, 0.81, 0.84), (1.0, 0.30, 0.315)] {
        let g = Ggx::new(Vec3::ONE, 1.0, r);
        // Importance sampling resolves the near-delta lobe at low roughness.
        let e = albedo_sampled(&g, dir(0.0), 512).x;
        assert!(e <= max + 2e-3 && e >= min, "roughness {r}: {e}");
        assert!(e <= last + 2e-3);
        last = e;
    }
    // White dielectric: diffuse plus specular stays below one at every angle.
    for theta in [0.0f32, 0.8, 1.4] {
        let e = albedo_quadrature(&Ggx::new(Vec3::ONE, 0.0, 0.5), dir(theta), 300).x;
        assert!(e <= 1.0 + 2e-3 && e > 0.7, "theta {theta}: {e}");
    }
}

#[test]
fn below_horizon_is_black() {
    let g = Ggx::new(Vec3::ONE, 0.0, 0.5);
    assert!(g.eval(dir(0.3), Vec3::new(0.0, 0.0, -1.0)).is_none());
    assert!(g.eval(Vec3::new(0.0, 0.0, -1.0), dir(0.3)).is_none());
    assert!(g.sample(Vec3::new(0.0, 0.0, -1.0), Vec2::splat(0.3)).is_none());
}
