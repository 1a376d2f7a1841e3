//! Tests of the environment map: the direction convention, the sampling density, loading.

use super::*;
use crate::Environment;

/// A small map with varied texels: a bright one, dark ones, one black column.
fn test_map(w: u32, h: u32) -> EnvironmentMap {
    let texels = (0..w * h)
        .map(|i| {
            let (x, y) = (i % w, i / w);
            if x == 1 {
                [0.0; 3]
            } else if (x, y) == (w - 2, h / 3) {
                [50.0, 40.0, 30.0]
            } else {
                [0.1 + 0.05 * x as f32, 0.2 + 0.1 * y as f32, 0.3]
            }
        })
        .collect();
    EnvironmentMap::from_texels(w, h, texels).unwrap()
}

fn grid(n: u32) -> impl Iterator<Item = Vec2> {
    (0..n * n).map(move |i| Vec2::new(((i % n) as f32 + 0.5) / n as f32, ((i / n) as f32 + 0.5) / n as f32))
}

#[test]
fn mapping_follows_the_mitsuba_convention() {
    // Up, down, the image centre (+z), a quarter (+x), three quarters (-x), the seam (-z).
    let cases = [
        (Vec3::Y, None, Some(0.0)),
        (Vec3::NEG_Y, None, Some(1.0)),
        (Vec3::Z, Some(0.5), Some(0.5)),
        (Vec3::X, Some(0.25), Some(0.5)),
        (Vec3::NEG_X, Some(0.75), Some(0.5)),
    ];
    for (d, u, v) in cases {
        let uv = dir_to_uv(d);
        if let Some(u) = u {
            assert!((uv.x - u).abs() < 1e-6, "{d}: {uv}");
        }
        assert!((uv.y - v.unwrap()).abs() < 1e-6, "{d}: {uv}");
    }
    let seam = dir_to_uv(Vec3::NEG_Z).x;
    assert!(!(1e-6..=1.0 - 1e-6).contains(&seam), "{seam}");
    // uv_to_dir inverts dir_to_uv.
    for uv in grid(9) {
        let (d, s) = uv_to_dir(uv);
        assert!((d.length() - 1.0).abs() < 1e-5 && (s - (PI * uv.y).sin()).abs() < 1e-6);
        assert!((dir_to_uv(d) - uv).abs().max_element() < 1e-5, "{uv} -> {d} -> {}", dir_to_uv(d));
    }
}

#[test]
fn texels_are_looked_up_by_direction_and_rotation() {
    // 4 x 2: columns u in [0, 1/4), ..., rows top (+y) and bottom (-y).
    let texels: Vec<[f32; 3]> = (0..8).map(|i| [i as f32, 0.0, 0.0]).collect();
    let mut map = EnvironmentMap::from_texels(4, 2, texels).unwrap();
    let up_x = Vec3::new(1.0, 0.3, 0.01); // u just above 1/4 (+x, toward +z), top row
    assert_eq!(map.radiance(up_x).x, 1.0);
    assert_eq!(map.radiance(Vec3::new(-1.0, -0.3, 0.01)).x, 6.0); // u just below 3/4, bottom
    map.intensity = 2.0;
    // Rotated by +90 degrees about +y, the map's +z (the image centre) is at world +x.
    map.rotation_deg = 90.0;
    let centre = Vec3::new(1.0, 0.2, 0.01); // map (-0.01, 0.2, 1): u just above 1/2, top row
    assert_eq!(map.radiance(centre).x, 2.0 * 2.0);
    let env = Environment::Map(map.clone());
    let light = EnvironmentLight::new(&env).unwrap();
    assert_eq!(light.radiance(centre.normalize()), map.radiance(centre));
}

#[test]
fn density_integrates_to_one_and_matches_the_samples() {
    let mut map = test_map(8, 6);
    map.rotation_deg = 30.0;
    let env = Environment::Map(map.clone());
    let light = EnvironmentLight::new(&env).unwrap();
    let m = light.sampled().unwrap();

    // Midpoint rule over (theta, phi), on a grid not aligned with the texels.
    let (nt, np) = (301, 607);
    let mut integral = 0.0f64;
    for j in 0..nt {
        let theta = PI * (j as f32 + 0.5) / nt as f32;
        for i in 0..np {
            let phi = 2.0 * PI * (i as f32 + 0.5) / np as f32;
            let d = Vec3::new(theta.sin() * phi.cos(), theta.cos(), theta.sin() * phi.sin());
            integral += f64::from(m.pdf(d) * theta.sin());
        }
    }
    integral *= f64::from(PI / nt as f32) * f64::from(2.0 * PI / np as f32);
    assert!((integral - 1.0).abs() < 5e-3, "{integral}");

    // Histogram of sampled directions over the texels vs the expected share pdf_cell / (W H);
    // each sample's density equals the density of its direction (what escaped rays use).
    let (w, h) = (8usize, 6usize);
    let n = 128;
    let mut counts = vec![0usize; w * h];
    for u in grid(n) {
        let s = m.sample(u).unwrap();
        let local = m.to_local * s.wi;
        let (col, row, _) = map.texel_of(local);
        counts[row * w + col] += 1;
        let pdf = s.mis_pdf.unwrap();
        assert!((m.pdf(s.wi) - pdf).abs() <= 1e-3 * pdf, "{u}: {} vs {pdf}", m.pdf(s.wi));
        assert_eq!(s.li_over_pdf, map.radiance(s.wi) / pdf);
    }
    let mut chi2 = 0.0;
    for (k, &c) in counts.iter().enumerate() {
        let expected = f64::from(map.data.distribution.pdf_cell(k % w, k / w)) / (w * h) as f64 * f64::from(n * n);
        if k % w == 1 {
            assert_eq!(c, 0, "black column sampled");
            continue;
        }
        chi2 += (c as f64 - expected).powi(2) / expected;
    }
    // Below the chi-square 99.9% quantile for 41 degrees of freedom (~74; stratified samples
    // stay well under it); a density that does not describe the sampling (rows or columns
    // swapped, a texel index off by one) gives hundreds to thousands.
    assert!(chi2 < 74.0, "chi2 {chi2}, counts {counts:?}");
    // The bright texel gets the most samples.
    let brightest = counts.iter().enumerate().max_by_key(|(_, c)| **c).unwrap().0;
    assert_eq!(brightest, (h / 3) * w + (w - 2));
}

#[test]
fn a_constant_map_is_sampled_almost_uniformly() {
    // The sin(theta) weights cancel the lat-long Jacobian: away from the polar rows the
    // density of a constant map is 1 / (4 pi) up to the variation of sin(theta) inside a
    // row (here 5.6 degrees high: at most ~5%).
    let env = Environment::Map(EnvironmentMap::from_texels(64, 32, vec![[2.0; 3]; 64 * 32]).unwrap());
    let light = EnvironmentLight::new(&env).unwrap();
    for uv in grid(20) {
        let (d, _) = uv_to_dir(uv);
        if d.y.abs() < 0.7 {
            let ratio = light.sampled().unwrap().pdf(d) * 4.0 * PI;
            assert!((ratio - 1.0).abs() < 0.07, "{d}: {ratio}");
        }
    }
}

#[test]
fn one_lookup_gives_the_radiance_an_escaped_ray_sees() {
    // A rotated map of distinct texels: `radiance_and_pdf` must read the texel `radiance`
    // reads, in every direction, the poles and the seam included.
    let (w, h) = (16, 8);
    let texels: Vec<[f32; 3]> = (0..w * h).map(|i| [i as f32, 1.0, 0.5]).collect();
    let mut map = EnvironmentMap::from_texels(w, h, texels).unwrap();
    map.rotation_deg = 37.0;
    let env = Environment::Map(map);
    let light = EnvironmentLight::new(&env).unwrap();
    let mut dirs: Vec<Vec3> = grid(24).map(|uv| uv_to_dir(uv).0).collect();
    dirs.extend([Vec3::Y, Vec3::NEG_Y, Vec3::Z, Vec3::NEG_Z, Vec3::new(1e-7, 0.0, -1.0).normalize()]);
    for d in dirs {
        let (radiance, pdf) = light.sampled().unwrap().radiance_and_pdf(d);
        assert_eq!(radiance.to_array().map(f32::to_bits), light.radiance(d).to_array().map(f32::to_bits), "{d}");
        assert!(pdf >= 0.0 && pdf.is_finite(), "{d}: {pdf}");
    }
}

#[test]
fn bad_texels_are_named() {
    let err = EnvironmentMap::from_texels(2, 2, vec![[0.0; 3], [0.0; 3], [0.0, f32::NAN, 0.0], [0.0; 3]]).unwrap_err();
    assert!(err.to_string().contains("pixel (0, 1)") && err.to_string().contains("G = NaN"), "{err}");
    let err = EnvironmentMap::from_texels(1, 1, vec![[-1.0, 0.0, 0.0]]).unwrap_err();
    assert!(err.to_string().contains("R = -1"), "{err}");
    assert!(EnvironmentMap::from_texels(0, 1, vec![]).is_err());
    assert!(EnvironmentMap::from_texels(2, 1, vec![[1.0; 3]]).is_err());
    let mut map = EnvironmentMap::from_texels(1, 1, vec![[1.0; 3]]).unwrap();
    map.intensity = f32::INFINITY;
    assert!(EnvironmentLight::new(&Environment::Map(map.clone())).is_err());
    map.intensity = 1.0;
    map.rotation_deg = f32::NAN;
    assert!(EnvironmentLight::new(&Environment::Map(map)).is_err());
}

fn write_exr(path: &Path, w: usize, h: usize, names: [&str; 3], f: impl Fn(usize, usize) -> [f32; 3]) {
    use exr::prelude::*;
    let channels: Vec<AnyChannel<FlatSamples>> = (0..3)
        .map(|c| {
            let values: Vec<f32> = (0..w * h).map(|i| f(i % w, i / w)[c]).collect();
            AnyChannel::new(names[c], FlatSamples::F32(values))
        })
        .collect();
    let layer = Layer::new(
        (w, h),
        LayerAttributes::default(),
        Encoding::SMALL_LOSSLESS,
        AnyChannels::sort(channels.into_iter().collect()),
    );
    Image::from_layer(layer).write().to_file(path).unwrap();
}

#[test]
fn exr_files_load_with_any_rgb_layout() {
    let dir = tempfile::tempdir().unwrap();
    let value = |x: usize, y: usize| [x as f32, y as f32, 0.5];
    let plain = dir.path().join("plain.exr");
    write_exr(&plain, 4, 2, ["R", "G", "B"], value);
    let map = EnvironmentMap::load_exr(&plain).unwrap();
    assert_eq!((map.width(), map.height()), (4, 2));
    // Top row, u in [1/4, 1/2): texel (1, 0).
    assert_eq!(map.radiance(Vec3::new(1.0, 0.3, 0.01)), Vec3::new(1.0, 0.0, 0.5));
    let layered = dir.path().join("layered.exr");
    write_exr(&layered, 4, 2, ["sky.R", "sky.G", "sky.B"], value);
    assert_eq!(EnvironmentMap::load_exr(&layered).unwrap().data.texels, map.data.texels);
}

#[test]
fn bad_exr_files_name_the_file_and_the_problem() {
    let dir = tempfile::tempdir().unwrap();
    let no_blue = dir.path().join("no_blue.exr");
    write_exr(&no_blue, 2, 2, ["R", "G", "Y"], |_, _| [1.0; 3]);
    let err = EnvironmentMap::load_exr(&no_blue).unwrap_err().to_string();
    assert!(err.contains("no_blue.exr") && err.contains("no R, G and B channels (channels: G, R, Y)"), "{err}");
    let nan = dir.path().join("nan.exr");
    write_exr(&nan, 3, 2, ["R", "G", "B"], |x, y| if (x, y) == (2, 1) { [0.0, 0.0, f32::NAN] } else { [1.0; 3] });
    let err = EnvironmentMap::load_exr(&nan).unwrap_err().to_string();
    assert!(err.contains("nan.exr") && err.contains("pixel (2, 1)") && err.contains("B = NaN"), "{err}");
    let text = dir.path().join("sky.exr");
    std::fs::write(&text, "not an image").unwrap();
    let err = EnvironmentMap::load_exr(&text).unwrap_err().to_string();
    assert!(err.contains("sky.exr"), "{err}");
    let err = EnvironmentMap::load_exr(&dir.path().join("missing.exr")).unwrap_err().to_string();
    assert!(err.contains("missing.exr"), "{err}");
}
