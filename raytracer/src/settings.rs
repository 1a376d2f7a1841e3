//! Per-frame render settings.

use crate::RenderError;

/// Largest `spp` for which every sample gets its own Sobol point: the sampler gives a pixel's
/// samples at most 16 bits of its 32-bit index (see `sampler`). Beyond it the sampler falls
/// back to hashed random numbers, which is still correct (unbiased, deterministic) but
/// converges more slowly.
pub const SOBOL_MAX_SAMPLES: u32 = 1 << 16;

/// How one frame is rendered.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderSettings {
    /// Image width in pixels (> 0).
    pub width: u32,
    /// Image height in pixels (> 0).
    pub height: u32,
    /// Camera samples per pixel (> 0).
    pub spp: u32,
    /// Maximum number of path *segments* (rays) in a light path, Mitsuba's `max_depth`:
    ///
    /// * `0`: nothing is rendered (beauty radiance is black; alpha and the AOVs are still
    ///   filled in),
    /// * `1`: only what the camera sees directly emits: rect lights and the environment,
    /// * `2`: direct illumination (one bounce: next-event estimation plus BSDF rays that
    ///   reach a light or the environment),
    /// * `n`: paths with up to `n - 1` scattering events.
    ///
    /// Russian roulette may end paths earlier, without bias.
    pub max_depth: u32,
    /// Seed of the sampler; two renders with equal settings and seed are bit-identical.
    pub seed: u64,
    /// Frame number, mixed into the sampler seed so consecutive frames decorrelate.
    pub frame: i64,
}

impl RenderSettings {
    /// Checks the settings, naming the first bad field.
    pub fn validate(&self) -> Result<(), RenderError> {
        if self.width == 0 {
            return Err(RenderError::settings("width is 0"));
        }
        if self.height == 0 {
            return Err(RenderError::settings("height is 0"));
        }
        if self.spp == 0 {
            return Err(RenderError::settings("spp (samples per pixel) is 0"));
        }
        // The film stores one entry per pixel in a Vec; keep the pixel count addressable and
        // the per-pixel sample counters (u64) far from overflow.
        let pixels = u64::from(self.width) * u64::from(self.height);
        if pixels > (1 << 31) {
            return Err(RenderError::settings(format!("{}x{} is too many pixels", self.width, self.height)));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests;
