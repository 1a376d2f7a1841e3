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
mod tests {
    use super::*;

    #[test]
    fn values_depend_only_on_the_key() {
        let mut a = PixelSampler::new(7, 3, 10, 20);
        let mut b = PixelSampler::new(7, 3, 10, 20);
        // Draw b's samples in a different order: values must still match.
        b.start_sample(5);
        let b5: Vec<f32> = (0..300).map(|_| b.next_1d()).collect();
        b.start_sample(2);
        let b2: Vec<f32> = (0..300).map(|_| b.next_1d()).collect();
        a.start_sample(2);
        let a2: Vec<f32> = (0..300).map(|_| a.next_1d()).collect();
        a.start_sample(5);
        let a5: Vec<f32> = (0..300).map(|_| a.next_1d()).collect();
        assert_eq!(a2, b2);
        assert_eq!(a5, b5);
        assert!(a2.iter().chain(&a5).all(|v| (0.0..1.0).contains(v)));
    }

    #[test]
    fn buffered_values_equal_one_at_a_time_sobol() {
        let mut s = PixelSampler::new(3, 9, 17, 5);
        for i in [0u32, 1, 63, 1000] {
            s.start_sample(i);
            for d in 0..40 {
                assert_eq!(s.next_1d(), sobol_burley::sample(i, d, s.scramble), "sample {i} dim {d}");
            }
        }
    }

    #[test]
    fn pixels_and_frames_decorrelate() {
        let first = |seed, frame, x, y| {
            let mut s = PixelSampler::new(seed, frame, x, y);
            s.start_sample(0);
            s.next_1d()
        };
        let base = first(1, 0, 0, 0);
        assert_ne!(base, first(1, 1, 0, 0));
        assert_ne!(base, first(1, 0, 1, 0));
        assert_ne!(base, first(1, 0, 0, 1));
        assert_ne!(base, first(2, 0, 0, 0));
    }

    #[test]
    fn first_dimension_is_stratified() {
        // 64 Sobol points put exactly one point in each interval [k/64, (k+1)/64).
        let mut s = PixelSampler::new(11, 0, 3, 4);
        let mut seen = [false; 64];
        for i in 0..64 {
            s.start_sample(i);
            seen[(s.next_1d() * 64.0) as usize] = true;
        }
        assert!(seen.iter().all(|&b| b));
    }

    #[test]
    fn fallback_is_uniform_enough() {
        let mut s = PixelSampler::new(0, 0, 0, 0);
        let n = 4096;
        let mut sum = 0.0;
        for i in 0..n {
            s.start_sample(i);
            s.dimension = sobol_burley::NUM_DIMENSIONS + 5;
            sum += s.next_1d();
        }
        let mean = sum / n as f32;
        assert!((mean - 0.5).abs() < 0.02, "{mean}");
    }
}
