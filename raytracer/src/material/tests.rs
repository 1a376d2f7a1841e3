use super::*;

#[test]
fn eval_matches_sample() {
    let n = Vec3::new(0.2, 0.9, -0.1).normalize();
    let bsdf = DiffuseBsdf::new(Vec3::splat(0.5), n, n);
    for i in 0..64 {
        let u = Vec2::new((i % 8) as f32 / 8.0 + 0.06, (i / 8) as f32 / 8.0 + 0.06);
        let s = bsdf.sample(u).unwrap();
        let (f_cos, pdf) = bsdf.eval(s.wi).unwrap();
        assert!((pdf - s.pdf).abs() < 1e-3 * pdf.max(1.0), "{pdf} {}", s.pdf);
        assert!((f_cos / pdf - s.weight).abs().max_element() < 1e-3);
    }
    assert!(bsdf.eval(-n).is_none());
}

#[test]
fn bad_albedo_is_rejected() {
    let ok = Material::Diffuse { albedo: Vec3::splat(0.5) };
    assert!(validate_materials(&[ok], &[]).is_ok());
    for a in [Vec3::splat(1.5), Vec3::new(0.5, -0.1, 0.5), Vec3::new(f32::NAN, 0.0, 0.0)] {
        let err = validate_materials(&[ok, Material::Diffuse { albedo: a }], &[]).unwrap_err();
        assert!(err.to_string().contains("material #1"), "{err}");
    }
    let mr = |base_color: Vec3, metallic: f32, roughness: f32| Material::MetallicRoughness {
        base_color,
        metallic,
        roughness,
    };
    assert!(validate_materials(&[mr(Vec3::splat(0.5), 1.0, 0.0)], &[]).is_ok());
    for (m, needle) in [
        (mr(Vec3::splat(1.5), 0.0, 0.5), "base_color"),
        (mr(Vec3::ONE, -0.1, 0.5), "metallic"),
        (mr(Vec3::ONE, 0.0, f32::NAN), "roughness"),
    ] {
        let err = validate_materials(&[m], &[]).unwrap_err().to_string();
        assert!(err.contains(needle), "{err}");
    }
}

#[test]
fn ggx_bsdf_sample_weight_is_eval_over_pdf_in_world_space() {
    let n = Vec3::new(0.3, 0.8, 0.2).normalize();
    let m = Material::MetallicRoughness { base_color: Vec3::new(0.8, 0.5, 0.2), metallic: 0.7, roughness: 0.4 };
    let wo = Vec3::new(-0.2, 0.9, 0.5).normalize();
    let bsdf = Bsdf::new(&m, wo, n, n);
    let mut count = 0;
    for i in 0..64 {
        let u = Vec2::new((i % 8) as f32 / 8.0 + 0.06, (i / 8) as f32 / 8.0 + 0.06);
        let Some(s) = bsdf.sample(u) else { continue };
        count += 1;
        assert!(s.wi.dot(n) > 0.0);
        let (f_cos, pdf) = bsdf.eval(s.wi).unwrap();
        assert!((pdf - s.pdf).abs() < 1e-4 * pdf.max(1.0));
        assert!((f_cos / pdf - s.weight).abs().max_element() < 1e-4);
    }
    assert!(count > 50);
    assert!(bsdf.eval(-n).is_none());
}
