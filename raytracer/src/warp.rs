//! Warps from uniform `[0, 1)^2` samples to directions and points, with their densities.
//!
//! Each warp maps stratified Sobol points to stratified points of the target domain; see
//! pbrt-v4 §A.5 ("Sampling Multidimensional Functions").

use std::f32::consts::{FRAC_1_PI, FRAC_PI_4, PI};

use glam::{Vec2, Vec3};

/// Shirley & Chiu 1997, "A Low Distortion Map Between Disk and Square": maps the square to
/// the unit disk with low area distortion, preserving stratification (pbrt-v4 §A.5.1,
/// `SampleUniformDiskConcentric`).
///
/// Both wedges need the cosine and sine of `a = pi/4 * ratio` with `|ratio| <= 1` only (the
/// second wedge's angle is `pi/2 - a`, whose cosine and sine are `sin a` and `cos a`), so they
/// come from [`sin_cos_quarter`] rather than a general `sin_cos`: `perf` put libm's `sincosf`
/// at 2 % of a frame of the Mitsuba reference scene.
pub(crate) fn concentric_disk(u: Vec2) -> Vec2 {
    let o = 2.0 * u - Vec2::ONE;
    if o.x == 0.0 && o.y == 0.0 {
        return Vec2::ZERO;
    }
    if o.x.abs() > o.y.abs() {
        let (s, c) = sin_cos_quarter(FRAC_PI_4 * (o.y / o.x));
        o.x * Vec2::new(c, s)
    } else {
        let (s, c) = sin_cos_quarter(FRAC_PI_4 * (o.x / o.y));
        o.y * Vec2::new(s, c)
    }
}

/// `(sin a, cos a)` for `|a| <= pi/4`, by their Taylor polynomials to degree 9 and 10 (in
/// Horner form, plain f32 arithmetic, so the same bits on every CPU): the first omitted terms
/// are below `(pi/4)^11 / 11! = 1.7e-9` and `(pi/4)^12 / 12! = 1.1e-10`, so the error is the
/// f32 rounding of the evaluation, a few units in the last place (the tests bound it by 3e-7).
#[inline]
pub(crate) fn sin_cos_quarter(a: f32) -> (f32, f32) {
    let a2 = a * a;
    let sin = a * (1.0 + a2 * (-1.0 / 6.0 + a2 * (1.0 / 120.0 + a2 * (-1.0 / 5040.0 + a2 * (1.0 / 362_880.0)))));
    let cos =
        1.0 + a2 * (-0.5 + a2 * (1.0 / 24.0 + a2 * (-1.0 / 720.0 + a2 * (1.0 / 40_320.0 + a2 * (-1.0 / 3_628_800.0)))));
    (sin, cos)
}

/// Cosine-weighted direction on the hemisphere around +z, by Malley's method: project a
/// uniform disk point up onto the hemisphere (pbrt-v4 §A.5.3). Density `cos(theta) / pi` per
/// unit solid angle.
pub(crate) fn cosine_hemisphere(u: Vec2) -> Vec3 {
    let d = concentric_disk(u);
    let z = (1.0 - d.length_squared()).max(0.0).sqrt();
    Vec3::new(d.x, d.y, z)
}

/// Density of [`cosine_hemisphere`] for a direction with `cos_theta` to the axis.
pub(crate) fn cosine_hemisphere_pdf(cos_theta: f32) -> f32 {
    cos_theta.max(0.0) * FRAC_1_PI
}

/// Uniform direction in the cone of half-angle `theta_max` around +z (pbrt-v4 §A.5.4,
/// `SampleUniformCone`), given `one_minus_cos_max = 1 - cos(theta_max)`.
///
/// `cos(theta)` is uniform in `[cos(theta_max), 1]`. For the tiny cones of a sun disk
/// (~0.27 degrees) `1 - cos` is computed by the caller as `2 sin^2(theta_max / 2)` and
/// `sin^2(theta) = (1 - cos)(1 + cos)` is formed from the small quantity `1 - cos`, so no
/// precision is lost to cancellation near 1. Density: `1 / (2 pi (1 - cos(theta_max)))`.
pub(crate) fn uniform_cone(u: Vec2, one_minus_cos_max: f32) -> Vec3 {
    let one_minus_cos = u.x * one_minus_cos_max;
    let cos_theta = 1.0 - one_minus_cos;
    let sin_theta = (one_minus_cos * (2.0 - one_minus_cos)).max(0.0).sqrt();
    let phi = 2.0 * PI * u.y;
    Vec3::new(sin_theta * phi.cos(), sin_theta * phi.sin(), cos_theta)
}

/// Veach's power heuristic with exponent 2 for one sample from each of two strategies
/// (Veach 1997, "Robust Monte Carlo Methods for Light Transport Simulation", §9.2.4;
/// pbrt-v4 §2.2.3): `w_f = f^2 / (f^2 + g^2)`.
pub(crate) fn power_heuristic(pdf_f: f32, pdf_g: f32) -> f32 {
    let f2 = pdf_f * pdf_f;
    let g2 = pdf_g * pdf_g;
    if f2.is_infinite() {
        return 1.0;
    }
    if f2 + g2 == 0.0 {
        return 0.0;
    }
    f2 / (f2 + g2)
}

#[cfg(test)]
mod tests;
