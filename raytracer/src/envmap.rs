//! Equirectangular (latitude-longitude) environment maps: loading from OpenEXR, the mapping
//! between directions and texels, and importance sampling for next-event estimation.
//!
//! # Direction <-> image mapping
//!
//! y is up. In map space (before the map's rotation), the direction `d` looks up
//!
//! ```text
//! u = atan2(d.x, -d.z) / (2 pi)   wrapped into [0, 1)      (column: x = u * width)
//! v = acos(d.y) / pi               in [0, 1]               (row:    y = v * height)
//! ```
//!
//! and conversely `d = (sin(phi) sin(theta), cos(theta), -cos(phi) sin(theta))` with
//! `phi = 2 pi u`, `theta = pi v`. This is Mitsuba 3's `envmap` emitter (`eval` and
//! `sample_direction` in `src/emitters/envmap.cpp`), so maps made for Mitsuba appear the
//! same way here: the top row is straight up (+y), the bottom row straight down, the image
//! centre (u, v) = (1/2, 1/2) is +z, u = 1/4 is +x, u = 3/4 is -x and the left/right edges
//! (the seam) are -z. Seen from inside, looking toward +z with +y up, the image appears
//! unmirrored (+x is on the viewer's left, as it is in the image left of the centre).
//!
//! The map turns about +y by `rotation_deg` (right-handed: counter-clockwise seen from
//! above), like Mitsuba's `to_world` `<rotate y="1" angle="..."/>`: the world direction
//! `R_y(angle) d` shows what map-space `d` shows. With 90 degrees the image centre is at +x.
//!
//! Lookups are nearest-texel: texel `(i, j)` covers `u in [i/W, (i+1)/W)` and `v in [j/H,
//! (j+1)/H)`, so the radiance is piecewise constant, exactly like the sampling density below
//! (next-event estimation and escaped rays agree by construction). Mitsuba interpolates
//! bilinearly; the two differ only below one texel. `tests/peers/mitsuba_envmap` renders the
//! same map in both (rotated 30 degrees): the sky seen directly agrees to 0.24% (median per
//! pixel), a diffuse sphere lit by it to 0.2% in the mean.
//!
//! # Importance sampling
//!
//! A piecewise-constant 2D distribution over the texels (see `distribution`) with weights
//! `luminance(texel) * sin(theta_j)`, `theta_j` at the row's centre (pbrt-v3 §14.2.4
//! `InfiniteAreaLight`; pbrt-v4 §12.5.2 builds the same for its own octahedral maps). The
//! `sin` accounts for the rows shrinking toward the poles: the solid angle of a texel is
//! `dphi (cos theta_0 - cos theta_1) = dphi 2 sin(theta_j) sin(dtheta / 2)`, exactly
//! proportional to `sin(theta_j)`, so the distribution is proportional to each texel's
//! luminance times its solid angle. The change of variables `(u, v) -> direction` has the
//! Jacobian `|dw / (du dv)| = 2 pi^2 sin(theta)`, so the density per unit solid angle is
//! `p(w) = p(u, v) / (2 pi^2 sin(theta))` (zero at the poles). Luminance is Rec. 709 /
//! sRGB `Y = 0.2126 R + 0.7152 G + 0.0722 B`, which is positive for every texel that is not
//! black, so every texel that emits can be sampled.

use std::f32::consts::PI;
use std::path::Path;
use std::sync::Arc;

use glam::{Mat3, Vec2, Vec3};

use crate::{RenderError, distribution::Distribution2D, light::LightSample};

/// Largest accepted map: 2^27 texels (a 16384 x 8192 map), so a corrupt header cannot ask
/// for unbounded memory.
const MAX_TEXELS: usize = 1 << 27;

/// An equirectangular RGB environment image with its sampling distribution, a radiance
/// scale and a rotation about +y. See the [module documentation](self) for the mapping.
///
/// Cloning is cheap: the texels and the distribution are shared behind an `Arc`, so a job can
/// load a map once and hand a copy to every frame's scene.
#[derive(Debug, Clone, PartialEq)]
pub struct EnvironmentMap {
    data: Arc<MapData>,
    /// Radiance multiplier (finite, >= 0).
    pub intensity: f32,
    /// Rotation of the map about +y, in degrees (finite).
    pub rotation_deg: f32,
}

#[derive(Debug, PartialEq)]
struct MapData {
    /// Where the texels came from, for messages.
    name: String,
    width: usize,
    height: usize,
    /// Row-major, top row first, linear RGB.
    texels: Vec<Vec3>,
    distribution: Distribution2D,
}

fn map_error(name: &str, reason: impl Into<String>) -> RenderError {
    RenderError::InvalidEnvironmentMap { file: name.to_string(), reason: reason.into() }
}

impl EnvironmentMap {
    /// A map from `width x height` linear RGB texels, row-major with the top row (+y) first;
    /// intensity 1, no rotation. Every value must be finite and non-negative.
    pub fn from_texels(width: u32, height: u32, texels: Vec<[f32; 3]>) -> Result<Self, RenderError> {
        Self::build("texels", width as usize, height as usize, texels)
    }

    /// Loads the first layer of an OpenEXR file that has `R`, `G` and `B` channels (also
    /// `<layer>.R`, `<layer>.G`, `<layer>.B` when exactly one such layer exists); other
    /// channels (alpha, depth, ...) are ignored, half/float/uint samples all accepted.
    pub fn load_exr(path: &Path) -> Result<Self, RenderError> {
        let name = path.display().to_string();
        // Check the sizes in the header before any pixel is decoded.
        let meta = exr::meta::MetaData::read_from_file(path, false).map_err(|e| map_error(&name, e.to_string()))?;
        let texels: usize = meta.headers.iter().map(|h| h.layer_size.0.saturating_mul(h.layer_size.1)).sum();
        if texels > MAX_TEXELS {
            return Err(map_error(&name, format!("{texels} pixels is more than the {MAX_TEXELS} supported")));
        }
        let image = exr::prelude::read_all_flat_layers_from_file(path).map_err(|e| map_error(&name, e.to_string()))?;
        let (layer, [r, g, b]) = find_rgb(&image, &name)?;
        let (w, h) = (layer.size.0, layer.size.1);
        let channel = |i: usize| layer.channel_data.list[i].sample_data.values_as_f32();
        let texels: Vec<[f32; 3]> = channel(r).zip(channel(g)).zip(channel(b)).map(|((r, g), b)| [r, g, b]).collect();
        Self::build(&name, w, h, texels)
    }

    fn build(name: &str, width: usize, height: usize, texels: Vec<[f32; 3]>) -> Result<Self, RenderError> {
        if width == 0 || height == 0 {
            return Err(map_error(name, format!("the image is empty ({width} x {height})")));
        }
        if width.saturating_mul(height) > MAX_TEXELS {
            return Err(map_error(name, format!("{width} x {height} pixels is more than the {MAX_TEXELS} supported")));
        }
        if texels.len() != width * height {
            return Err(map_error(name, format!("{} texels for a {width} x {height} image", texels.len())));
        }
        for (i, t) in texels.iter().enumerate() {
            if let Some(c) = t.iter().position(|v| !(v.is_finite() && *v >= 0.0)) {
                return Err(map_error(
                    name,
                    format!(
                        "pixel ({}, {}) (x, y from the top left) has {} = {}; radiance must be finite and >= 0",
                        i % width,
                        i / width,
                        ["R", "G", "B"][c],
                        t[c]
                    ),
                ));
            }
        }
        let texels: Vec<Vec3> = texels.into_iter().map(Vec3::from).collect();
        let weights: Vec<f32> = texels
            .iter()
            .enumerate()
            .map(|(i, t)| {
                let theta = PI * ((i / width) as f32 + 0.5) / height as f32;
                luminance(*t) * theta.sin()
            })
            .collect();
        let distribution = Distribution2D::new(&weights, width, height);
        let data = MapData { name: name.to_string(), width, height, texels, distribution };
        Ok(Self { data: Arc::new(data), intensity: 1.0, rotation_deg: 0.0 })
    }

    /// Image width (columns, along `u`).
    pub fn width(&self) -> u32 {
        self.data.width as u32
    }

    /// Image height (rows, along `v`).
    pub fn height(&self) -> u32 {
        self.data.height as u32
    }

    /// The file (or "texels") the map came from.
    pub fn name(&self) -> &str {
        &self.data.name
    }

    /// Radiance arriving from world direction `dir` (need not be unit length), intensity
    /// and rotation applied.
    pub fn radiance(&self, dir: Vec3) -> Vec3 {
        let local = Mat3::from_rotation_y(-self.rotation_deg.to_radians()) * dir;
        let (col, row, _) = self.texel_of(local.normalize_or(Vec3::Y));
        self.radiance_of_texel(col, row)
    }

    /// Radiance of texel `(column, row)`, intensity applied.
    fn radiance_of_texel(&self, col: usize, row: usize) -> Vec3 {
        self.intensity * self.data.texels[row * self.data.width + col]
    }

    /// Texel `(column, row)` and `sin(theta)` of unit map-space direction `d`.
    fn texel_of(&self, d: Vec3) -> (usize, usize, f32) {
        let uv = dir_to_uv(d);
        let (w, h) = (self.data.width, self.data.height);
        let col = ((uv.x * w as f32) as usize).min(w - 1);
        let row = ((uv.y * h as f32) as usize).min(h - 1);
        (col, row, (d.x * d.x + d.z * d.z).sqrt())
    }
}

/// Rec. 709 luminance of linear RGB.
fn luminance(c: Vec3) -> f32 {
    0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z
}

/// `(u, v)` of unit map-space direction `d` (Mitsuba 3 convention, see the module docs).
fn dir_to_uv(d: Vec3) -> Vec2 {
    let mut u = d.x.atan2(-d.z) * (0.5 / PI);
    if u < 0.0 {
        u += 1.0;
    }
    Vec2::new(u.min(1.0), d.y.clamp(-1.0, 1.0).acos() / PI)
}

/// Unit map-space direction of `(u, v)` and its `sin(theta)`.
fn uv_to_dir(uv: Vec2) -> (Vec3, f32) {
    let (sin_t, cos_t) = (PI * uv.y).sin_cos();
    let (sin_p, cos_p) = (2.0 * PI * uv.x).sin_cos();
    (Vec3::new(sin_p * sin_t, cos_t, -cos_p * sin_t), sin_t)
}

type FlatLayer = exr::image::Layer<exr::image::AnyChannels<exr::image::FlatSamples>>;

/// The layer of `image` to use and the indices of its R, G and B channels.
fn find_rgb<'a>(image: &'a exr::image::FlatImage, name: &str) -> Result<(&'a FlatLayer, [usize; 3]), RenderError> {
    let bad = |reason: String| map_error(name, reason);
    let mut found: Vec<(&FlatLayer, String, [usize; 3])> = Vec::new();
    let mut all_names: Vec<String> = Vec::new();
    for layer in &image.layer_data {
        let names: Vec<String> = layer.channel_data.list.iter().map(|c| c.name.to_string()).collect();
        // Candidate prefixes: "" and "<name>." of every channel ending in ".R".
        let mut prefixes = vec![String::new()];
        prefixes
            .extend(names.iter().filter_map(|n| n.strip_suffix('R').filter(|p| p.ends_with('.')).map(String::from)));
        for p in prefixes {
            let idx = |c: &str| names.iter().position(|n| *n == format!("{p}{c}"));
            if let (Some(r), Some(g), Some(b)) = (idx("R"), idx("G"), idx("B")) {
                found.push((layer, p, [r, g, b]));
            }
        }
        all_names.extend(names);
    }
    let pick = found.iter().position(|f| f.1.is_empty()).or(if found.len() == 1 { Some(0) } else { None });
    let Some(i) = pick else {
        return Err(bad(if found.is_empty() {
            format!("has no R, G and B channels (channels: {})", all_names.join(", "))
        } else {
            let layers: Vec<&str> = found.iter().map(|f| f.1.trim_end_matches('.')).collect();
            format!("has several RGB layers ({}) and no plain R, G, B; keep one", layers.join(", "))
        }));
    };
    let (layer, _, rgb) = found.swap_remove(i);
    for &c in &rgb {
        let ch = &layer.channel_data.list[c];
        if ch.sampling.0 != 1 || ch.sampling.1 != 1 {
            return Err(bad(format!(
                "channel {} is subsampled ({} x {}), which is not supported",
                ch.name, ch.sampling.0, ch.sampling.1
            )));
        }
    }
    Ok((layer, rgb))
}

/// An [`Environment`](crate::Environment) ready for rendering.
#[derive(Debug, Clone)]
pub(crate) enum EnvironmentLight<'a> {
    /// Constant radiance: reached by BSDF rays only (see the integrator).
    Constant(Vec3),
    /// A map, importance-sampled for next-event estimation.
    Map(MapLight<'a>),
}

/// A map with its rotation matrices and intensity precomputed.
#[derive(Debug, Clone)]
pub(crate) struct MapLight<'a> {
    map: &'a EnvironmentMap,
    to_world: Mat3,
    to_local: Mat3,
}

impl<'a> EnvironmentLight<'a> {
    /// Validates the environment's values.
    pub(crate) fn new(env: &'a crate::Environment) -> Result<Self, RenderError> {
        match env {
            crate::Environment::Constant(c) => {
                if !c.is_finite() || c.min_element() < 0.0 {
                    return Err(RenderError::scene(format!(
                        "environment radiance must be finite and non-negative, got {c}"
                    )));
                }
                Ok(Self::Constant(*c))
            }
            crate::Environment::Map(map) => {
                if !(map.intensity.is_finite() && map.intensity >= 0.0) {
                    return Err(map_error(
                        map.name(),
                        format!("intensity must be finite and >= 0, got {}", map.intensity),
                    ));
                }
                if !map.rotation_deg.is_finite() {
                    return Err(map_error(map.name(), format!("rotation must be finite, got {}", map.rotation_deg)));
                }
                let to_world = Mat3::from_rotation_y(map.rotation_deg.to_radians());
                Ok(Self::Map(MapLight { map, to_world, to_local: to_world.transpose() }))
            }
        }
    }

    /// Radiance arriving along unit world direction `dir` (for a ray that escaped along it).
    pub(crate) fn radiance(&self, dir: Vec3) -> Vec3 {
        match self {
            Self::Constant(c) => *c,
            Self::Map(m) => {
                let (col, row, _) = m.map.texel_of(m.to_local * dir);
                m.map.radiance_of_texel(col, row)
            }
        }
    }

    /// The map, when the environment is sampled by next-event estimation.
    pub(crate) fn sampled(&self) -> Option<&MapLight<'a>> {
        match self {
            Self::Constant(_) => None,
            Self::Map(m) => Some(m),
        }
    }
}

impl MapLight<'_> {
    /// Solid-angle density with which [`MapLight::sample`] picks unit world direction `dir`.
    #[cfg(test)]
    pub(crate) fn pdf(&self, dir: Vec3) -> f32 {
        self.radiance_and_pdf(dir).1
    }

    /// The radiance arriving along unit world direction `dir` ([`EnvironmentLight::radiance`])
    /// and the solid-angle density with which [`MapLight::sample`] picks it, from one texel
    /// lookup.
    pub(crate) fn radiance_and_pdf(&self, dir: Vec3) -> (Vec3, f32) {
        let (col, row, sin_theta) = self.map.texel_of(self.to_local * dir);
        let radiance = self.map.radiance_of_texel(col, row);
        if sin_theta <= 0.0 {
            return (radiance, 0.0);
        }
        (radiance, self.map.data.distribution.pdf_cell(col, row) / (2.0 * PI * PI * sin_theta))
    }

    /// A direction toward the environment, distributed by the map's luminance (`dist` is
    /// infinite: the shadow ray must escape the scene).
    pub(crate) fn sample(&self, u: Vec2) -> Option<LightSample> {
        let (uv, (col, row), pdf_uv) = self.map.data.distribution.sample(u);
        let (local, sin_theta) = uv_to_dir(uv);
        let pdf = pdf_uv / (2.0 * PI * PI * sin_theta);
        if !(pdf_uv > 0.0 && sin_theta > 0.0 && pdf.is_finite()) {
            return None;
        }
        let radiance = self.map.radiance_of_texel(col, row);
        Some(LightSample {
            wi: (self.to_world * local).normalize(),
            dist: f32::INFINITY,
            li_over_pdf: radiance / pdf,
            mis_pdf: Some(pdf),
        })
    }
}

#[cfg(test)]
mod tests;
