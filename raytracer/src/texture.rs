//! Image textures with glTF 2.0 sampler semantics: RGBA8 storage, wrap modes, nearest or
//! bilinear filtering, and sRGB or linear decoding chosen by the *use* of the texture.
//!
//! * Storage: 8 bits per channel, row-major, row 0 at the top of the image. glTF texture
//!   coordinates put `(0, 0)` at the upper-left corner of the image (glTF 2.0 §3.8.1, "UV
//!   coordinates"), so texel row `j` covers `v` in `[j / h, (j + 1) / h)` and no flip is needed.
//!   The pixel data sit behind an `Arc`, so a texture made once per job is shared by every
//!   frame's scene for the price of a reference count.
//! * Decoding: base colour and emissive textures hold sRGB-encoded values, metallic-roughness
//!   and normal textures linear ones (glTF 2.0 §3.9.2, §3.9.3, §3.9.5). sRGB decoding is the
//!   IEC 61966-2-1 transfer function, `c <= 0.04045 ? c / 12.92 : ((c + 0.055) / 1.055)^2.4`,
//!   tabulated for the 256 possible byte values; alpha is always linear.
//! * Filtering happens after decoding (interpolating encoded sRGB values would darken edges).
//!   Bilinear filtering follows OpenGL's `GL_LINEAR` (glTF samplers use its semantics, §5.26):
//!   texel `i` has its centre at `(i + 1/2) / w`; for `x = u w - 1/2`, `i0 = floor(x)`,
//!   `f = x - i0`, the result is `(1 - f) t[i0] + f t[i0 + 1]` per axis, each index wrapped on
//!   its own. `Nearest` takes texel `floor(u w)`. No mipmaps: the glTF `minFilter` is not used
//!   and minification aliasing is left to the pixel supersampling of the path tracer.
//! * Wrap modes (OpenGL 4.6 §8.14.2): `Repeat` takes `i mod w`; `ClampToEdge` clamps `i` to
//!   `[0, w - 1]`; `MirroredRepeat` reflects at every edge with period `2w`, so the edge texel
//!   appears twice in a row at each reflection (`m = i mod 2w`, index `m < w ? m : 2w - 1 - m`).

use std::sync::{Arc, OnceLock};

use glam::{Vec2, Vec3, Vec4};

use crate::RenderError;

/// What a texture coordinate outside `[0, 1]` maps to (glTF `sampler.wrapS` / `wrapT`).
///
/// `anim::material::WrapMode` is its twin on the importer's side, kept apart because the two
/// crates must not depend on each other; the jobs core maps one onto the other
/// (`jobs::scene::rig_textures`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum WrapMode {
    /// Tile: the coordinate's fractional part is used (the glTF default).
    #[default]
    Repeat,
    /// Clamp the coordinate to `[0, 1]`, repeating the edge texel.
    ClampToEdge,
    /// Tile, flipping every other repetition.
    MirroredRepeat,
}

/// Reconstruction filter (glTF `sampler.magFilter`; glTF's default when absent is up to the
/// implementation, ours is bilinear).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TextureFilter {
    /// The nearest texel.
    Nearest,
    /// Bilinear interpolation of the four nearest texels (the default).
    #[default]
    Linear,
}

/// How texel bytes are decoded to numbers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ColorSpace {
    /// sRGB transfer function on RGB, linear alpha (base colour, emissive).
    Srgb,
    /// `byte / 255` on every channel (metallic-roughness, normal maps).
    Linear,
}

/// An RGBA8 image plus its sampler.
#[derive(Clone)]
pub struct Texture {
    width: u32,
    height: u32,
    rgba: Arc<[u8]>,
    /// Wrap mode along u (glTF `wrapS`).
    pub wrap_s: WrapMode,
    /// Wrap mode along v (glTF `wrapT`).
    pub wrap_t: WrapMode,
    /// How texels are reconstructed between texel centres.
    pub filter: TextureFilter,
    /// [`Texture::mean_rgb`] per colour space (sRGB, linear), computed on first use and
    /// shared by every clone, so a texture reused across frames is averaged once.
    mean: Arc<[OnceLock<Vec3>; 2]>,
}

impl std::fmt::Debug for Texture {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Texture")
            .field("width", &self.width)
            .field("height", &self.height)
            .field("wrap_s", &self.wrap_s)
            .field("wrap_t", &self.wrap_t)
            .field("filter", &self.filter)
            .finish()
    }
}

/// The sRGB decoding table: byte -> linear value in [0, 1].
fn srgb_table() -> &'static [f32; 256] {
    static TABLE: OnceLock<[f32; 256]> = OnceLock::new();
    TABLE.get_or_init(|| {
        let mut t = [0.0f32; 256];
        for (i, v) in t.iter_mut().enumerate() {
            *v = srgb_to_linear(i as f64 / 255.0) as f32;
        }
        t
    })
}

/// The IEC 61966-2-1 sRGB electro-optical transfer function ([`crate::srgb::decode`]).
pub fn srgb_to_linear(c: f64) -> f64 {
    crate::srgb::decode(c)
}

/// Wraps texel index `i` into `[0, n)`.
fn wrap(i: i64, n: i64, mode: WrapMode) -> usize {
    let w = match mode {
        WrapMode::Repeat => i.rem_euclid(n),
        WrapMode::ClampToEdge => i.clamp(0, n - 1),
        WrapMode::MirroredRepeat => {
            let m = i.rem_euclid(2 * n);
            if m < n { m } else { 2 * n - 1 - m }
        }
    };
    w as usize
}

impl Texture {
    /// A texture of `width x height` texels from `rgba` (4 bytes per texel, row-major, top row
    /// first). Fails when a side is zero or the byte count does not match.
    pub fn new(
        width: u32,
        height: u32,
        rgba: Arc<[u8]>,
        wrap_s: WrapMode,
        wrap_t: WrapMode,
        filter: TextureFilter,
    ) -> Result<Self, RenderError> {
        let expected = width as usize * height as usize * 4;
        if width == 0 || height == 0 || rgba.len() != expected {
            return Err(RenderError::scene(format!(
                "texture of {width}x{height} texels needs {expected} bytes of RGBA8 data, got {}",
                rgba.len()
            )));
        }
        Ok(Self { width, height, rgba, wrap_s, wrap_t, filter, mean: Arc::default() })
    }

    /// Width in texels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height in texels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Texel `(x, y)` after wrapping, decoded.
    pub fn texel(&self, x: i64, y: i64, space: ColorSpace) -> Vec4 {
        let xi = wrap(x, i64::from(self.width), self.wrap_s);
        let yi = wrap(y, i64::from(self.height), self.wrap_t);
        let o = 4 * (yi * self.width as usize + xi);
        let b = &self.rgba[o..o + 4];
        let lin = |c: u8| f32::from(c) * (1.0 / 255.0);
        match space {
            ColorSpace::Linear => Vec4::new(lin(b[0]), lin(b[1]), lin(b[2]), lin(b[3])),
            ColorSpace::Srgb => {
                let t = srgb_table();
                Vec4::new(t[b[0] as usize], t[b[1] as usize], t[b[2] as usize], lin(b[3]))
            }
        }
    }

    /// The filtered, decoded value at texture coordinate `uv` (see the module docs).
    /// Non-finite coordinates read texel `(0, 0)`.
    pub fn sample(&self, uv: Vec2, space: ColorSpace) -> Vec4 {
        let uv = if uv.is_finite() { uv } else { Vec2::ZERO };
        let (w, h) = (self.width as f32, self.height as f32);
        match self.filter {
            TextureFilter::Nearest => {
                // `as` saturates, so huge coordinates cannot overflow the index maths.
                self.texel((uv.x * w).floor() as i64, (uv.y * h).floor() as i64, space)
            }
            TextureFilter::Linear => {
                let x = uv.x * w - 0.5;
                let y = uv.y * h - 0.5;
                let (x0, y0) = (x.floor(), y.floor());
                let (fx, fy) = (x - x0, y - y0);
                let (xi, yi) = (x0 as i64, y0 as i64);
                let (xj, yj) = (xi.saturating_add(1), yi.saturating_add(1));
                let top = self.texel(xi, yi, space) * (1.0 - fx) + self.texel(xj, yi, space) * fx;
                let bottom = self.texel(xi, yj, space) * (1.0 - fx) + self.texel(xj, yj, space) * fx;
                top * (1.0 - fy) + bottom * fy
            }
        }
    }

    /// Mean decoded RGB over all texels (the emitters' power estimate uses it).
    pub(crate) fn mean_rgb(&self, space: ColorSpace) -> Vec3 {
        let slot = match space {
            ColorSpace::Srgb => 0,
            ColorSpace::Linear => 1,
        };
        *self.mean[slot].get_or_init(|| self.compute_mean_rgb(space))
    }

    fn compute_mean_rgb(&self, space: ColorSpace) -> Vec3 {
        // Histogram of each channel's bytes, then one decode per byte value.
        let mut counts = [[0u64; 256]; 3];
        for t in self.rgba.chunks_exact(4) {
            for c in 0..3 {
                counts[c][t[c] as usize] += 1;
            }
        }
        let decode = |b: usize| match space {
            ColorSpace::Srgb => f64::from(srgb_table()[b]),
            ColorSpace::Linear => b as f64 / 255.0,
        };
        let n = f64::from(self.width) * f64::from(self.height);
        let mean =
            |c: usize| (counts[c].iter().enumerate().map(|(b, &k)| k as f64 * decode(b)).sum::<f64>() / n) as f32;
        Vec3::new(mean(0), mean(1), mean(2))
    }
}

#[cfg(test)]
mod tests;
