//! A deterministic low-discrepancy sampler whose error is blue noise across the image.
//!
//! Every value is a pure function of `(seed, frame, image size, spp, pixel x, pixel y,
//! sample index, dimension)`, in the spirit of pbrt-v4's `Sampler::StartPixelSample` (pbrt-v4
//! §8.3): there is no state shared between pixels, so the image is bit-identical whatever the
//! thread count or the order in which tiles are rendered.
//!
//! # The sequence: pbrt-v4's `ZSobolSampler` (pbrt-v4 §8.7.7)
//!
//! Ahmed & Wonka 2020, "Screen-Space Blue-Noise Diffusion of Monte Carlo Sampling Error via
//! Hierarchical Ordering of Pixels" (SIGGRAPH Asia): give pixel `(x, y)` the consecutive
//! block of `2^k >= spp` indices of one 2-D Sobol (0, 2)-sequence that starts at
//! `morton(x, y) << k`, and randomly permute the base-4 digits of that index, each digit
//! with a permutation chosen by the digits above it (a random tree of quadrant swaps over the
//! Morton quadtree of the image). A block of `2^k` consecutive Sobol indices is a (0, k, 2)-net,
//! so each pixel's own samples are as well stratified as a per-pixel Sobol set; and because
//! neighbouring pixels hold the disjoint quarters of the next larger net, their errors are
//! negatively correlated: the error of the image is blue noise, with little energy at the low
//! spatial frequencies the eye sees best. The permutation is drawn afresh per dimension (and
//! seed and frame), so dimensions stay uncorrelated ("padded" 2-D sampling: each
//! [`PixelSampler::next_2d`] pair is a stratified 2-D point, each [`PixelSampler::next_1d`] a
//! stratified 1-D one).
//!
//! The points are Owen-scrambled (Burley 2020, "Practical Hash-based Owen Scrambling", JCGT
//! 9(4)) with the hash of the `sobol_burley` crate, one scramble per dimension, seed and frame,
//! so every sample is uniformly distributed on its own and the estimate is unbiased for any
//! `spp`. Only Sobol dimensions 0 and 1 are needed, whose generator matrices are the identity
//! and the Pascal matrix mod 2: written here (by table) because `sobol_burley` stops at 2^16
//! indices and the image-wide index has `2 log2(resolution) + k` bits.
//!
//! Measured on the Mitsuba reference scene of `tests/peers/mitsuba` (256x256, max_depth 4,
//! against its 4096-spp reference; the earlier sampler gave each pixel its own
//! Owen-scrambled 4-D Sobol set): at 32 spp the RMSE fell from 0.00334 to 0.00275 (-18 %) and
//! the mean FLIP from 0.0603 to 0.0550 (-9 %); at 8 spp FLIP 0.1136 -> 0.1061. The error's
//! power below a quarter of the Nyquist frequency fell from 0.95-0.99 to 0.66-0.78 of its
//! power near Nyquist. Drawing only the dimensions a sample reads ([`PixelSampler::skip`])
//! and caching per-pixel and per-frame hashes made it cheaper than the old sampler: 8.6 %
//! of a 256-spp frame in `perf` against 13-16 %.
//!
//! Past the limits (`spp > SOBOL_MAX_SAMPLES`, or an image so wide that the index would not
//! fit 64 bits) the sampler falls back to a hashed PCG-style random number of the same
//! `(pixel, index, dimension)` key: still deterministic and unbiased, merely white noise.

use glam::Vec2;
use sobol_burley::parts::{hash, owen_scramble_rev, u32_to_f32_norm};

use crate::settings::SOBOL_MAX_SAMPLES;

/// The 24 permutations of a base-4 digit (pbrt-v4 `ZSobolSampler::GetSampleIndex`).
const PERMUTATIONS: [[u8; 4]; 24] = [
    [0, 1, 2, 3],
    [0, 1, 3, 2],
    [0, 2, 1, 3],
    [0, 2, 3, 1],
    [0, 3, 2, 1],
    [0, 3, 1, 2],
    [1, 0, 2, 3],
    [1, 0, 3, 2],
    [1, 2, 0, 3],
    [1, 2, 3, 0],
    [1, 3, 2, 0],
    [1, 3, 0, 2],
    [2, 1, 0, 3],
    [2, 1, 3, 0],
    [2, 0, 1, 3],
    [2, 0, 3, 1],
    [2, 3, 0, 1],
    [2, 3, 1, 0],
    [3, 1, 2, 0],
    [3, 1, 0, 2],
    [3, 2, 1, 0],
    [3, 2, 0, 1],
    [3, 0, 2, 1],
    [3, 0, 1, 2],
];

/// Dimensions whose permuted pixel digits a [`PixelSampler`] keeps (a path of depth 8 with one
/// light draws about 40); later ones are recomputed per sample.
const CACHED_DIMENSIONS: usize = 64;

/// Direction numbers of Sobol dimension 1, MSB first: `v_0 = 2^31`, `v_j = v_{j-1} ^ (v_{j-1}
/// >> 1)` (primitive polynomial `x + 1`, all `m_j = 1`; Joe & Kuo's table starts with it).
const fn sobol1_directions() -> [u32; 32] {
    let mut v = [0u32; 32];
    v[0] = 1 << 31;
    let mut j = 1;
    while j < 32 {
        v[j] = v[j - 1] ^ (v[j - 1] >> 1);
        j += 1;
    }
    v
}

/// Sobol dimension 1 of every byte value at each byte position of the index, bit-reversed
/// (the form the Owen scramble takes): the point of an index is the XOR of its four bytes'
/// entries (4 KB, stays in L1).
const SOBOL1_REV_BYTES: [[u32; 256]; 4] = {
    let v = sobol1_directions();
    let mut t = [[0u32; 256]; 4];
    let mut byte = 0;
    while byte < 4 {
        let mut b = 0;
        while b < 256 {
            let mut x = 0u32;
            let mut bit = 0;
            while bit < 8 {
                if b & (1 << bit) != 0 {
                    x ^= v[byte * 8 + bit];
                }
                bit += 1;
            }
            t[byte][b] = x.reverse_bits();
            b += 1;
        }
        byte += 1;
    }
    t
};

/// Sobol dimension 1 of `index` as a bit-reversed 32-bit fixed-point fraction.
#[inline(always)]
fn sobol1_rev(index: u32) -> u32 {
    let b = index.to_le_bytes();
    SOBOL1_REV_BYTES[0][b[0] as usize]
        ^ SOBOL1_REV_BYTES[1][b[1] as usize]
        ^ SOBOL1_REV_BYTES[2][b[2] as usize]
        ^ SOBOL1_REV_BYTES[3][b[3] as usize]
}

/// `(x, y)` interleaved bit by bit, `x` in the even bits (pbrt-v4 `EncodeMorton2`).
fn morton2(x: u32, y: u32) -> u64 {
    fn spread(v: u32) -> u64 {
        let mut v = u64::from(v);
        v = (v | (v << 16)) & 0x0000_ffff_0000_ffff;
        v = (v | (v << 8)) & 0x00ff_00ff_00ff_00ff;
        v = (v | (v << 4)) & 0x0f0f_0f0f_0f0f_0f0f;
        v = (v | (v << 2)) & 0x3333_3333_3333_3333;
        (v | (v << 1)) & 0x5555_5555_5555_5555
    }
    spread(x) | (spread(y) << 1)
}

/// What every pixel sampler of one frame shares: the seed, the index layout and the keys of
/// the first dimensions.
#[derive(Debug, Clone)]
pub(crate) struct FrameSampler {
    /// 64-bit hash of `(seed, frame)`.
    key: u64,
    /// `k = ceil(log2(spp))`: a pixel owns `2^k` consecutive indices.
    log2_spp: u32,
    /// Base-4 digits of the pixel part of the index: `log2` of the image's power-of-two side.
    pixel_digits: u32,
    /// The index fits 64 bits and `spp <= SOBOL_MAX_SAMPLES`.
    sobol: bool,
    /// [`DimensionKeys`] of dimensions `0..CACHED_DIMENSIONS`.
    dimensions: [DimensionKeys; CACHED_DIMENSIONS],
}

/// The hashes one dimension of one frame needs, whatever the pixel.
#[derive(Debug, Clone, Copy, Default)]
struct DimensionKeys {
    /// Key of the digit permutations.
    permutation: u64,
    /// Owen scramble of Sobol dimension 0 (`next_1d`, and the first value of `next_2d`).
    scramble_x: u32,
    /// Owen scramble of Sobol dimension 1 (the second value of `next_2d`).
    scramble_y: u32,
}

impl DimensionKeys {
    fn new(frame_key: u64, d: u32) -> Self {
        let permutation = mix64(frame_key ^ u64::from(d).wrapping_mul(0x5555_5555_5555_5555));
        let h = mix64(permutation ^ 0x9e37_79b9_7f4a_7c15);
        Self { permutation, scramble_x: hash(h as u32), scramble_y: hash((h >> 32) as u32) }
    }
}

impl FrameSampler {
    /// The sampler of a `width x height` frame `frame` with `spp` samples per pixel.
    pub(crate) fn new(seed: u64, frame: i64, width: u32, height: u32, spp: u32) -> Self {
        // Chain a strong 64-bit finaliser over the key parts so that nearby keys (consecutive
        // frames, seeds) give unrelated hashes.
        let key = mix64(mix64(seed ^ 0x243f_6a88_85a3_08d3) ^ frame as u64);
        let log2_spp = spp.max(1).next_power_of_two().trailing_zeros();
        let pixel_digits = width.max(height).max(1).next_power_of_two().trailing_zeros();
        let sobol = spp <= SOBOL_MAX_SAMPLES && 2 * pixel_digits + log2_spp <= 64;
        let dimensions = std::array::from_fn(|d| DimensionKeys::new(key, d as u32));
        Self { key, log2_spp, pixel_digits, sobol, dimensions }
    }

    /// The sampler of pixel `(x, y)`.
    pub(crate) fn pixel(&self, x: u32, y: u32) -> PixelSampler<'_> {
        PixelSampler {
            frame: self,
            morton: morton2(x, y),
            pixel_key: mix64(self.key ^ ((u64::from(x) << 32) | u64::from(y))),
            index: 0,
            index_rev: 0,
            dimension: 0,
            cached: 0,
            pixel_part: [0; CACHED_DIMENSIONS],
            sample_seed: [0; CACHED_DIMENSIONS],
        }
    }

    #[inline(always)]
    fn keys(&self, d: u32) -> DimensionKeys {
        match self.dimensions.get(d as usize) {
            Some(k) => *k,
            None => DimensionKeys::new(self.key, d),
        }
    }
}

/// The per-pixel sampler: call [`PixelSampler::start_sample`] before each camera sample, then
/// draw dimensions in a fixed order with [`PixelSampler::next_1d`] / [`PixelSampler::next_2d`]
/// (or pass over unused ones with [`PixelSampler::skip`], which leaves every later value
/// where it was).
#[derive(Debug, Clone)]
pub(crate) struct PixelSampler<'f> {
    frame: &'f FrameSampler,
    /// Morton code of the pixel.
    morton: u64,
    /// 64-bit hash of `(seed, frame, x, y)`, key of the fallback generator.
    pixel_key: u64,
    index: u32,
    /// `index.reverse_bits()`.
    index_rev: u32,
    dimension: u32,
    /// Bit `d` set: `pixel_part[d]` and `sample_seed[d]` hold dimension `d`'s values.
    cached: u64,
    /// Per dimension, the permuted digits of the pixel part of the index (already shifted
    /// into place): they depend on the pixel and the dimension only, not on the sample.
    pixel_part: [u64; CACHED_DIMENSIONS],
    /// Per dimension, the scramble that permutes the pixel's sample indices.
    sample_seed: [u32; CACHED_DIMENSIONS],
}

impl PixelSampler<'_> {
    /// Starts camera sample `index` of this pixel: the next value drawn is dimension 0.
    pub(crate) fn start_sample(&mut self, index: u32) {
        self.index = index;
        self.index_rev = index.reverse_bits();
        self.dimension = 0;
    }

    /// Passes over the next `n` dimensions, exactly as drawing and ignoring them would.
    pub(crate) fn skip(&mut self, n: u32) {
        self.dimension = self.dimension.saturating_add(n);
    }

    /// The next dimension, in [0, 1): Sobol dimension 0 of this dimension's index.
    pub(crate) fn next_1d(&mut self) -> f32 {
        let d = self.dimension;
        self.dimension = self.dimension.saturating_add(1);
        if !self.frame.sobol {
            return self.fallback(d);
        }
        let keys = self.frame.keys(d);
        let i = self.sample_index(d, keys.permutation);
        // Dimension 0's generator matrix is the identity, so its bit-reversed value is the
        // index itself: scramble that directly.
        u32_to_f32_norm(owen_scramble_rev(i, keys.scramble_x).reverse_bits())
    }

    /// The next two dimensions, in [0, 1)^2: Sobol dimensions 0 and 1 of one index.
    pub(crate) fn next_2d(&mut self) -> Vec2 {
        let d = self.dimension;
        self.dimension = self.dimension.saturating_add(2);
        if !self.frame.sobol {
            return Vec2::new(self.fallback(d), self.fallback(d.saturating_add(1)));
        }
        let keys = self.frame.keys(d);
        let i = self.sample_index(d, keys.permutation);
        let x = owen_scramble_rev(i, keys.scramble_x);
        let y = owen_scramble_rev(sobol1_rev(i), keys.scramble_y);
        Vec2::new(u32_to_f32_norm(x.reverse_bits()), u32_to_f32_norm(y.reverse_bits()))
    }

    /// The permuted image-wide index of the current sample in dimension `d`, low 32 bits
    /// (all that Sobol dimensions 0 and 1 read at 32-bit precision).
    ///
    /// The pixel digits are pbrt-v4's (`ZSobolSampler::GetSampleIndex`): each base-4 digit
    /// of `morton(x, y)` replaced by its image under one of the 24 permutations, picked by a
    /// hash of the digits above it. The `k` sample bits below them get a nested uniform
    /// permutation in base 2 instead (each bit flipped by a hash of the bits above it and of
    /// the pixel: the hash-based Owen scramble of `sobol_burley`, applied to the index as
    /// Burley's shuffling does): it too maps the pixel's block onto itself and keeps every
    /// aligned prefix of `2^j` samples an aligned sub-block (so a non-power-of-two spp is as
    /// stratified as it can be), at the cost of one hash instead of `k / 2`.
    #[inline(always)]
    fn sample_index(&mut self, d: u32, permutation: u64) -> u32 {
        let (high, seed) = self.pixel_dimension(d, permutation);
        let k = self.frame.log2_spp;
        let local = owen_scramble_rev(self.index_rev, seed).reverse_bits();
        // `k <= 16` here (`spp <= SOBOL_MAX_SAMPLES`).
        (high as u32) | (local & ((1u32 << k) - 1))
    }

    /// The permuted pixel digits of dimension `d` (bits `k` and up of the index) and the
    /// scramble of its sample bits; cached for the first dimensions.
    #[inline(always)]
    fn pixel_dimension(&mut self, d: u32, permutation: u64) -> (u64, u32) {
        let di = d as usize;
        if di < CACHED_DIMENSIONS && self.cached & (1 << di) != 0 {
            return (self.pixel_part[di], self.sample_seed[di]);
        }
        let k = self.frame.log2_spp;
        let full = self.morton << k;
        let mut high = 0u64;
        for digit in 0..self.frame.pixel_digits {
            let shift = k + 2 * digit;
            high |= permute_digit(full, shift, permutation) << shift;
        }
        let seed = hash((mix64(self.morton ^ permutation) >> 32) as u32);
        if di < CACHED_DIMENSIONS {
            self.pixel_part[di] = high;
            self.sample_seed[di] = seed;
            self.cached |= 1 << di;
        }
        (high, seed)
    }

    /// Hashed random number for samplers past the Sobol limits.
    fn fallback(&self, dimension: u32) -> f32 {
        let h = mix64(self.pixel_key ^ mix64((u64::from(self.index) << 32) | u64::from(dimension)));
        // Top 24 bits -> exactly representable float in [0, 1).
        (h >> 40) as f32 * (1.0 / (1u64 << 24) as f32)
    }
}

/// The base-4 digit of `full` at bit `shift`, permuted by the permutation that the digits
/// above it (and `key`) pick.
#[inline(always)]
fn permute_digit(full: u64, shift: u32, key: u64) -> u64 {
    let digit = ((full >> shift) & 3) as usize;
    let higher = full.checked_shr(shift + 2).unwrap_or(0);
    let p = ((mix64(higher ^ key) >> 32) % 24) as usize;
    u64::from(PERMUTATIONS[p][digit])
}

/// The 64-bit finaliser of SplitMix64 (Steele, Lea & Flood 2014, "Fast splittable
/// pseudorandom number generators"; constants by Stafford's "Mix13"): a bijection with full
/// avalanche, so each input bit flips each output bit with probability ~1/2.
pub(crate) fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

pub(crate) mod lanes;
#[cfg(test)]
mod tests;
