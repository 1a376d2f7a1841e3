//! The pictures of a failing frame, as 8-bit sRGB: golden, new, the amplified difference,
//! the FLIP heat map and the deformation masks laid over the new frame.

use super::flip::magma;
use super::image::FrameImage;

/// The difference image shows `|golden - new|` on sRGB values times this (Blender's render
/// tests use 16), so a change of one 8-bit level is visible.
pub const DIFF_GAIN: f32 = 16.0;

/// An 8-bit RGB picture.
pub struct Picture {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// Pixels in scanline order, top row first.
    pub rgb: Vec<[u8; 3]>,
}

impl Picture {
    /// The picture encoded as a PNG file.
    pub fn png(&self) -> Result<Vec<u8>, image::ImageError> {
        jobs::png_bytes(self.width, self.height, &self.rgb)
    }
}

fn to8(v: f32) -> u8 {
    (v.clamp(0.0, 1.0) * 255.0).round() as u8
}

/// The beauty, tone-mapped by clamping and the sRGB curve.
pub fn beauty(img: &FrameImage) -> Picture {
    Picture { width: img.width as u32, height: img.height as u32, rgb: img.srgb().iter().map(|p| p.map(to8)).collect() }
}

/// `|golden - new|` per sRGB channel, times [`DIFF_GAIN`].
pub fn difference(golden: &FrameImage, new: &FrameImage) -> Picture {
    let (g, n) = (golden.srgb(), new.srgb());
    let rgb = g.iter().zip(&n).map(|(a, b)| [0, 1, 2].map(|c| to8((a[c] - b[c]).abs() * DIFF_GAIN))).collect();
    Picture { width: new.width as u32, height: new.height as u32, rgb }
}

/// The FLIP map through the magma colour map.
pub fn flip_heat(map: &[f32], width: usize, height: usize) -> Picture {
    Picture { width: width as u32, height: height as u32, rgb: map.iter().map(|&v| magma(v)).collect() }
}

/// The new frame darkened, with `check.intersection` pixels red and `check.volume` beyond
/// half of `volume_threshold` blue (loss) or yellow (gain). `None` without mask channels.
pub fn masks_over(new: &FrameImage, volume_threshold: f64) -> Option<Picture> {
    let hit = new.channel("check.intersection");
    let vol = new.channel("check.volume");
    if hit.is_none() && vol.is_none() {
        return None;
    }
    let base = new.srgb();
    let rgb = (0..base.len())
        .map(|i| {
            let grey = 0.25 + 0.5 * (base[i][0] + base[i][1] + base[i][2]) / 3.0;
            let tint = if hit.is_some_and(|h| h[i] > 0.5) {
                Some([1.0, 0.1, 0.1])
            } else {
                match vol.map(|v| v[i]) {
                    Some(v) if v < -0.5 * volume_threshold => Some([0.15, 0.35, 1.0]),
                    Some(v) if v > 0.5 * volume_threshold => Some([1.0, 0.85, 0.15]),
                    _ => None,
                }
            };
            match tint {
                Some(t) => t.map(|c: f32| to8(0.35 * grey + 0.65 * c)),
                None => [to8(grey); 3],
            }
        })
        .collect();
    Some(Picture { width: new.width as u32, height: new.height as u32, rgb })
}
