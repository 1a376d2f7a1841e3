//! A frame read back from an OpenEXR file for comparison: every channel of its first layer
//! as f32 samples, by name. `id.mesh` / `id.joint` are stored as `UINT`; they are kept in
//! f64 so that `u32::MAX` (no hit) and every index stay exact.

use std::collections::BTreeMap;
use std::path::Path;

use jobs::{ErrorKind, Problem};

/// One frame's channels, each `width * height` samples in scanline order.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameImage {
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
    pub height: usize,
    /// Samples per channel, by EXR channel name (`R`, `Z`, `N.X`, `id.mesh`, ...).
    pub channels: BTreeMap<String, Vec<f64>>,
}

impl FrameImage {
    /// Reads the first layer of an EXR file; the error names the file.
    pub fn read(path: &Path) -> Result<FrameImage, Problem> {
        use exr::prelude::*;
        if !path.is_file() {
            return Err(Problem::new("no such file").kind(ErrorKind::NotFound).in_file(path));
        }
        let image = read_all_flat_layers_from_file(path).map_err(|e| {
            Problem::new(format!("not a readable EXR: {e}")).kind(ErrorKind::Syntax).in_file(path).with_source(e)
        })?;
        let layer = image.layer_data.first().ok_or_else(|| Problem::new("the EXR has no layer").in_file(path))?;
        let mut channels = BTreeMap::new();
        for ch in &layer.channel_data.list {
            let values: Vec<f64> = match &ch.sample_data {
                FlatSamples::U32(v) => v.iter().map(|&x| x as f64).collect(),
                FlatSamples::F16(v) => v.iter().map(|x| x.to_f32() as f64).collect(),
                FlatSamples::F32(v) => v.iter().map(|&x| x as f64).collect(),
            };
            channels.insert(ch.name.to_string(), values);
        }
        Ok(FrameImage { width: layer.size.0, height: layer.size.1, channels })
    }

    /// The samples of channel `name`, if the file has it.
    pub fn channel(&self, name: &str) -> Option<&[f64]> {
        self.channels.get(name).map(Vec::as_slice)
    }

    /// The beauty as display-referred sRGB in [0, 1] (linear values clamped, then the sRGB
    /// transfer curve, IEC 61966-2-1), the input LDR-FLIP and the PNGs of the report use.
    pub fn srgb(&self) -> Vec<[f32; 3]> {
        let n = self.width * self.height;
        let zero = vec![0.0; n];
        let c = |name: &str| self.channel(name).unwrap_or(&zero);
        let (r, g, b) = (c("R"), c("G"), c("B"));
        (0..n).map(|i| [encode_srgb(r[i]), encode_srgb(g[i]), encode_srgb(b[i])]).collect()
    }
}

/// Linear -> sRGB-encoded, clamped to [0, 1]; NaN becomes 0 (the renderer's curve,
/// `jobs::srgb::encode_clamped`).
pub fn encode_srgb(linear: f64) -> f32 {
    jobs::srgb::encode_clamped(linear)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn srgb_curve_end_points_and_knee() {
        assert_eq!(encode_srgb(0.0), 0.0);
        assert!((encode_srgb(1.0) - 1.0).abs() < 1e-6);
        assert!((encode_srgb(0.0031308) - 0.04045).abs() < 1e-4);
        assert_eq!(encode_srgb(f64::NAN), 0.0);
        assert_eq!(encode_srgb(7.0), encode_srgb(1.0));
    }

    #[test]
    fn missing_and_broken_files_are_named() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("nope.exr");
        assert!(FrameImage::read(&p).unwrap_err().to_string().contains("nope.exr: no such file"));
        std::fs::write(&p, b"not an exr").unwrap();
        assert!(FrameImage::read(&p).unwrap_err().to_string().contains("not a readable EXR"));
    }
}
