//! 8-bit PNG previews of the beauty pass.
//!
//! Per channel: `exposure * radiance`, then the ACES filmic curve fitted by Narkowicz 2015
//! ("ACES Filmic Tone Mapping Curve", <https://knarkowicz.wordpress.com/2016/01/06/aces-filmic-tone-mapping-curve/>)
//!
//! ```text
//! f(x) = x (2.51 x + 0.03) / (x (2.43 x + 0.59) + 0.14), clamped to [0, 1]
//! ```
//!
//! then the sRGB transfer function of IEC 61966-2-1 (`12.92 c` below 0.0031308, else
//! `1.055 c^(1/2.4) - 0.055`) and rounding to 8 bits. Narkowicz fitted the curve to ACES
//! with inputs pre-scaled by 0.6; pass `exposure = 0.6` to get his exact look, 1.0 is
//! slightly brighter.
//!
//! The preview is opaque RGB8: the beauty's RGB already contains the environment seen by
//! escaped camera rays, and a straight-alpha PNG would hide it where alpha (coverage) is 0.
//! Coverage is in the EXR's `A` channel.

use std::{io::Cursor, path::Path};

use ::image::{ImageFormat, RgbImage};

use crate::{Film, RenderError, output::atomic::write_atomically};

/// Writes a tone-mapped sRGB RGB8 preview of `film.beauty` to `path` (atomically).
///
/// `exposure` is a linear multiplier applied to the radiance before tone mapping (use
/// `2^stops` for photographic stops); it must be finite and non-negative.
pub fn write_png_preview(path: &Path, film: &Film, exposure: f32) -> Result<(), RenderError> {
    film.validate()?;
    if !(exposure.is_finite() && exposure >= 0.0) {
        return Err(RenderError::settings(format!("png exposure must be finite and non-negative, got {exposure}")));
    }
    let mut img = RgbImage::new(film.width, film.height);
    for (px, b) in img.pixels_mut().zip(&film.beauty) {
        let c = |v: f32| to_u8(srgb_encode(aces_narkowicz(exposure * v)));
        px.0 = [c(b[0]), c(b[1]), c(b[2])];
    }
    let mut bytes = Cursor::new(Vec::new());
    img.write_to(&mut bytes, ImageFormat::Png)
        .map_err(|source| RenderError::Png { path: path.to_path_buf(), source })?;
    write_atomically(path, bytes.get_ref())
}

/// Narkowicz's fit of the ACES RRT + ODT, output in [0, 1]. NaN maps to 0.
pub(crate) fn aces_narkowicz(x: f32) -> f32 {
    let x = x.max(0.0); // Also maps NaN to 0.
    let (a, b, c, d, e) = (2.51, 0.03, 2.43, 0.59, 0.14);
    let y = (x * (a * x + b)) / (x * (c * x + d) + e);
    if y.is_nan() { 1.0 } else { y.clamp(0.0, 1.0) } // NaN only from inf / inf.
}

/// IEC 61966-2-1 sRGB encoding of a linear value in [0, 1].
pub(crate) fn srgb_encode(c: f32) -> f32 {
    if c <= 0.003_130_8 { 12.92 * c } else { 1.055 * c.powf(1.0 / 2.4) - 0.055 }
}

fn to_u8(v: f32) -> u8 {
    // Clamp then round to nearest; NaN becomes 0.
    (v.clamp(0.0, 1.0) * 255.0 + 0.5) as u8
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn curves_are_monotone_and_bounded() {
        assert_eq!(aces_narkowicz(0.0), 0.0);
        assert_eq!(aces_narkowicz(f32::NAN), 0.0);
        assert_eq!(aces_narkowicz(f32::INFINITY), 1.0);
        assert!((aces_narkowicz(1e6) - 1.0).abs() < 1e-3 || aces_narkowicz(1e6) == 1.0);
        let mut last = 0.0;
        for i in 1..1000 {
            let y = srgb_encode(aces_narkowicz(i as f32 * 0.01));
            assert!(y >= last && y <= 1.0);
            last = y;
        }
        // Piecewise sRGB is continuous at the break point and maps 1 to 1.
        assert!((srgb_encode(0.003_130_8) - 0.040_45).abs() < 1e-4);
        assert!((srgb_encode(1.0) - 1.0).abs() < 1e-6);
    }

    #[test]
    fn writes_a_decodable_png() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("preview.png");
        let mut film = Film::new(7, 4);
        film.beauty[3] = [1.0, 0.5, 100.0, 1.0];
        write_png_preview(&path, &film, 1.0).unwrap();
        let decoded = ::image::open(&path).unwrap();
        assert_eq!(decoded.color(), ::image::ColorType::Rgb8);
        let img = decoded.to_rgb8();
        assert_eq!(img.dimensions(), (7, 4));
        let p = img.get_pixel(3, 0).0;
        assert!(p[2] > p[0] && p[0] > p[1], "{p:?}");
        // 1.0 -> ACES 0.8038 -> sRGB 0.9082 -> 232.
        assert_eq!(p[0], 232);
        assert_eq!(img.get_pixel(0, 0).0, [0, 0, 0]);
        assert!(write_png_preview(&path, &film, f32::NAN).is_err());
        let err = write_png_preview(&dir.path().join("nope/p.png"), &film, 1.0).unwrap_err();
        assert!(err.to_string().contains("p.png"), "{err}");
    }
}
