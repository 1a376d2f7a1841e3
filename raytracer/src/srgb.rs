//! The sRGB transfer curve (IEC 61966-2-1), the one place it is written: decoding texture
//! bytes, encoding the PNG previews, and the golden cases' display-referred frames (through
//! `jobs`) all use it.
//!
//! Decoding: `c <= 0.04045 ? c / 12.92 : ((c + 0.055) / 1.055)^2.4`; encoding is its inverse,
//! `x <= 0.0031308 ? 12.92 x : 1.055 x^(1/2.4) - 0.055`. Each is given at the precision its
//! callers have always computed it in, so the bits of every output stay as they were.

/// Decodes an sRGB-encoded value in [0, 1] to linear (f64, so that a table of it is exact to
/// f32 rounding).
pub fn decode(c: f64) -> f64 {
    if c <= 0.04045 { c / 12.92 } else { ((c + 0.055) / 1.055).powf(2.4) }
}

/// Encodes a linear value in [0, 1] (f32 arithmetic: the PNG previews).
pub fn encode_f32(c: f32) -> f32 {
    if c <= 0.003_130_8 { 12.92 * c } else { 1.055 * c.powf(1.0 / 2.4) - 0.055 }
}

/// Encodes a linear value, clamped to [0, 1] first (NaN becomes 0), in f64 arithmetic
/// rounded once to f32 (the golden frames' display-referred values).
pub fn encode_clamped(linear: f64) -> f32 {
    let x = if linear.is_nan() { 0.0 } else { linear.clamp(0.0, 1.0) };
    (if x <= 0.0031308 { 12.92 * x } else { 1.055 * x.powf(1.0 / 2.4) - 0.055 }) as f32
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_curve_meets_its_knee_and_end_points_and_round_trips() {
        assert_eq!(decode(0.0), 0.0);
        assert!((decode(1.0) - 1.0).abs() < 1e-12);
        assert!((encode_f32(0.003_130_8) - 0.040_45).abs() < 1e-4);
        assert_eq!(encode_clamped(f64::NAN), 0.0);
        assert_eq!(encode_clamped(7.0), encode_clamped(1.0));
        for i in 0..=100 {
            let c = f64::from(i) / 100.0;
            assert!((f64::from(encode_clamped(decode(c))) - c).abs() < 1e-6, "{c}");
            assert!((f64::from(encode_f32(decode(c) as f32)) - c).abs() < 1e-5, "{c}");
        }
    }
}
