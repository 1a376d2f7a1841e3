//! Savitzky-Golay smoothing: each sample replaced by the value at its centre of the
//! least-squares quadratic (equivalently cubic) through the `2m + 1` samples around it
//! (Savitzky & Golay 1964). The residual (sample minus smoothed) is what a smoothing filter
//! would remove: the high-frequency part of the motion, which the jitter check measures,
//! and the smoothed series is what speeds are taken from.
//!
//! Hand-written: the centre coefficients have a closed form (Numerical Recipes §14.9, the
//! quadratic case), a dozen lines; a signal-processing crate would bring far more than this.

use glam::DVec3;

/// The half-width `m` of a window of about `seconds` at `fps` samples per second, at least 2
/// (a 5-sample window, the smallest that a quadratic fit smooths).
pub fn half_window(fps: f64, seconds: f64) -> usize {
    let m = (fps * seconds * 0.5).round();
    if m.is_finite() && m > 2.0 { (m as usize).min(1000) } else { 2 }
}

/// The `2m + 1` weights of the quadratic/cubic smoothing filter at the window's centre,
/// `(3(3m^2 + 3m - 1) - 15 i^2) / ((2m - 1)(2m + 1)(2m + 3))` for `i` in `-m..=m`.
pub fn coefficients(m: usize) -> Vec<f64> {
    let mf = m as f64;
    let norm = (2.0 * mf - 1.0) * (2.0 * mf + 1.0) * (2.0 * mf + 3.0);
    let top = 3.0 * (3.0 * mf * mf + 3.0 * mf - 1.0);
    (0..=2 * m).map(|k| k as f64 - mf).map(|i| (top - 15.0 * i * i) / norm).collect()
}

/// `values` smoothed with half-width `m`; near the ends the window shrinks symmetrically
/// (the first and last samples are kept as they are, a 3-sample fit being the samples).
pub fn smooth(values: &[DVec3], m: usize) -> Vec<DVec3> {
    let n = values.len();
    let mut tables: Vec<Vec<f64>> = vec![Vec::new(); m + 1];
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        let mi = m.min(i).min(n - 1 - i);
        if mi < 2 {
            out.push(values[i]);
            continue;
        }
        if tables[mi].is_empty() {
            tables[mi] = coefficients(mi);
        }
        let c = &tables[mi];
        let window = &values[i - mi..=i + mi];
        out.push(window.iter().zip(c).fold(DVec3::ZERO, |acc, (v, w)| acc + *v * *w));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn five_point_weights_are_the_textbook_ones() {
        let c = coefficients(2);
        let expected = [-3.0, 12.0, 17.0, 12.0, -3.0].map(|x| x / 35.0);
        for (a, b) in c.iter().zip(expected) {
            assert!((a - b).abs() < 1e-12, "{c:?}");
        }
        for m in 2..20 {
            assert!((coefficients(m).iter().sum::<f64>() - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn cubics_pass_unchanged_and_a_spike_is_left_in_the_residual() {
        let cubic: Vec<DVec3> =
            (0..40).map(|i| i as f64 * 0.1).map(|t| DVec3::splat(t * t * t - 2.0 * t + 1.0)).collect();
        let s = smooth(&cubic, 4);
        for (a, b) in cubic.iter().zip(&s) {
            assert!((*a - *b).length() < 1e-9);
        }
        let mut spiky = vec![DVec3::ZERO; 30];
        spiky[15] = DVec3::X;
        let s = smooth(&spiky, 3);
        assert!((spiky[15] - s[15]).x > 0.6, "most of a one-sample spike is residual");
    }

    #[test]
    fn the_window_follows_the_frame_rate() {
        assert_eq!(half_window(120.0, 0.1), 6);
        assert_eq!(half_window(24.0, 0.1), 2);
        assert_eq!(half_window(f64::NAN, 0.1), 2);
    }
}
