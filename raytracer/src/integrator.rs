//! Unidirectional path tracing with next-event estimation and multiple importance sampling.
//!
//! The estimator is pbrt-v4's `PathIntegrator` (§13.4) reduced to Lambertian surfaces:
//!
//! * At every surface vertex each light gets one next-event-estimation (NEE) sample with a
//!   shadow ray: rect lights by uniform area sampling converted to solid angle, sphere lights
//!   uniformly in the cone they subtend (`sphere`), point lights and a zero-diameter sun
//!   along their single direction, a finite sun uniformly over its cone.
//! * The path continues along a cosine-weighted BSDF sample. If that ray reaches the front of
//!   a rect or sphere light, its emission is added too, so each such light is estimated by two
//!   strategies, combined with Veach's power heuristic (Veach 1997, §9.2; one sample per
//!   strategy per light: `w_nee = p_l^2 / (p_l^2 + p_b^2)` and `w_bsdf = p_b^2 / (p_b^2 +
//!   p_l^2)`, where `p_l` is that light's own solid-angle density — no light-selection
//!   probability enters because every light is sampled). Delta lights and the sun are NEE
//!   only; the constant environment is BSDF only (weight one), which keeps the white furnace
//!   exact.
//! * An environment map gets one NEE sample per vertex, importance-sampled by luminance
//!   (`envmap`; its shadow ray must escape), and a BSDF ray that escapes adds the map's
//!   radiance with the power heuristic against the map's density in that direction — the
//!   very density NEE samples with (same texel lookup, same piecewise-constant table).
//! * Emissive mesh triangles (`Material::Pbr` with emission) are lights too: one NEE sample
//!   per vertex picks a triangle by power and a uniform point on it (`emitters`), and a BSDF
//!   ray that hits an emissive triangle adds its emission weighted by the power heuristic
//!   against that sample's density (light-selection probability included, since only one
//!   triangle is sampled). Camera rays see emission with weight one. [`RectStrategy`]
//!   switches these two strategies like the rect-light ones.
//! * Camera rays see rect and sphere lights (front side: radiance; back side or inside:
//!   black) and the environment with weight one.
//! * `max_depth` counts path segments (Mitsuba semantics, see
//!   [`RenderSettings::max_depth`](crate::RenderSettings::max_depth)): emission reached by
//!   segment `k` (camera ray = segment 1, NEE shadow rays included) is added only when
//!   `k <= max_depth`.
//! * Russian roulette from the fourth segment on: continue with probability
//!   `q = min(1, max_channel(beta))` and divide `beta` by `q` (pbrt-v4 §14.5.4 uses
//!   `1 - q` as termination probability). While `beta >= 1` in some channel nothing is
//!   terminated, so the white furnace (albedo 1, `beta` exactly 1) has zero variance.

use glam::Vec3;

use crate::{
    camera::CameraRays,
    geometry::make_ray,
    material::{Bsdf, albedo},
    sampler::PixelSampler,
    tracer::{Hit, SceneTracer, spawn_origin},
    warp::power_heuristic,
};

/// Which strategies estimate the emission of lights that both NEE and BSDF rays reach (rect
/// and sphere lights, emissive triangles, an environment map). `Mis` is what renders use;
/// the others exist so tests can check that both strategies agree with MIS.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum RectStrategy {
    /// NEE and BSDF sampling, power-heuristic weights.
    Mis,
    /// NEE only (BSDF rays that hit a rect light add nothing, except camera rays).
    #[cfg_attr(not(test), allow(dead_code))]
    NeeOnly,
    /// BSDF sampling only (no shadow rays toward rect lights).
    BsdfOnly,
}

/// Segment depth from which Russian roulette may end paths.
const RR_START_DEPTH: u32 = 3;

/// The result of one camera sample.
#[derive(Debug, Clone, Copy)]
pub(crate) struct PathSample {
    pub(crate) radiance: Vec3,
    /// The camera ray hit geometry (a mesh, the ground or a rect light).
    pub(crate) hit: bool,
    /// Rays traced (camera, continuation and shadow rays).
    pub(crate) rays: u64,
}

/// Traces one path from the camera ray from `origin` along `dir`, whose
/// closest hit the caller has found already (`first_hit`, the intersect stage: see
/// `render`); `sampler` stands at this sample's first integrator dimension.
pub(crate) fn trace_path(
    tracer: &SceneTracer<'_>,
    origin: Vec3,
    dir: Vec3,
    first_hit: Option<Hit>,
    max_depth: u32,
    strategy: RectStrategy,
    sampler: &mut PixelSampler<'_>,
) -> PathSample {
    let mut l = Vec3::ZERO;
    let mut beta = Vec3::ONE;
    let mut rays = 0u64;
    let mut camera_hit = false;
    let mut ray = make_ray(origin, dir, f32::INFINITY);
    // Solid-angle density of the BSDF sample that produced `ray`; `None` for the camera ray.
    let mut prev_bsdf_pdf: Option<f32> = None;
    let mut depth = 0u32; // Segments traced so far.

    loop {
        let hit = if depth == 0 { first_hit } else { tracer.closest(ray) };
        rays += 1;
        depth += 1;
        if depth == 1 {
            camera_hit = hit.is_some();
        }
        let emission_counts = depth <= max_depth;
        let wo_dir = Vec3::from(ray.direction);

        let surface = match hit {
            None => {
                // Escaped: a constant environment is reached by BSDF sampling only (weight 1); a
                // map is NEE-sampled too, so weigh against its density in this direction.
                if emission_counts {
                    let w = match (tracer.environment.sampled(), prev_bsdf_pdf, strategy) {
                        (None, ..) | (_, None, _) | (_, Some(_), RectStrategy::BsdfOnly) => 1.0,
                        (Some(_), Some(_), RectStrategy::NeeOnly) => 0.0,
                        (Some(map), Some(pb), RectStrategy::Mis) => power_heuristic(pb, map.pdf(wo_dir)),
                    };
                    l += beta * w * tracer.environment.radiance(wo_dir);
                }
                break;
            }
            Some(Hit::Light { t, index, front }) => {
                if front && emission_counts {
                    let light = &tracer.lights[index];
                    let w = match (prev_bsdf_pdf, strategy) {
                        (None, _) => 1.0,
                        (Some(_), RectStrategy::BsdfOnly) => 1.0,
                        (Some(_), RectStrategy::NeeOnly) => 0.0,
                        (Some(pb), RectStrategy::Mis) => {
                            power_heuristic(pb, light.pdf(Vec3::from(ray.origin), wo_dir, t))
                        }
                    };
                    l += beta * w * light.radiance();
                }
                break; // Lights do not reflect.
            }
            Some(Hit::Surface(s)) => s,
        };
        // An emissive mesh triangle: NEE samples it too (see `emitters`), so a BSDF-sampled
        // ray's emission is MIS-weighted against the exact density NEE would have used.
        if surface.emission != Vec3::ZERO && emission_counts {
            let w = match (prev_bsdf_pdf, strategy, surface.slot) {
                (None, ..) | (Some(_), RectStrategy::BsdfOnly, _) => 1.0,
                (Some(_), RectStrategy::NeeOnly, _) => 0.0,
                (Some(pb), RectStrategy::Mis, Some(slot)) => {
                    power_heuristic(pb, tracer.emitters.pdf(slot, wo_dir, surface.t, surface.ng))
                }
                (Some(_), RectStrategy::Mis, None) => 1.0,
            };
            l += beta * w * surface.emission;
        }
        if depth >= max_depth {
            break; // Any further segment would exceed max_depth.
        }

        let bsdf = Bsdf::new(&surface.material, -wo_dir, surface.ns, surface.ng);

        // Next-event estimation: one sample per light, dimensions consumed unconditionally
        // so the sample layout does not depend on what was hit.
        for (index, light) in tracer.lights.iter().enumerate() {
            let u = sampler.next_2d();
            let has_surface = light.has_surface();
            if has_surface && strategy == RectStrategy::BsdfOnly {
                continue;
            }
            let Some(ls) = light.sample(surface.p, u) else {
                continue;
            };
            let Some((f_cos, pb)) = bsdf.eval(ls.wi) else {
                continue;
            };
            let contrib = beta * f_cos * ls.li_over_pdf;
            if contrib == Vec3::ZERO {
                continue;
            }
            let w = match (ls.mis_pdf, strategy) {
                (Some(pl), RectStrategy::Mis) => power_heuristic(pl, pb),
                _ => 1.0,
            };
            let origin = spawn_origin(&surface, ls.wi);
            let skip = has_surface.then_some(index);
            rays += 1;
            if tracer.unoccluded(origin, ls.wi, ls.dist, skip) {
                l += w * contrib;
            }
        }

        // One NEE sample for the emissive triangles; its two dimensions are drawn whenever the
        // scene has any, so the layout depends on the scene only, not on the path.
        if !tracer.emitters.is_empty() {
            let u = sampler.next_2d();
            if strategy != RectStrategy::BsdfOnly
                && let Some(es) = tracer.emitters.sample(surface.p, u)
                && let Some((f_cos, pb)) = bsdf.eval(es.wi)
            {
                let contrib = beta * f_cos * es.li_over_pdf;
                if contrib != Vec3::ZERO {
                    let w = if strategy == RectStrategy::Mis { power_heuristic(es.pdf, pb) } else { 1.0 };
                    rays += 1;
                    if tracer.unoccluded(spawn_origin(&surface, es.wi), es.wi, es.dist, None) {
                        l += w * contrib;
                    }
                }
            }
        }

        // One NEE sample toward an environment map; its two dimensions are drawn whenever the
        // scene has a map, so the layout depends on the scene only.
        if let Some(map) = tracer.environment.sampled() {
            let u = sampler.next_2d();
            if strategy != RectStrategy::BsdfOnly
                && let Some(ls) = map.sample(u)
                && let Some((f_cos, pb)) = bsdf.eval(ls.wi)
            {
                let contrib = beta * f_cos * ls.li_over_pdf;
                if contrib != Vec3::ZERO {
                    let w = match (ls.mis_pdf, strategy) {
                        (Some(pl), RectStrategy::Mis) => power_heuristic(pl, pb),
                        _ => 1.0,
                    };
                    rays += 1;
                    if tracer.unoccluded(spawn_origin(&surface, ls.wi), ls.wi, ls.dist, None) {
                        l += w * contrib;
                    }
                }
            }
        }

        // Continue the path along a BSDF sample.
        let u_bsdf = sampler.next_2d();
        // The roulette's dimension is always reserved, and drawn only where it is read.
        let u_rr = if depth >= RR_START_DEPTH {
            sampler.next_1d()
        } else {
            sampler.skip(1);
            0.0
        };
        let Some(bs) = bsdf.sample(u_bsdf) else { break };
        beta *= bs.weight;
        if depth >= RR_START_DEPTH {
            let q = beta.max_element().min(1.0);
            if u_rr >= q || q.is_nan() {
                break;
            }
            beta /= q;
        }
        if beta == Vec3::ZERO {
            break;
        }
        prev_bsdf_pdf = Some(bs.pdf);
        ray = make_ray(spawn_origin(&surface, bs.wi), bs.wi, f32::INFINITY);
    }
    PathSample { radiance: l, hit: camera_hit, rays }
}

/// Surface information at the first hit of a camera ray (the AOVs).
#[derive(Debug, Clone, Copy)]
pub(crate) struct PrimaryHit {
    pub(crate) depth: f32,
    pub(crate) normal: Vec3,
    pub(crate) albedo: Vec3,
    pub(crate) mesh_id: u32,
    /// BVH slot of the triangle hit, for the face channels; `None` off the meshes.
    pub(crate) slot: Option<u32>,
    /// Skeleton joint at the hit (`u32::MAX` off the meshes or without joint ids).
    pub(crate) joint_id: u32,
}

impl PrimaryHit {
    /// What a pixel whose centre ray escapes stores.
    pub(crate) const MISS: Self = Self {
        depth: f32::INFINITY,
        normal: Vec3::ZERO,
        albedo: Vec3::ZERO,
        mesh_id: u32::MAX,
        slot: None,
        joint_id: u32::MAX,
    };
}

/// Traces the ray through the centre of `(x, y)` and reports the first hit.
pub(crate) fn primary_hit(tracer: &SceneTracer<'_>, camera: &CameraRays, x: u32, y: u32) -> PrimaryHit {
    let dir = camera.direction(glam::Vec2::new(x as f32 + 0.5, y as f32 + 0.5));
    match tracer.closest(make_ray(camera.origin(), dir, f32::INFINITY)) {
        None => PrimaryHit::MISS,
        Some(Hit::Surface(s)) => PrimaryHit {
            depth: s.t,
            normal: s.ns,
            albedo: albedo(&s.material),
            mesh_id: s.mesh.unwrap_or(u32::MAX),
            slot: s.slot,
            joint_id: s.joint,
        },
        Some(Hit::Light { t, index, front }) => {
            let n = tracer.lights[index].normal_at(camera.origin() + t * dir);
            PrimaryHit {
                depth: t,
                normal: if front { n } else { -n },
                albedo: Vec3::ZERO,
                mesh_id: u32::MAX,
                slot: None,
                joint_id: u32::MAX,
            }
        }
    }
}
