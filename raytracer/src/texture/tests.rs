use super::*;

/// A 2x2 texture: red, green / blue, white (top row first), each channel byte `v`.
fn quad(v: u8, wrap: WrapMode, filter: TextureFilter) -> Texture {
    let rgba: Vec<u8> = [[v, 0, 0, 255], [0, v, 0, 255], [0, 0, v, 255], [v, v, v, 0]].concat();
    Texture::new(2, 2, rgba.into(), wrap, wrap, filter).unwrap()
}

#[test]
fn srgb_decoding_matches_the_standard() {
    let t = srgb_table();
    assert_eq!(t[0], 0.0);
    assert_eq!(t[255], 1.0);
    // Linear segment: 10/255 = 0.0392 <= 0.04045.
    assert!((t[10] - (10.0 / 255.0 / 12.92) as f32).abs() < 1e-9);
    // Published values of the sRGB curve.
    assert!((t[128] - 0.215_860_5).abs() < 1e-6, "{}", t[128]);
    assert!((t[188] - 0.502_886).abs() < 1e-5, "{}", t[188]);
    let tex = quad(128, WrapMode::Repeat, TextureFilter::Nearest);
    let s = tex.sample(Vec2::new(0.25, 0.25), ColorSpace::Srgb);
    assert_eq!(s, Vec4::new(t[128], 0.0, 0.0, 1.0));
    let l = tex.sample(Vec2::new(0.25, 0.25), ColorSpace::Linear);
    assert_eq!(l, Vec4::new(128.0 / 255.0, 0.0, 0.0, 1.0));
}

#[test]
fn nearest_and_wrap_modes() {
    let red = Vec4::new(1.0, 0.0, 0.0, 1.0);
    let green = Vec4::new(0.0, 1.0, 0.0, 1.0);
    let blue = Vec4::new(0.0, 0.0, 1.0, 1.0);
    let s = |mode, u: f32, v: f32| quad(255, mode, TextureFilter::Nearest).sample(Vec2::new(u, v), ColorSpace::Linear);
    // Inside: row 0 is the top of the image (v in [0, 1/2)).
    assert_eq!(s(WrapMode::Repeat, 0.25, 0.25), red);
    assert_eq!(s(WrapMode::Repeat, 0.75, 0.25), green);
    assert_eq!(s(WrapMode::Repeat, 0.25, 0.75), blue);
    // u = 1.25: repeat -> texel 0 (red), clamp -> texel 1 (green), mirror -> texel 1.
    assert_eq!(s(WrapMode::Repeat, 1.25, 0.25), red);
    assert_eq!(s(WrapMode::ClampToEdge, 1.25, 0.25), green);
    assert_eq!(s(WrapMode::MirroredRepeat, 1.25, 0.25), green);
    // u = 1.75: repeat -> texel 1, mirror -> texel 0 (2w - 1 - 3 = 0).
    assert_eq!(s(WrapMode::Repeat, 1.75, 0.25), green);
    assert_eq!(s(WrapMode::MirroredRepeat, 1.75, 0.25), red);
    // Negative: u = -0.25 -> texel -1: repeat 1, clamp 0, mirror 0.
    assert_eq!(s(WrapMode::Repeat, -0.25, 0.25), green);
    assert_eq!(s(WrapMode::ClampToEdge, -0.25, 0.25), red);
    assert_eq!(s(WrapMode::MirroredRepeat, -0.25, 0.25), red);
    // Huge and non-finite coordinates do not panic.
    let _ = s(WrapMode::MirroredRepeat, 1e30, -1e30);
    assert_eq!(s(WrapMode::Repeat, f32::NAN, 0.25), red);
}

#[test]
fn bilinear_interpolates_between_texel_centres() {
    let tex = quad(255, WrapMode::ClampToEdge, TextureFilter::Linear);
    // At a texel centre: exactly that texel.
    assert_eq!(tex.sample(Vec2::new(0.25, 0.25), ColorSpace::Linear), Vec4::new(1.0, 0.0, 0.0, 1.0));
    // Half way between red and green centres (u = 0.5): equal mix.
    let m = tex.sample(Vec2::new(0.5, 0.25), ColorSpace::Linear);
    assert!((m - Vec4::new(0.5, 0.5, 0.0, 1.0)).abs().max_element() < 1e-6, "{m}");
    // A quarter of the way (u = 0.375): 3/4 red, 1/4 green.
    let q = tex.sample(Vec2::new(0.375, 0.25), ColorSpace::Linear);
    assert!((q - Vec4::new(0.75, 0.25, 0.0, 1.0)).abs().max_element() < 1e-6, "{q}");
    // The image centre: mean of the four texels.
    let c = tex.sample(Vec2::splat(0.5), ColorSpace::Linear);
    assert!((c - Vec4::new(0.5, 0.5, 0.5, 0.75)).abs().max_element() < 1e-6, "{c}");
    // Clamp beyond the edge: the edge texel.
    assert_eq!(tex.sample(Vec2::new(-3.0, 0.25), ColorSpace::Linear), Vec4::new(1.0, 0.0, 0.0, 1.0));
    // Repeat at u = 0 mixes the last column (green) with the first (red).
    let r = quad(255, WrapMode::Repeat, TextureFilter::Linear).sample(Vec2::new(0.0, 0.25), ColorSpace::Linear);
    assert!((r - Vec4::new(0.5, 0.5, 0.0, 1.0)).abs().max_element() < 1e-6, "{r}");
    // sRGB filtering happens after decoding: mid-way between 128 and 0 is half of 0.2159.
    let d = quad(128, WrapMode::ClampToEdge, TextureFilter::Linear).sample(Vec2::new(0.5, 0.25), ColorSpace::Srgb);
    assert!((d.x - 0.5 * srgb_table()[128]).abs() < 1e-6, "{d}");
}

#[test]
fn bad_sizes_are_rejected_and_mean_is_exact() {
    let f = TextureFilter::Linear;
    assert!(Texture::new(0, 1, Arc::from(vec![]), WrapMode::Repeat, WrapMode::Repeat, f).is_err());
    let err = Texture::new(2, 2, Arc::from(vec![0u8; 15]), WrapMode::Repeat, WrapMode::Repeat, f).unwrap_err();
    assert!(err.to_string().contains("needs 16 bytes"), "{err}");
    let m = quad(255, WrapMode::Repeat, f).mean_rgb(ColorSpace::Linear);
    assert!((m - Vec3::splat(0.5)).abs().max_element() < 1e-6, "{m}");
}
