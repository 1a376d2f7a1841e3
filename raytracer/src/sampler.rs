//! A deterministic low-discrepancy sampler.
//!
//! Every value is a pure function of `(seed, frame, pixel x, pixel y, sample index,
//! dimension)`, in the spirit of pbrt-v4's `Sampler::StartPixelSample` (pbrt-v4 §8.3): there
//! is no state shared between pixels, so the image is bit-identical whatever the thread count
//! or the order in which tiles are rendered.
//!
//! Points come from an Owen-scrambled Sobol sequence (Burley 2020, "Practical Hash-based
//! Owen Scrambling", JCGT 9(4)), via the `sobol_burley` crate. Each pixel gets its own
//! scramble seed, a hash of `(seed, frame, x, y)`, which decorrelates pixels while keeping
//! each pixel's sample set stratified in every dimension and in 2-D projections of
//! consecutive dimension pairs. `sobol_burley` supports [`sobol_burley::NUM_DIMENSIONS`]
//! dimensions and 2^16 samples; past either limit the sampler falls back to a hashed PCG-style
//! random number of the same `(pixel, index, dimension)` key (still deterministic, merely
//! without stratification).
//!
//! Speed: dimensions are computed four at a time with `sobol_burley::sample_4d` (SSE on
//! x86-64), which the crate guarantees to return exactly what four `sample` calls would, so
//! buffering changes no value. Measured (perf, one thread, the Mitsuba reference scene at 16
//! spp): one-at-a-time `sample` took 23.5 % of the render.

use glam::Vec2;

use crate::settings::SOBOL_MAX_SAMPLES;

/// The per-pixel sampler: call [`PixelSampler::start_sample`] before each camera sample, then
/// draw dimensions in a fixed order with [`PixelSampler::next_1d`] / [`PixelSampler::next_2d`].
#[derive(Debug, Clone)]
pub(crate) struct PixelSampler {
    /// 64-bit hash of `(seed, frame, x, y)`, key of the fallback generator.
    pixel_key: u64,
    /// 32-bit scramble seed handed to `sobol_burley`.
    scramble: u32,
    index: u32,
    dimension: u32,
    /// Dimensions `4 * buffered_set .. 4 * buffered_set + 4` of sample `index`.
    buffer: [f32; 4],
    /// Which 4-dimension set `buffer` holds; `u32::MAX` when none.
    buffered_set: u32,
}

impl PixelSampler {
    /// The sampler of pixel `(x, y)` of frame `frame` for the render seed `seed`.
    pub(crate) fn new(seed: u64, frame: i64, x: u32, y: u32) -> Self {
        // Chain a strong 64-bit finaliser over the key parts so that nearby keys (adjacent
        // pixels, consecutive frames) give unrelated hashes.
        let mut h = mix64(seed ^ 0x243f_6a88_85a3_08d3);
        h = mix64(h ^ frame as u64);
        h = mix64(h ^ ((u64::from(x) << 32) | u64::from(y)));
        Self {
            pixel_key: h,
            scramble: (h ^ (h >> 32)) as u32,
            index: 0,
            dimension: 0,
            buffer: [0.0; 4],
            buffered_set: u32::MAX,
        }
    }

    /// Starts camera sample `index` of this pixel: the next value drawn is dimension 0.
    pub(crate) fn start_sample(&mut self, index: u32) {
        self.index = index;
        self.dimension = 0;
        self.buffered_set = u32::MAX;
    }

    /// The next dimension, in [0, 1).
    pub(crate) fn next_1d(&mut self) -> f32 {
        let d = self.dimension;
        self.dimension = self.dimension.saturating_add(1);
        if d < sobol_burley::NUM_DIMENSIONS && self.index < SOBOL_MAX_SAMPLES {
            let set = d / 4;
            if set != self.buffered_set {
                self.buffer = sobol_burley::sample_4d(self.index, set, self.scramble);
                self.buffered_set = set;
            }
            self.buffer[(d % 4) as usize]
        } else {
            self.fallback(d)
        }
    }

    /// The next two dimensions, in [0, 1)^2.
    pub(crate) fn next_2d(&mut self) -> Vec2 {
        let x = self.next_1d();
        let y = self.next_1d();
        Vec2::new(x, y)
    }

    /// Hashed random number for dimensions or sample indices past `sobol_burley`'s limits.
    fn fallback(&self, dimension: u32) -> f32 {
        let h = mix64(self.pixel_key ^ mix64((u64::from(self.index) << 32) | u64::from(dimension)));
        // Top 24 bits -> exactly representable float in [0, 1).
        (h >> 40) as f32 * (1.0 / (1u64 << 24) as f32)
    }
}

/// The 64-bit finaliser of SplitMix64 (Steele, Lea & Flood 2014, "Fast splittable
/// pseudorandom number generators"; constants by Stafford's "Mix13"): a bijection with full
/// avalanche, so each input bit flips each output bit with probability ~1/2.
pub(crate) fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests;
