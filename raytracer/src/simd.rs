//! Which 8-lane kernels the wavefront stages run: AVX2 where the CPU has it (detected at run
//! time, so one build serves every x86-64 machine), the baseline (x86-64-v2 and older, and
//! other architectures) elsewhere. Both give the same bits, so the choice is not part of
//! [`crate::render_platform`]; tests force [`Simd::Baseline`] to check that on any machine.
//!
//! The kernels use `std::arch` rather than the `wide` crate: they reproduce existing
//! single-lane arithmetic operation for operation (ordered and unordered compares, blends by
//! sign bit, byte shuffles, table gathers), which `wide` does not expose, and stable Rust has
//! no portable SIMD.

/// An 8-lane kernel family.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Simd {
    /// AVX2: eight `f32` or `u32` lanes per instruction.
    Avx2,
    /// Lane by lane (packets: the single-ray SSE kernels; the sampler: scalar hashing).
    Baseline,
}

impl Simd {
    /// The fastest family this CPU runs.
    pub(crate) fn detect() -> Self {
        if Simd::Avx2.available() { Simd::Avx2 } else { Simd::Baseline }
    }

    /// Whether this CPU runs the family (the baseline runs everywhere).
    #[inline]
    pub(crate) fn available(self) -> bool {
        match self {
            Simd::Baseline => true,
            #[cfg(target_arch = "x86_64")]
            Simd::Avx2 => std::arch::is_x86_feature_detected!("avx2"),
            #[cfg(not(target_arch = "x86_64"))]
            Simd::Avx2 => false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn detection_picks_avx2_exactly_where_the_cpu_has_it() {
        #[cfg(target_arch = "x86_64")]
        assert_eq!(Simd::detect() == Simd::Avx2, std::arch::is_x86_feature_detected!("avx2"));
        assert!(Simd::Baseline.available());
        assert!(Simd::detect().available());
    }
}
