//! One dimension pair for eight samples at once: the generate stage's pixel positions
//! (dimensions 0 and 1 of a pixel's next eight samples, see `render`).
//!
//! The values are integer hashes of the sample index (Owen scrambles, bit reversals, the
//! Sobol dimension-1 table), so an 8-lane version gives the scalar [`PixelSampler::next_2d`]'s
//! bits exactly. AVX2 where [`Simd`] says so (`std::arch`: the `wide` crate has no byte
//! shuffle or gather, which the bit reversal and the table need), the scalar loop elsewhere.

// The workspace denies unsafe code; this module is an exception like `accel::packet`: the
// AVX2 kernel is a `#[target_feature]` function called only after `is_x86_feature_detected!`.
#![allow(unsafe_code)]

use glam::Vec2;

use super::{PixelSampler, SOBOL1_REV_BYTES};
use crate::simd::Simd;

/// Samples per call.
pub(crate) const LANES: usize = 8;

impl PixelSampler<'_> {
    /// Dimensions `dimension` and `dimension + 1` of samples `start .. start + out.len()` (at
    /// most [`LANES`]) into `out`: each equal to `start_sample(start + k)`, `skip(dimension)`,
    /// `next_2d()`, computed by `simd`'s kernels. Leaves the sampler at the start of sample
    /// `start`.
    pub(crate) fn next_2d_of_samples(&mut self, dimension: u32, start: u32, out: &mut [Vec2], simd: Simd) {
        assert!(out.len() <= LANES, "{} samples in one call of {LANES}", out.len());
        #[cfg(target_arch = "x86_64")]
        if self.frame.sobol && out.len() == LANES && simd == Simd::Avx2 && simd.available() {
            let keys = self.frame.keys(dimension);
            let (high, seed) = self.pixel_dimension(dimension, keys.permutation);
            let mask = (1u32 << self.frame.log2_spp) - 1;
            // SAFETY: the CPU supports AVX2 (checked just above).
            let v = unsafe { next_2d_avx2(start, high as u32, seed, mask, keys.scramble_x, keys.scramble_y) };
            out.copy_from_slice(&v);
            self.start_sample(start);
            return;
        }
        self.next_2d_of_samples_scalar(dimension, start, out);
    }

    /// [`Self::next_2d_of_samples`] one sample at a time (the baseline, and the reference).
    fn next_2d_of_samples_scalar(&mut self, dimension: u32, start: u32, out: &mut [Vec2]) {
        for (k, v) in out.iter_mut().enumerate() {
            self.start_sample(start + k as u32);
            self.skip(dimension);
            *v = self.next_2d();
        }
        self.start_sample(start);
    }
}

/// `next_2d` of the 8 samples `start..start + 8` of one dimension whose pixel digits are
/// `high`, sample scramble `seed`, sample-bit mask `mask` and Owen scrambles `sx`, `sy`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn next_2d_avx2(start: u32, high: u32, seed: u32, mask: u32, sx: u32, sy: u32) -> [Vec2; LANES] {
    use std::arch::x86_64::*;

    // Macros, not closures or helper functions: a closure would not inherit this function's
    // target features.
    macro_rules! set1 {
        ($v:expr) => {
            _mm256_set1_epi32($v as i32)
        };
    }
    // `sobol_burley::parts::owen_scramble_rev`.
    macro_rules! owen {
        ($n:expr, $s:expr) => {{
            let s = set1!($s);
            let mut n = $n;
            n = _mm256_xor_si256(n, _mm256_mullo_epi32(n, set1!(0x3d20_adea_u32)));
            n = _mm256_add_epi32(n, s);
            n = _mm256_mullo_epi32(n, _mm256_or_si256(_mm256_srli_epi32::<16>(s), set1!(1)));
            n = _mm256_xor_si256(n, _mm256_mullo_epi32(n, set1!(0x0552_6c56_u32)));
            _mm256_xor_si256(n, _mm256_mullo_epi32(n, set1!(0x53a2_2864_u32)))
        }};
    }
    // `u32::reverse_bits` per lane: bytes swapped, then each byte's nibbles reversed by table.
    macro_rules! reverse {
        ($v:expr) => {{
            let bswap = _mm256_setr_epi8(
                3, 2, 1, 0, 7, 6, 5, 4, 11, 10, 9, 8, 15, 14, 13, 12, 3, 2, 1, 0, 7, 6, 5, 4, 11, 10, 9, 8, 15, 14, 13,
                12,
            );
            let nibble = _mm256_setr_epi8(
                0x0, 0x8, 0x4, 0xC, 0x2, 0xA, 0x6, 0xE, 0x1, 0x9, 0x5, 0xD, 0x3, 0xB, 0x7, 0xF, 0x0, 0x8, 0x4, 0xC,
                0x2, 0xA, 0x6, 0xE, 0x1, 0x9, 0x5, 0xD, 0x3, 0xB, 0x7, 0xF,
            );
            let low4 = _mm256_set1_epi8(0x0F);
            let b = _mm256_shuffle_epi8($v, bswap);
            let lo = _mm256_shuffle_epi8(nibble, _mm256_and_si256(b, low4));
            let hi = _mm256_shuffle_epi8(nibble, _mm256_and_si256(_mm256_srli_epi16::<4>(b), low4));
            _mm256_or_si256(_mm256_slli_epi16::<4>(lo), hi)
        }};
    }
    // `sobol_burley::parts::u32_to_f32_norm` of the bit-reversed value.
    macro_rules! to_unit {
        ($v:expr) => {
            _mm256_sub_ps(
                _mm256_castsi256_ps(_mm256_or_si256(_mm256_srli_epi32::<9>(reverse!($v)), set1!(0x3f80_0000_u32))),
                _mm256_set1_ps(1.0),
            )
        };
    }
    // SAFETY (whole body): AVX2 is enabled; the gathers read `SOBOL1_REV_BYTES[j][b]` with
    // `b` a byte (< 256), inside each 256-entry table.
    unsafe {
        let index = _mm256_add_epi32(set1!(start), _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7));
        // `sample_index`: the pixel digits and the scrambled sample bits.
        let local = reverse!(owen!(reverse!(index), seed));
        let i = _mm256_or_si256(set1!(high), _mm256_and_si256(local, set1!(mask)));
        // `sobol1_rev`: one table per byte of the index.
        let byte = set1!(0xFF);
        let table = |j: usize| SOBOL1_REV_BYTES[j].as_ptr().cast::<i32>();
        let g0 = _mm256_i32gather_epi32::<4>(table(0), _mm256_and_si256(i, byte));
        let g1 = _mm256_i32gather_epi32::<4>(table(1), _mm256_and_si256(_mm256_srli_epi32::<8>(i), byte));
        let g2 = _mm256_i32gather_epi32::<4>(table(2), _mm256_and_si256(_mm256_srli_epi32::<16>(i), byte));
        let g3 = _mm256_i32gather_epi32::<4>(table(3), _mm256_srli_epi32::<24>(i));
        let i1 = _mm256_xor_si256(_mm256_xor_si256(g0, g1), _mm256_xor_si256(g2, g3));
        let (x, y) = (to_unit!(owen!(i, sx)), to_unit!(owen!(i1, sy)));
        let (mut xs, mut ys) = ([0f32; LANES], [0f32; LANES]);
        _mm256_storeu_ps(xs.as_mut_ptr(), x);
        _mm256_storeu_ps(ys.as_mut_ptr(), y);
        std::array::from_fn(|k| Vec2::new(xs[k], ys[k]))
    }
}
