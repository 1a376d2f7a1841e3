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
//!
//! With [`PreviewOptions::overlay`] the deformation-check face channels are painted over the
//! tone-mapped image (in display space, so the tint reads the same at any exposure). The job
//! pipeline writes that as its own image, `<name>.<frame>.checks.png`, beside the clean
//! preview `<name>.<frame>.png` (only for frames where a check failed, unless the job asks):
//!
//! * `check.volume` (signed fraction of volume change, negative = loss; the jobs layer also
//!   writes a failed cross-section's pinch there as a loss): blended toward blue
//!   for a loss and toward yellow for a gain. Changes below half of
//!   [`PreviewOptions::volume_threshold`] are not tinted (they pass the check and a tint would
//!   only hide the material); the tint ramps up to its full weight 0.65 at the threshold;
//! * `check.intersection` > 0 (triangle flagged as self-intersecting): blended toward red with
//!   weight 0.65, painted last so it wins over the volume tint.

use std::{io::Cursor, path::Path};

use ::image::{ImageFormat, RgbImage};

use crate::{Film, RenderError, output::atomic::write_atomically};

/// Name of the face channel flagging self-intersecting triangles.
pub const INTERSECTION_CHANNEL: &str = "check.intersection";
/// Name of the face channel holding the signed volume-change fraction.
pub const VOLUME_CHANNEL: &str = "check.volume";

/// Tint strength of a flagged face.
const TINT: f32 = 0.65;

/// How [`write_png_preview`] draws a film.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PreviewOptions {
    /// Linear multiplier applied to the radiance before tone mapping (`2^stops` for
    /// photographic stops); finite and non-negative.
    pub exposure: f32,
    /// Paint the check channels over the image (see the module docs).
    pub overlay: bool,
    /// The local volume change the checks fail at (a fraction, e.g. 0.1): the volume tint
    /// starts at half of it and is full at it.
    pub volume_threshold: f32,
}

impl Default for PreviewOptions {
    fn default() -> Self {
        Self { exposure: 1.0, overlay: false, volume_threshold: 0.1 }
    }
}

/// Writes a tone-mapped sRGB RGB8 preview of `film.beauty` to `path` (atomically).
pub fn write_png_preview(path: &Path, film: &Film, options: &PreviewOptions) -> Result<(), RenderError> {
    film.validate()?;
    let exposure = options.exposure;
    if !(exposure.is_finite() && exposure >= 0.0) {
        return Err(RenderError::settings(format!("png exposure must be finite and non-negative, got {exposure}")));
    }
    let channel = |name: &str| {
        options.overlay.then(|| film.face_channels.iter().find(|c| c.name == name)).flatten().map(|c| &c.values)
    };
    let (intersection, volume) = (channel(INTERSECTION_CHANNEL), channel(VOLUME_CHANNEL));
    let mut pixels = vec![[0u8; 3]; film.beauty.len()];
    for (i, (px, b)) in pixels.iter_mut().zip(&film.beauty).enumerate() {
        let c = |v: f32| srgb_encode(aces_narkowicz(exposure * v));
        let mut rgb = [c(b[0]), c(b[1]), c(b[2])];
        if let Some(v) = volume.map(|v| v[i]).filter(|v| *v != 0.0) {
            let tint = if v < 0.0 { [0.1, 0.3, 1.0] } else { [1.0, 0.9, 0.1] };
            let half = 0.5 * options.volume_threshold.max(1e-6);
            let w = ((v.abs() - half) / half).clamp(0.0, 1.0);
            rgb = blend(rgb, tint, TINT * w);
        }
        if intersection.is_some_and(|v| v[i] > 0.0) {
            rgb = blend(rgb, [1.0, 0.05, 0.05], TINT);
        }
        *px = rgb.map(to_u8);
    }
    let bytes = encode_rgb8(film.width, film.height, &pixels)
        .map_err(|source| RenderError::Png { path: path.to_path_buf(), source })?;
    write_atomically(path, &bytes)
}

/// An 8-bit RGB image (rows top to bottom) encoded as PNG: kinetrace's one PNG encoder (the
/// previews here; the check overlays and the golden pictures through `jobs`).
pub fn encode_rgb8(width: u32, height: u32, rgb: &[[u8; 3]]) -> Result<Vec<u8>, ::image::ImageError> {
    use ::image::error::{ImageError, ParameterError, ParameterErrorKind};
    let flat: Vec<u8> = rgb.iter().flatten().copied().collect();
    let img = RgbImage::from_raw(width, height, flat)
        .ok_or_else(|| ImageError::Parameter(ParameterError::from_kind(ParameterErrorKind::DimensionMismatch)))?;
    let mut out = Cursor::new(Vec::new());
    img.write_to(&mut out, ImageFormat::Png)?;
    Ok(out.into_inner())
}

/// `(1 - w) a + w b` per channel.
fn blend(a: [f32; 3], b: [f32; 3], w: f32) -> [f32; 3] {
    [0, 1, 2].map(|k| (1.0 - w) * a[k] + w * b[k])
}

/// Narkowicz's fit of the ACES RRT + ODT, output in [0, 1]. NaN maps to 0.
pub(crate) fn aces_narkowicz(x: f32) -> f32 {
    let x = x.max(0.0); // Also maps NaN to 0.
    let (a, b, c, d, e) = (2.51, 0.03, 2.43, 0.59, 0.14);
    let y = (x * (a * x + b)) / (x * (c * x + d) + e);
    if y.is_nan() { 1.0 } else { y.clamp(0.0, 1.0) } // NaN only from inf / inf.
}

/// IEC 61966-2-1 sRGB encoding of a linear value in [0, 1] ([`crate::srgb::encode_f32`]).
pub(crate) fn srgb_encode(c: f32) -> f32 {
    crate::srgb::encode_f32(c)
}

fn to_u8(v: f32) -> u8 {
    // Clamp then round to nearest; NaN becomes 0.
    (v.clamp(0.0, 1.0) * 255.0 + 0.5) as u8
}

#[cfg(test)]
mod tests;
