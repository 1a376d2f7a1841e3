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
//!
//! The estimator is written here once, as the maths of one path vertex: what a segment adds
//! where it arrives ([`arrive`]), the next-event samples ([`light_sample`],
//! [`emitter_sample`], [`environment_sample`]) and the continuation ([`continue_path`]).
//! `wavefront` runs them over batches of paths bounce by bounce, which is how frames are
//! rendered; [`trace_path`] runs them for one path start to finish, the reference the
//! wavefront is tested against bit for bit.
//!
//! # Sample layout
//!
//! Each path vertex draws its dimensions in one fixed order whatever it hit
//! ([`VertexDimensions`]): two per light, two for the emissive triangles (when the scene has
//! any), two for an environment map (when it has one), two for the BSDF sample and one for
//! the roulette (reserved at every vertex, read from [`RR_START_DEPTH`] on). So the
//! dimension a vertex reads depends on its depth and the scene only, and all paths of a
//! batch read the same dimension at the same bounce.

use glam::{Vec2, Vec3};
use obvhs::ray::Ray;

use crate::{
    camera::CameraRays,
    geometry::make_ray,
    light::LightSample,
    material::{Bsdf, BsdfSample, albedo},
    tracer::{Hit, SceneTracer, Surface, spawn_origin},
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
pub(crate) const RR_START_DEPTH: u32 = 3;

/// The result of one camera sample.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct PathSample {
    pub(crate) radiance: Vec3,
    /// The camera ray hit geometry (a mesh, the ground or a rect light).
    pub(crate) hit: bool,
    /// Rays traced (camera, continuation and shadow rays).
    pub(crate) rays: u64,
}

/// The sampler dimensions one path vertex draws (see the module documentation): the same
/// for every vertex of every path through one scene.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct VertexDimensions {
    /// Lights, two dimensions each.
    pub(crate) lights: usize,
    /// The scene has emissive triangles: two dimensions.
    pub(crate) emitters: bool,
    /// The scene has an environment map: two dimensions.
    pub(crate) environment: bool,
}

impl VertexDimensions {
    pub(crate) fn of(tracer: &SceneTracer<'_>) -> Self {
        Self {
            lights: tracer.lights.len(),
            emitters: !tracer.emitters.is_empty(),
            environment: tracer.environment.sampled().is_some(),
        }
    }
}

/// A path's state between two segments.
#[derive(Debug, Clone, Copy)]
pub(crate) struct PathState {
    /// The next segment's ray.
    pub(crate) ray: Ray,
    /// Throughput: the product of the BSDF weights so far (and roulette divisions).
    pub(crate) beta: Vec3,
    /// Radiance gathered so far.
    pub(crate) l: Vec3,
    /// Solid-angle density of the BSDF sample that produced `ray`; `None` for the camera ray.
    pub(crate) prev_bsdf_pdf: Option<f32>,
    /// Segments traced so far.
    pub(crate) depth: u32,
    /// Rays traced so far.
    pub(crate) rays: u64,
}

impl PathState {
    /// A path about to trace its camera ray from `origin` along `dir`.
    pub(crate) fn camera(origin: Vec3, dir: Vec3) -> Self {
        Self {
            ray: make_ray(origin, dir, f32::INFINITY),
            beta: Vec3::ONE,
            l: Vec3::ZERO,
            prev_bsdf_pdf: None,
            depth: 0,
            rays: 0,
        }
    }
}

/// A next-event sample waiting for its shadow ray: the contribution it adds when nothing
/// blocks the segment from `origin` along `dir` up to `dist` (the light `skip` aside).
#[derive(Debug, Clone, Copy)]
pub(crate) struct ShadowRay {
    pub(crate) origin: Vec3,
    pub(crate) dir: Vec3,
    pub(crate) dist: f32,
    pub(crate) skip: Option<usize>,
    pub(crate) contribution: Vec3,
}

/// The segment `path.ray` arrived at `hit`: adds what it sees (environment, a light's
/// front, an emissive triangle, each MIS-weighted against the strategy that also samples it)
/// and returns the BSDF of the surface hit, from which the path goes on; `None` when the
/// path ends here (it escaped, hit a light, or reached `max_depth`). Counts the segment.
/// (The surface stays in `hit`, not copied: a hit is 160 bytes, and moving hits and
/// surfaces between the stages cost 6 % of a frame in `memmove`.)
pub(crate) fn arrive(
    tracer: &SceneTracer<'_>,
    path: &mut PathState,
    hit: &Option<Hit>,
    max_depth: u32,
    strategy: RectStrategy,
) -> Option<Bsdf> {
    path.rays += 1;
    path.depth += 1;
    let emission_counts = path.depth <= max_depth;
    let (beta, prev_bsdf_pdf) = (path.beta, path.prev_bsdf_pdf);
    let wo_dir = Vec3::from(path.ray.direction);
    let surface = match hit {
        None => {
            // Escaped: a constant environment is reached by BSDF sampling only (weight 1); a
            // map is NEE-sampled too, so weigh against its density in this direction.
            if emission_counts {
                // The map's radiance and density come from one texel lookup: computing the
                // direction's `atan2` and `acos` twice cost 3.5 % of an environment-map frame.
                let (w, radiance) = match (tracer.environment.sampled(), prev_bsdf_pdf, strategy) {
                    (Some(map), Some(pb), RectStrategy::Mis) => {
                        let (radiance, pdf) = map.radiance_and_pdf(wo_dir);
                        (power_heuristic(pb, pdf), radiance)
                    }
                    (None, ..) | (_, None, _) | (_, Some(_), RectStrategy::BsdfOnly) => {
                        (1.0, tracer.environment.radiance(wo_dir))
                    }
                    (Some(_), Some(_), RectStrategy::NeeOnly) => (0.0, tracer.environment.radiance(wo_dir)),
                };
                path.l += beta * w * radiance;
            }
            return None;
        }
        &Some(Hit::Light { t, index, front }) => {
            if front && emission_counts {
                let light = &tracer.lights[index];
                let w = match (prev_bsdf_pdf, strategy) {
                    (None, _) => 1.0,
                    (Some(_), RectStrategy::BsdfOnly) => 1.0,
                    (Some(_), RectStrategy::NeeOnly) => 0.0,
                    (Some(pb), RectStrategy::Mis) => {
                        power_heuristic(pb, light.pdf(Vec3::from(path.ray.origin), wo_dir, t))
                    }
                };
                path.l += beta * w * light.radiance();
            }
            return None; // Lights do not reflect.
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
        path.l += beta * w * surface.emission;
    }
    if path.depth >= max_depth {
        return None; // Any further segment would exceed max_depth.
    }
    Some(Bsdf::new(&surface.material, -wo_dir, surface.ns, surface.ng))
}

/// The next-event sample of light `index` at `surface` with sample `u`, for a path of
/// throughput `beta`.
pub(crate) fn light_sample(
    tracer: &SceneTracer<'_>,
    index: usize,
    surface: &Surface,
    bsdf: &Bsdf,
    beta: Vec3,
    u: Vec2,
    strategy: RectStrategy,
) -> Option<ShadowRay> {
    let light = &tracer.lights[index];
    let has_surface = light.has_surface();
    if has_surface && strategy == RectStrategy::BsdfOnly {
        return None;
    }
    let ls = light.sample(surface.p, u)?;
    let skip = has_surface.then_some(index);
    shadow_ray(surface, bsdf, beta, &ls, skip, strategy)
}

/// The next-event sample of the emissive triangles (one, picked by power, see `emitters`).
pub(crate) fn emitter_sample(
    tracer: &SceneTracer<'_>,
    surface: &Surface,
    bsdf: &Bsdf,
    beta: Vec3,
    u: Vec2,
    strategy: RectStrategy,
) -> Option<ShadowRay> {
    if strategy == RectStrategy::BsdfOnly {
        return None;
    }
    let es = tracer.emitters.sample(surface.p, u)?;
    let ls = LightSample { wi: es.wi, dist: es.dist, li_over_pdf: es.li_over_pdf, mis_pdf: Some(es.pdf) };
    shadow_ray(surface, bsdf, beta, &ls, None, strategy)
}

/// The next-event sample of the environment map (importance-sampled by luminance).
pub(crate) fn environment_sample(
    tracer: &SceneTracer<'_>,
    surface: &Surface,
    bsdf: &Bsdf,
    beta: Vec3,
    u: Vec2,
    strategy: RectStrategy,
) -> Option<ShadowRay> {
    let map = tracer.environment.sampled()?;
    if strategy == RectStrategy::BsdfOnly {
        return None;
    }
    let ls = map.sample(u)?;
    shadow_ray(surface, bsdf, beta, &ls, None, strategy)
}

/// The shadow ray of light sample `ls` at `surface`, for a path of throughput `beta`: the
/// contribution `beta f cos L / pdf`, weighted by the power heuristic against the BSDF's
/// density where the light has a density of its own; `None` where it adds nothing.
fn shadow_ray(
    surface: &Surface,
    bsdf: &Bsdf,
    beta: Vec3,
    ls: &LightSample,
    skip: Option<usize>,
    strategy: RectStrategy,
) -> Option<ShadowRay> {
    let (f_cos, pb) = bsdf.eval(ls.wi)?;
    let contrib = beta * f_cos * ls.li_over_pdf;
    if contrib == Vec3::ZERO {
        return None;
    }
    let w = match (ls.mis_pdf, strategy) {
        (Some(pl), RectStrategy::Mis) => power_heuristic(pl, pb),
        _ => 1.0,
    };
    let origin = spawn_origin(surface, ls.wi);
    Some(ShadowRay { origin, dir: ls.wi, dist: ls.dist, skip, contribution: w * contrib })
}

/// Continues the path along the BSDF sample `sample` (`Bsdf::sample` at its vertex), with
/// Russian roulette from [`RR_START_DEPTH`] on (`u_rr` is read only there); false when the
/// path ends.
pub(crate) fn continue_path(path: &mut PathState, surface: &Surface, sample: Option<BsdfSample>, u_rr: f32) -> bool {
    let Some(bs) = sample else { return false };
    path.beta *= bs.weight;
    if path.depth >= RR_START_DEPTH {
        let q = path.beta.max_element().min(1.0);
        if u_rr >= q || q.is_nan() {
            return false;
        }
        path.beta /= q;
    }
    if path.beta == Vec3::ZERO {
        return false;
    }
    path.prev_bsdf_pdf = Some(bs.pdf);
    path.ray = make_ray(spawn_origin(surface, bs.wi), bs.wi, f32::INFINITY);
    true
}

/// Traces one path from the camera ray from `origin` along `dir`, whose closest hit the
/// caller has found already (`first_hit`), start to finish, reading the sampler one
/// dimension after the other (`sampler` stands at this sample's first integrator
/// dimension): the reference the wavefront is compared with.
#[cfg(test)]
pub(crate) fn trace_path(
    tracer: &SceneTracer<'_>,
    origin: Vec3,
    dir: Vec3,
    first_hit: Option<Hit>,
    max_depth: u32,
    strategy: RectStrategy,
    sampler: &mut crate::sampler::PixelSampler<'_>,
) -> PathSample {
    let mut path = PathState::camera(origin, dir);
    let mut hit = first_hit;
    let mut camera_hit = None;
    loop {
        camera_hit.get_or_insert(hit.is_some());
        let Some(bsdf) = arrive(tracer, &mut path, &hit, max_depth, strategy) else { break };
        let Some(Hit::Surface(surface)) = hit else { unreachable!("a path goes on from a surface") };
        let mut nee = Vec::new();
        for index in 0..tracer.lights.len() {
            nee.push(light_sample(tracer, index, &surface, &bsdf, path.beta, sampler.next_2d(), strategy));
        }
        if !tracer.emitters.is_empty() {
            nee.push(emitter_sample(tracer, &surface, &bsdf, path.beta, sampler.next_2d(), strategy));
        }
        if tracer.environment.sampled().is_some() {
            nee.push(environment_sample(tracer, &surface, &bsdf, path.beta, sampler.next_2d(), strategy));
        }
        for s in nee.into_iter().flatten() {
            path.rays += 1;
            if tracer.unoccluded(s.origin, s.dir, s.dist, s.skip) {
                path.l += s.contribution;
            }
        }
        let u_bsdf = sampler.next_2d();
        let u_rr = sampler.next_1d();
        if !continue_path(&mut path, &surface, bsdf.sample(u_bsdf), u_rr) {
            break;
        }
        hit = tracer.closest(path.ray);
    }
    PathSample { radiance: path.l, hit: camera_hit.unwrap_or(false), rays: path.rays }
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
