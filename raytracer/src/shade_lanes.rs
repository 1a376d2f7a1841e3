//! The wavefront's shading in lanes: the light and continue stages of the commonest vertex,
//! a Lambertian surface lit by rect, point and sun lights, for eight paths at once.
//!
//! Each kernel is the scalar code it replaces (`light::PreparedLight::sample` of a rect,
//! point or sun light, `material::DiffuseBsdf::eval` and `sample`, `warp`,
//! `integrator::light_sample`, `tracer::spawn_origin`) rewritten over structure-of-arrays
//! lanes, operation for
//! operation and in the same order, without branches: where the scalar code returns early a
//! lane computes on and is masked out at the end (its values, inf or NaN included, are
//! thrown away). IEEE addition, multiplication, division and square root round the same in
//! a vector register as in a scalar one and Rust never contracts them into FMAs, so every
//! kept lane has the scalar code's bits; `shade_lanes::tests` checks it lane by lane, and
//! the render tests check whole frames against the start-to-finish path tracer.
//!
//! Two forms of each kernel: AVX2 intrinsics (`shade_lanes::avx2`, eight lanes per
//! instruction), which [`Simd::Avx2`] selects, and plain loops over the `[f32; LANES]` rows
//! (the baseline). The compiler does not vectorise the loops (the selects and the array of
//! results defeat it; `perf annotate` showed scalar `mulss` only), so the baseline is the
//! scalar code in lane order.

// The workspace denies unsafe code; this module is an exception like `sampler::lanes`: the
// AVX2 copies are `#[target_feature]` functions called only after the CPU was checked.
#![allow(unsafe_code)]

use std::f32::consts::{FRAC_1_PI, FRAC_PI_4};

use glam::{Vec2, Vec3};

use crate::{
    geometry::Frame,
    integrator::ShadowRay,
    light::PreparedLight,
    material::{BsdfSample, DiffuseBsdf},
    sampler::lanes::LANES,
    simd::Simd,
    tracer::Surface,
    warp::sin_cos_quarter,
};

/// Three rows: x, y, z of eight lanes.
type Rows = [[f32; LANES]; 3];

/// The Lambertian vertices of up to eight paths, lane by lane (inactive lanes hold zeros).
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct DiffuseLanes {
    /// Lanes that hold a vertex.
    pub(crate) active: [bool; LANES],
    p: Rows,
    /// Geometric normal, on the incoming side.
    ng: Rows,
    /// Shading frame.
    t: Rows,
    b: Rows,
    n: Rows,
    albedo: Rows,
    /// Path throughput.
    beta: Rows,
}

impl DiffuseLanes {
    /// Marks every lane inactive (the rows keep their old values: finite, and masked out).
    pub(crate) fn clear(&mut self) {
        self.active = [false; LANES];
    }

    /// Whether some lane holds a vertex (else the kernels have nothing to do: a batch of
    /// GGX or textured surfaces only).
    pub(crate) fn any(&self) -> bool {
        self.active.contains(&true)
    }

    /// Puts the vertex `surface` with BSDF `bsdf` of a path of throughput `beta` into lane `k`.
    pub(crate) fn set(&mut self, k: usize, surface: &Surface, bsdf: &DiffuseBsdf, beta: Vec3) {
        self.active[k] = true;
        let frame = bsdf.frame();
        let rows = [
            (&mut self.p, surface.p),
            (&mut self.ng, surface.ng),
            (&mut self.t, frame.t),
            (&mut self.b, frame.b),
            (&mut self.n, frame.n),
            (&mut self.albedo, bsdf.albedo()),
            (&mut self.beta, beta),
        ];
        for (rows, v) in rows {
            for (axis, row) in rows.iter_mut().enumerate() {
                row[k] = v[axis];
            }
        }
    }
}

/// A light sample at every lane (`light::LightSample`): direction, distance, `L / pdf`, the
/// light's density for MIS (rect lights only) and the lanes that have one.
struct Incoming {
    wi: Rows,
    dist: [f32; LANES],
    li_over_pdf: Rows,
    pdf: Option<[f32; LANES]>,
    ok: [bool; LANES],
}

/// Next-event samples of light `light` (index `index`) at every active lane, with samples
/// `u`, MIS-weighted with the power heuristic when `mis`: lane by lane what
/// `integrator::light_sample` returns for that vertex. False, with `out` untouched, for a
/// sphere light, which has no lane form (its samples are taken path by path).
pub(crate) fn light_samples(
    simd: Simd,
    lanes: &DiffuseLanes,
    light: &PreparedLight,
    index: usize,
    u: &[Vec2; LANES],
    mis: bool,
    out: &mut [Option<ShadowRay>; LANES],
) -> bool {
    #[cfg(target_arch = "x86_64")]
    let avx2 = simd == Simd::Avx2 && simd.available();
    #[cfg(not(target_arch = "x86_64"))]
    let avx2 = false;
    let _ = simd;
    let incoming = match *light {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: the CPU supports AVX2 (checked above).
        PreparedLight::Rect { corner, u: eu, v: ev, n, area, radiance, .. } if avx2 => unsafe {
            avx2::rect_incoming(lanes, [corner, eu, ev, n, radiance], area, u)
        },
        PreparedLight::Rect { corner, u: eu, v: ev, n, area, radiance, .. } => {
            rect_incoming(lanes, [corner, eu, ev, n, radiance], area, u)
        }
        PreparedLight::Point { position, intensity } => point_incoming(lanes, position, intensity),
        PreparedLight::Sun { frame, one_minus_cos_max, emission } => {
            sun_incoming(frame, one_minus_cos_max, emission, u)
        }
        PreparedLight::Sphere { .. } => return false,
    };
    // A rect light is skipped by its own shadow ray (it has a surface).
    let skip = light.has_surface().then_some(index);
    #[cfg(target_arch = "x86_64")]
    if avx2 {
        // SAFETY: the CPU supports AVX2 (checked above).
        unsafe { avx2::diffuse_nee(lanes, &incoming, skip, mis, out) };
        return true;
    }
    diffuse_nee(lanes, &incoming, skip, mis, out);
    true
}

/// `PreparedLight::sample` of a rect light (`[corner, u, v, n, radiance]`, `area`): a
/// uniform point on it, its density converted to solid angle.
fn rect_incoming(lanes: &DiffuseLanes, light: [Vec3; 5], area: f32, u: &[Vec2; LANES]) -> Incoming {
    let [corner, eu, ev, n, radiance] = light;
    let mut d: Rows = [[0.0; LANES]; 3];
    for (axis, row) in d.iter_mut().enumerate() {
        for k in 0..LANES {
            // `y = corner + u.x eu + u.y ev`, then `d = y - p`.
            row[k] = (corner[axis] + u[k].x * eu[axis] + u[k].y * ev[axis]) - lanes.p[axis][k];
        }
    }
    let dist2 = dot(&d, &d);
    let dist = dist2.map(f32::sqrt);
    let wi: Rows = std::array::from_fn(|axis| std::array::from_fn(|k| d[axis][k] / dist[k]));
    let cos_l: [f32; LANES] = std::array::from_fn(|k| -(wi[0][k] * n.x + wi[1][k] * n.y + wi[2][k] * n.z));
    let pdf: [f32; LANES] = std::array::from_fn(|k| dist2[k] / (cos_l[k] * area));
    Incoming {
        wi,
        dist,
        li_over_pdf: std::array::from_fn(|axis| std::array::from_fn(|k| radiance[axis] / pdf[k])),
        pdf: Some(pdf),
        ok: std::array::from_fn(|k| dist2[k] != 0.0 && dist2[k].is_finite() && cos_l[k] > 0.0),
    }
}

/// `PreparedLight::sample` of a point light: its one direction, `L_i = I / r^2`.
fn point_incoming(lanes: &DiffuseLanes, position: Vec3, intensity: Vec3) -> Incoming {
    let d: Rows = std::array::from_fn(|axis| std::array::from_fn(|k| position[axis] - lanes.p[axis][k]));
    let dist2 = dot(&d, &d);
    let dist = dist2.map(f32::sqrt);
    Incoming {
        wi: std::array::from_fn(|axis| std::array::from_fn(|k| d[axis][k] / dist[k])),
        dist,
        li_over_pdf: std::array::from_fn(|axis| std::array::from_fn(|k| intensity[axis] / dist2[k])),
        pdf: None,
        ok: std::array::from_fn(|k| dist2[k] != 0.0 && dist2[k].is_finite()),
    }
}

/// `PreparedLight::sample` of the sun: its direction for a delta sun, else a uniform
/// direction in its cone (`warp::uniform_cone`, whose `cos` and `sin` of `phi` are libm's,
/// lane by lane).
fn sun_incoming(frame: Frame, one_minus_cos_max: f32, emission: Vec3, u: &[Vec2; LANES]) -> Incoming {
    let rows = |v: [Vec3; LANES]| -> Rows { std::array::from_fn(|axis| std::array::from_fn(|k| v[k][axis])) };
    let (wi, li) = if one_minus_cos_max == 0.0 {
        ([frame.n; LANES], emission)
    } else {
        let wi = u.map(|u| frame.to_world(crate::warp::uniform_cone(u, one_minus_cos_max)).normalize());
        (wi, emission * (2.0 * std::f32::consts::PI * one_minus_cos_max))
    };
    Incoming {
        wi: rows(wi),
        dist: [f32::INFINITY; LANES],
        li_over_pdf: rows([li; LANES]),
        pdf: None,
        ok: [true; LANES],
    }
}

/// The Lambertian end of a next-event sample at every lane: `DiffuseBsdf::eval` (`f cos`
/// and the BSDF's density), the contribution `beta f cos L / pdf`, the power heuristic
/// against the light's density (when it has one and `mis`), the shadow ray's origin.
fn diffuse_nee(
    lanes: &DiffuseLanes,
    inc: &Incoming,
    skip: Option<usize>,
    mis: bool,
    out: &mut [Option<ShadowRay>; LANES],
) {
    let wi = &inc.wi;
    let cos_s = dot(wi, &lanes.n);
    let cos_g = dot(wi, &lanes.ng);
    for (k, o) in out.iter_mut().enumerate() {
        let k_cos = FRAC_1_PI * cos_s[k];
        let pb = cos_s[k].max(0.0) * FRAC_1_PI;
        let c: [f32; 3] = std::array::from_fn(|axis| {
            lanes.beta[axis][k] * (lanes.albedo[axis][k] * k_cos) * inc.li_over_pdf[axis][k]
        });
        let w = match inc.pdf {
            Some(pdf) if mis => power_heuristic(pdf[k], pb),
            _ => 1.0,
        };
        let ok = lanes.active[k] && inc.ok[k] && cos_s[k] > 0.0 && cos_g[k] > 0.0 && c != [0.0; 3];
        *o = ok.then(|| ShadowRay {
            origin: spawn(lanes, k, cos_g[k]),
            dir: Vec3::new(wi[0][k], wi[1][k], wi[2][k]),
            dist: inc.dist[k],
            skip,
            contribution: w * Vec3::from(c),
        });
    }
}

/// Cosine-weighted BSDF samples of every active lane with samples `u`: lane by lane what
/// `DiffuseBsdf::sample` returns.
pub(crate) fn diffuse_samples(
    simd: Simd,
    lanes: &DiffuseLanes,
    u: &[Vec2; LANES],
    out: &mut [Option<BsdfSample>; LANES],
) {
    #[cfg(target_arch = "x86_64")]
    if simd == Simd::Avx2 && simd.available() {
        // SAFETY: the CPU supports AVX2 (checked just above).
        return unsafe { avx2::diffuse_samples(lanes, u, out) };
    }
    let _ = simd;
    diffuse_samples_body(lanes, u, out)
}

#[inline(always)]
fn diffuse_samples_body(lanes: &DiffuseLanes, u: &[Vec2; LANES], out: &mut [Option<BsdfSample>; LANES]) {
    // `warp::cosine_hemisphere`: the concentric disk, both wedges computed, one kept.
    let mut local: Rows = [[0.0; LANES]; 3];
    for k in 0..LANES {
        let (ox, oy) = (2.0 * u[k].x - 1.0, 2.0 * u[k].y - 1.0);
        let wide = ox.abs() > oy.abs();
        let (s1, c1) = sin_cos_quarter(FRAC_PI_4 * (oy / ox));
        let (s2, c2) = sin_cos_quarter(FRAC_PI_4 * (ox / oy));
        let centre = ox == 0.0 && oy == 0.0;
        let dx = if centre {
            0.0
        } else if wide {
            ox * c1
        } else {
            oy * s2
        };
        let dy = if centre {
            0.0
        } else if wide {
            ox * s1
        } else {
            oy * c2
        };
        local[0][k] = dx;
        local[1][k] = dy;
        local[2][k] = (1.0 - (dx * dx + dy * dy)).max(0.0).sqrt();
    }
    // `Frame::to_world`, then `normalize` (times the reciprocal length).
    let w: Rows = std::array::from_fn(|axis| {
        std::array::from_fn(|k| {
            local[0][k] * lanes.t[axis][k] + local[1][k] * lanes.b[axis][k] + local[2][k] * lanes.n[axis][k]
        })
    });
    let len2 = dot(&w, &w);
    let mut wi: Rows = [[0.0; LANES]; 3];
    for k in 0..LANES {
        let rcp = 1.0 / len2[k].sqrt();
        for axis in 0..3 {
            wi[axis][k] = w[axis][k] * rcp;
        }
    }
    let cos_g = dot(&wi, &lanes.ng);
    for (k, o) in out.iter_mut().enumerate() {
        *o = (lanes.active[k] && local[2][k] > 0.0 && cos_g[k] > 0.0).then(|| BsdfSample {
            wi: Vec3::new(wi[0][k], wi[1][k], wi[2][k]),
            weight: Vec3::new(lanes.albedo[0][k], lanes.albedo[1][k], lanes.albedo[2][k]),
            pdf: local[2][k].max(0.0) * FRAC_1_PI,
        });
    }
}

/// `x . y` lane by lane, `(x0 y0 + x1 y1) + x2 y2` as `Vec3::dot`.
#[inline(always)]
fn dot(x: &Rows, y: &Rows) -> [f32; LANES] {
    std::array::from_fn(|k| x[0][k] * y[0][k] + x[1][k] * y[1][k] + x[2][k] * y[2][k])
}

/// `warp::power_heuristic`, branch-free.
#[inline(always)]
fn power_heuristic(f: f32, g: f32) -> f32 {
    let (f2, g2) = (f * f, g * g);
    let sum = f2 + g2;
    let w = f2 / sum;
    if f2.is_infinite() {
        1.0
    } else if sum == 0.0 {
        0.0
    } else {
        w
    }
}

/// `tracer::spawn_origin` of lane `k`'s vertex for a direction whose cosine with the
/// geometric normal is `cos_g`.
#[inline(always)]
fn spawn(lanes: &DiffuseLanes, k: usize, cos_g: f32) -> Vec3 {
    let ng = Vec3::new(lanes.ng[0][k], lanes.ng[1][k], lanes.ng[2][k]);
    let p = Vec3::new(lanes.p[0][k], lanes.p[1][k], lanes.p[2][k]);
    crate::geometry::offset_ray_origin(p, if cos_g >= 0.0 { ng } else { -ng })
}

#[cfg(target_arch = "x86_64")]
mod avx2;
#[cfg(test)]
mod tests;
