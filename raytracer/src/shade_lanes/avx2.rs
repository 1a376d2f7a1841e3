//! The AVX2 forms of the `shade_lanes` kernels: the scalar arithmetic of each lane, eight
//! lanes per instruction (see the parent module for why the bits are the same).
//!
//! Callers check the CPU first. Macros, not closures, wrap the intrinsics: a closure would
//! not inherit the functions' target features.

use std::arch::x86_64::*;
use std::f32::consts::{FRAC_1_PI, FRAC_PI_4};

use glam::{Vec2, Vec3};

use super::{DiffuseLanes, Incoming, LANES, Rows, spawn};
use crate::{integrator::ShadowRay, material::BsdfSample};

macro_rules! ld {
    ($row:expr) => {
        _mm256_loadu_ps($row.as_ptr())
    };
}
macro_rules! splat {
    ($v:expr) => {
        _mm256_set1_ps($v)
    };
}
macro_rules! add {
    ($a:expr, $b:expr) => {
        _mm256_add_ps($a, $b)
    };
}
macro_rules! sub {
    ($a:expr, $b:expr) => {
        _mm256_sub_ps($a, $b)
    };
}
macro_rules! mul {
    ($a:expr, $b:expr) => {
        _mm256_mul_ps($a, $b)
    };
}
macro_rules! div {
    ($a:expr, $b:expr) => {
        _mm256_div_ps($a, $b)
    };
}
/// `(x0 y0 + x1 y1) + x2 y2`, as `Vec3::dot`.
macro_rules! dot {
    ($x:expr, $y:expr) => {
        add!(add!(mul!($x[0], $y[0]), mul!($x[1], $y[1])), mul!($x[2], $y[2]))
    };
}
macro_rules! rows {
    ($r:expr) => {
        [ld!($r[0]), ld!($r[1]), ld!($r[2])]
    };
}
/// Lane mask of `active`.
macro_rules! active {
    ($a:expr) => {
        $a.iter().enumerate().fold(0u32, |m, (k, &on)| m | (u32::from(on) << k))
    };
}
macro_rules! store {
    ($v:expr) => {{
        let mut out = [0f32; LANES];
        _mm256_storeu_ps(out.as_mut_ptr(), $v);
        out
    }};
}

/// `super::rect_incoming` with AVX2.
#[target_feature(enable = "avx2")]
pub(super) unsafe fn rect_incoming(lanes: &DiffuseLanes, light: [Vec3; 5], area: f32, u: &[Vec2; LANES]) -> Incoming {
    let [corner, eu, ev, n, radiance] = light;
    let (ux, uy) = (u.map(|v| v.x), u.map(|v| v.y));
    // SAFETY (whole body): AVX2 is enabled; every load and store is of an 8-lane row.
    unsafe {
        let (ux, uy) = (ld!(ux), ld!(uy));
        let p = rows!(lanes.p);
        let d: [__m256; 3] = std::array::from_fn(|a| {
            let y = add!(add!(splat!(corner[a]), mul!(ux, splat!(eu[a]))), mul!(uy, splat!(ev[a])));
            sub!(y, p[a])
        });
        let dist2 = dot!(d, d);
        let dist = _mm256_sqrt_ps(dist2);
        let wi = [div!(d[0], dist), div!(d[1], dist), div!(d[2], dist)];
        let ln = [splat!(n.x), splat!(n.y), splat!(n.z)];
        let cos_l = _mm256_xor_ps(dot!(wi, ln), splat!(-0.0));
        let pdf = div!(dist2, mul!(cos_l, splat!(area)));
        let zero = _mm256_setzero_ps();
        let finite = _mm256_cmp_ps::<_CMP_LT_OQ>(_mm256_andnot_ps(splat!(-0.0), dist2), splat!(f32::INFINITY));
        let keep = _mm256_and_ps(
            _mm256_and_ps(_mm256_cmp_ps::<_CMP_NEQ_UQ>(dist2, zero), finite),
            _mm256_cmp_ps::<_CMP_GT_OQ>(cos_l, zero),
        );
        let mask = _mm256_movemask_ps(keep) as u32;
        Incoming {
            wi: [store!(wi[0]), store!(wi[1]), store!(wi[2])],
            dist: store!(dist),
            li_over_pdf: std::array::from_fn(|a| store!(div!(splat!(radiance[a]), pdf))),
            pdf: Some(store!(pdf)),
            ok: std::array::from_fn(|k| mask & (1 << k) != 0),
        }
    }
}

/// `super::diffuse_nee` with AVX2.
#[target_feature(enable = "avx2")]
pub(super) unsafe fn diffuse_nee(
    lanes: &DiffuseLanes,
    inc: &Incoming,
    skip: Option<usize>,
    mis: bool,
    out: &mut [Option<ShadowRay>; LANES],
) {
    // SAFETY (whole body): AVX2 is enabled; every load and store is of an 8-lane row.
    let (ok, contribution, cos_g) = unsafe {
        let zero = _mm256_setzero_ps();
        let wi = rows!(inc.wi);
        let (n, ng) = (rows!(lanes.n), rows!(lanes.ng));
        let (cos_s, cos_g) = (dot!(wi, n), dot!(wi, ng));
        // `DiffuseBsdf::eval`: `f cos` and the density.
        let k_cos = mul!(splat!(FRAC_1_PI), cos_s);
        let pb = mul!(_mm256_max_ps(cos_s, zero), splat!(FRAC_1_PI));
        let (albedo, beta, li) = (rows!(lanes.albedo), rows!(lanes.beta), rows!(inc.li_over_pdf));
        let contrib: [__m256; 3] = std::array::from_fn(|a| mul!(mul!(beta[a], mul!(albedo[a], k_cos)), li[a]));
        let all_zero = _mm256_and_ps(
            _mm256_and_ps(_mm256_cmp_ps::<_CMP_EQ_OQ>(contrib[0], zero), _mm256_cmp_ps::<_CMP_EQ_OQ>(contrib[1], zero)),
            _mm256_cmp_ps::<_CMP_EQ_OQ>(contrib[2], zero),
        );
        // `warp::power_heuristic`: 1 where `f^2` is infinite, 0 where `f^2 + g^2` is 0.
        let w = match inc.pdf {
            Some(pdf) if mis => {
                let pdf = ld!(pdf);
                let (f2, g2) = (mul!(pdf, pdf), mul!(pb, pb));
                let sum = add!(f2, g2);
                let w = _mm256_blendv_ps(div!(f2, sum), zero, _mm256_cmp_ps::<_CMP_EQ_OQ>(sum, zero));
                _mm256_blendv_ps(w, splat!(1.0), _mm256_cmp_ps::<_CMP_EQ_OQ>(f2, splat!(f32::INFINITY)))
            }
            _ => splat!(1.0),
        };
        let keep = _mm256_and_ps(
            _mm256_andnot_ps(all_zero, _mm256_cmp_ps::<_CMP_GT_OQ>(cos_s, zero)),
            _mm256_cmp_ps::<_CMP_GT_OQ>(cos_g, zero),
        );
        let ok = _mm256_movemask_ps(keep) as u32 & active!(lanes.active) & active!(inc.ok);
        let contribution: Rows = std::array::from_fn(|a| store!(mul!(w, contrib[a])));
        (ok, contribution, store!(cos_g))
    };
    for (k, o) in out.iter_mut().enumerate() {
        *o = (ok & (1 << k) != 0).then(|| ShadowRay {
            origin: spawn(lanes, k, cos_g[k]),
            dir: Vec3::new(inc.wi[0][k], inc.wi[1][k], inc.wi[2][k]),
            dist: inc.dist[k],
            skip,
            contribution: Vec3::new(contribution[0][k], contribution[1][k], contribution[2][k]),
        });
    }
}

/// `super::diffuse_samples` with AVX2.
#[target_feature(enable = "avx2")]
pub(super) unsafe fn diffuse_samples(lanes: &DiffuseLanes, u: &[Vec2; LANES], out: &mut [Option<BsdfSample>; LANES]) {
    let (ux, uy) = (u.map(|v| v.x), u.map(|v| v.y));
    // `warp::sin_cos_quarter`, Horner form, the scalar constants.
    macro_rules! sin_cos_quarter {
        ($a:expr) => {{
            let a = $a;
            let a2 = mul!(a, a);
            let s = mul!(
                a,
                add!(
                    splat!(1.0),
                    mul!(
                        a2,
                        add!(
                            splat!(-1.0 / 6.0),
                            mul!(
                                a2,
                                add!(
                                    splat!(1.0 / 120.0),
                                    mul!(a2, add!(splat!(-1.0 / 5040.0), mul!(a2, splat!(1.0 / 362_880.0))))
                                )
                            )
                        )
                    )
                )
            );
            let c = add!(
                splat!(1.0),
                mul!(
                    a2,
                    add!(
                        splat!(-0.5),
                        mul!(
                            a2,
                            add!(
                                splat!(1.0 / 24.0),
                                mul!(
                                    a2,
                                    add!(
                                        splat!(-1.0 / 720.0),
                                        mul!(a2, add!(splat!(1.0 / 40_320.0), mul!(a2, splat!(-1.0 / 3_628_800.0))))
                                    )
                                )
                            )
                        )
                    )
                )
            );
            (s, c)
        }};
    }
    // SAFETY (whole body): AVX2 is enabled; every load and store is of an 8-lane row.
    let (ok, wi, pdf) = unsafe {
        let zero = _mm256_setzero_ps();
        let one = splat!(1.0);
        // `warp::concentric_disk`: both wedges, one kept per lane; the centre maps to 0.
        let ox = sub!(mul!(splat!(2.0), ld!(ux)), one);
        let oy = sub!(mul!(splat!(2.0), ld!(uy)), one);
        let abs = |v| _mm256_andnot_ps(splat!(-0.0), v);
        let wide = _mm256_cmp_ps::<_CMP_GT_OQ>(abs(ox), abs(oy));
        let (s1, c1) = sin_cos_quarter!(mul!(splat!(FRAC_PI_4), div!(oy, ox)));
        let (s2, c2) = sin_cos_quarter!(mul!(splat!(FRAC_PI_4), div!(ox, oy)));
        let centre = _mm256_and_ps(_mm256_cmp_ps::<_CMP_EQ_OQ>(ox, zero), _mm256_cmp_ps::<_CMP_EQ_OQ>(oy, zero));
        let dx = _mm256_blendv_ps(_mm256_blendv_ps(mul!(oy, s2), mul!(ox, c1), wide), zero, centre);
        let dy = _mm256_blendv_ps(_mm256_blendv_ps(mul!(oy, c2), mul!(ox, s1), wide), zero, centre);
        let z = _mm256_sqrt_ps(_mm256_max_ps(sub!(one, add!(mul!(dx, dx), mul!(dy, dy))), zero));
        // `Frame::to_world`, then `normalize` (times the reciprocal length).
        let (t, b, n) = (rows!(lanes.t), rows!(lanes.b), rows!(lanes.n));
        let w: [__m256; 3] = std::array::from_fn(|a| add!(add!(mul!(dx, t[a]), mul!(dy, b[a])), mul!(z, n[a])));
        let rcp = div!(one, _mm256_sqrt_ps(dot!(w, w)));
        let wi = [mul!(w[0], rcp), mul!(w[1], rcp), mul!(w[2], rcp)];
        let ng = rows!(lanes.ng);
        let keep = _mm256_and_ps(_mm256_cmp_ps::<_CMP_GT_OQ>(z, zero), _mm256_cmp_ps::<_CMP_GT_OQ>(dot!(wi, ng), zero));
        let ok = _mm256_movemask_ps(keep) as u32 & active!(lanes.active);
        let pdf = mul!(_mm256_max_ps(z, zero), splat!(FRAC_1_PI));
        (ok, [store!(wi[0]), store!(wi[1]), store!(wi[2])], store!(pdf))
    };
    for (k, o) in out.iter_mut().enumerate() {
        *o = (ok & (1 << k) != 0).then(|| BsdfSample {
            wi: Vec3::new(wi[0][k], wi[1][k], wi[2][k]),
            weight: Vec3::new(lanes.albedo[0][k], lanes.albedo[1][k], lanes.albedo[2][k]),
            pdf: pdf[k],
        });
    }
}
