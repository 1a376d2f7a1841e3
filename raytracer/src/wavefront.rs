//! The path tracer over batches: up to [`LANES`] paths (a pixel's next samples) traced
//! together, bounce by bounce (Laine, Karras & Aila 2013, "Megakernels Considered Harmful";
//! pbrt-v4's `WavefrontPathIntegrator`, whose stage kernels each run over a queue).
//!
//! Every bounce runs the same stages over the batch's live paths:
//!
//! 1. *intersect*: the closest hit of every live path's ray (the camera rays' hits come
//!    from the caller, which finds them as one packet, see `render`);
//! 2. *arrive*: what each segment sees where it ends (`integrator::arrive`); paths that
//!    escaped, hit a light or reached `max_depth` leave the batch here (compaction);
//! 3. *sample lights*: one next-event sample per light (then the emissive triangles and the
//!    environment map) for every live path, the sampler's values for all lanes drawn at
//!    once (`sampler::lanes`), each sample that can contribute queued with its shadow ray;
//! 4. *shadow*: the queue's shadow rays traced, each unblocked one adding its contribution;
//! 5. *continue*: a BSDF sample and the roulette for every live path; the paths that end
//!    leave the batch (compaction).
//!
//! All paths of a batch are at the same depth, so they read the same sampler dimension at
//! the same stage (the layout of `integrator`), which is what lets the sampler draw a
//! dimension for eight samples in one kernel. Each path does the arithmetic of tracing it
//! on its own, in the same order (its contributions are added in the order its samples were
//! queued, which is the order of `integrator::trace_path`), so the images are bit for bit
//! those of the start-to-finish loop; `render::tests::stages` checks it.
//!
//! Motion slices may differ in their lights, emitters or environment map, and so in their
//! sample layout: the caller gives each batch only paths of one layout
//! ([`VertexDimensions`]).

use glam::Vec2;

use crate::{
    integrator::{
        PathSample, PathState, RR_START_DEPTH, RectStrategy, ShadowRay, VertexDimensions, arrive, continue_path,
        emitter_sample, environment_sample, light_sample,
    },
    light::PreparedLight,
    material::Bsdf,
    render::CAMERA_DIMENSIONS,
    sampler::{PixelSampler, lanes::LANES},
    shade_lanes::{DiffuseLanes, RectLight, diffuse_samples, rect_light_samples},
    simd::Simd,
    tracer::{Hit, SceneTracer, Surface},
};

/// Up to [`LANES`] paths of one pixel, lane `k` holding sample `start + k`. One batch
/// serves a whole tile, refilled for each pixel's next samples ([`PathBatch::set_lane`]), so
/// that nothing is allocated or moved in bulk per pixel.
pub(crate) struct PathBatch<'t, 'a> {
    /// The scene each lane's path sees (its motion slice).
    pub(crate) tracers: [&'t SceneTracer<'a>; LANES],
    /// Each lane's path, about to arrive at `hits`.
    pub(crate) paths: [PathState; LANES],
    /// Each lane's camera ray's hit (the intersect stage of the first bounce).
    pub(crate) hits: [Option<Hit>; LANES],
    /// The sample index of lane 0.
    pub(crate) start: u32,
    /// Lanes that hold samples (`start .. start + samples`).
    pub(crate) samples: usize,
    /// The shadow stage's queue: (lane, shadow ray), in the order they were sampled.
    shadow: Vec<(usize, ShadowRay)>,
}

/// How a batch is traced: the settings every path shares.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Tracing {
    pub(crate) max_depth: u32,
    pub(crate) strategy: RectStrategy,
    /// Which 8-lane kernels the sampler runs.
    pub(crate) kernel: Simd,
}

impl<'t, 'a> PathBatch<'t, 'a> {
    /// An empty batch whose lanes all see `tracer` until they are set.
    pub(crate) fn new(tracer: &'t SceneTracer<'a>) -> Self {
        let path = PathState::camera(glam::Vec3::ZERO, glam::Vec3::Z);
        Self {
            tracers: [tracer; LANES],
            paths: [path; LANES],
            hits: [None; LANES],
            start: 0,
            samples: 0,
            shadow: Vec::new(),
        }
    }

    /// Puts the path of a camera ray from `origin` along `dir` into lane `k`: it sees
    /// `tracer`, and its ray's closest hit is `hit`.
    pub(crate) fn set_lane(
        &mut self,
        k: usize,
        tracer: &'t SceneTracer<'a>,
        origin: glam::Vec3,
        dir: glam::Vec3,
        hit: Option<Hit>,
    ) {
        self.tracers[k] = tracer;
        self.paths[k] = PathState::camera(origin, dir);
        self.hits[k] = hit;
    }

    /// Traces the paths of the lanes in `members` (all of sample layout `dims`) to their
    /// ends and stores each one's result in `out`; other lanes are left alone.
    pub(crate) fn trace(
        &mut self,
        members: [bool; LANES],
        dims: VertexDimensions,
        how: Tracing,
        sampler: &mut PixelSampler<'_>,
        out: &mut [PathSample; LANES],
    ) {
        let (start, samples) = (self.start, self.samples);
        let mut live = [0usize; LANES];
        let mut n_live = 0;
        for k in (0..samples).filter(|&k| members[k]) {
            live[n_live] = k;
            n_live += 1;
            out[k].hit = self.hits[k].is_some();
        }
        // The BSDF at each live path's vertex, whose surface is its hit.
        let mut bsdfs: [Option<Bsdf>; LANES] = [None; LANES];
        // Every path sees the same scene (no motion slices apart).
        let one_scene = live[..n_live].iter().all(|&k| std::ptr::eq(self.tracers[k], self.tracers[live[0]]));
        // Dimension `dim` (and `dim + 1`) of every lane's sample.
        let mut draw = |dim: u32, u: &mut [Vec2; LANES]| {
            sampler.next_2d_of_samples(dim, start, &mut u[..samples], how.kernel);
        };
        let mut u = [Vec2::ZERO; LANES];
        let mut dim = CAMERA_DIMENSIONS;
        let mut first = true;
        while n_live > 0 {
            // Intersect.
            if !first {
                for &k in &live[..n_live] {
                    self.hits[k] = self.tracers[k].closest(self.paths[k].ray);
                }
            }
            first = false;
            // Arrive, keeping the paths that go on.
            n_live = compact(&mut live, n_live, |k| {
                bsdfs[k] = arrive(self.tracers[k], &mut self.paths[k], &self.hits[k], how.max_depth, how.strategy);
                bsdfs[k].is_some()
            });
            if n_live == 0 {
                break;
            }
            // The Lambertian vertices, for the kernels in lanes (`shade_lanes`).
            let mut diffuse = DiffuseLanes::default();
            for &k in &live[..n_live] {
                if let (s, Bsdf::Diffuse(d)) = vertex(&self.hits[k], &bsdfs[k]) {
                    diffuse.set(k, s, d, self.paths[k].beta);
                }
            }
            // Sample lights, queueing the shadow rays: a rect light in lanes for the
            // Lambertian vertices when all paths see one scene (one light), else path by path.
            self.shadow.clear();
            for index in 0..dims.lights {
                draw(dim, &mut u);
                dim += 2;
                let mut in_lanes = [None; LANES];
                let rect = match self.tracers[live[0]].lights[index] {
                    PreparedLight::Rect { corner, u, v, n, area, radiance, .. } => {
                        Some(RectLight { corner, u, v, n, area, radiance })
                    }
                    _ => None,
                };
                let lanes = match rect {
                    Some(light) if one_scene && how.strategy != RectStrategy::BsdfOnly => {
                        in_lanes = rect_light_samples(
                            how.kernel,
                            &diffuse,
                            &light,
                            index,
                            &u,
                            how.strategy == RectStrategy::Mis,
                        );
                        diffuse.active
                    }
                    _ => [false; LANES],
                };
                for &k in &live[..n_live] {
                    let ray = if lanes[k] {
                        in_lanes[k]
                    } else {
                        let (s, bsdf) = vertex(&self.hits[k], &bsdfs[k]);
                        light_sample(self.tracers[k], index, s, bsdf, self.paths[k].beta, u[k], how.strategy)
                    };
                    if let Some(ray) = ray {
                        self.shadow.push((k, ray));
                    }
                }
            }
            let others: [(bool, OtherLight); 2] =
                [(dims.emitters, emitter_sample), (dims.environment, environment_sample)];
            for (present, sample) in others {
                if !present {
                    continue;
                }
                draw(dim, &mut u);
                dim += 2;
                for &k in &live[..n_live] {
                    let (s, bsdf) = vertex(&self.hits[k], &bsdfs[k]);
                    if let Some(ray) = sample(self.tracers[k], s, bsdf, self.paths[k].beta, u[k], how.strategy) {
                        self.shadow.push((k, ray));
                    }
                }
            }
            // Shadow.
            for &(k, ref s) in &self.shadow {
                self.paths[k].rays += 1;
                if self.tracers[k].unoccluded(s.origin, s.dir, s.dist, s.skip) {
                    self.paths[k].l += s.contribution;
                }
            }
            // Continue: the BSDF sample's two dimensions, then the roulette's one (reserved at
            // every vertex, drawn only where it is read; all live paths share one depth). A
            // 1-D dimension is the first coordinate of the 2-D draw at it.
            let (mut u_bsdf, mut u_rr) = ([Vec2::ZERO; LANES], [Vec2::ZERO; LANES]);
            draw(dim, &mut u_bsdf);
            if self.paths[live[0]].depth >= RR_START_DEPTH {
                draw(dim + 2, &mut u_rr);
            }
            dim += 3;
            let in_lanes = diffuse_samples(how.kernel, &diffuse, &u_bsdf);
            n_live = compact(&mut live, n_live, |k| {
                let (s, bsdf) = vertex(&self.hits[k], &bsdfs[k]);
                let sample = if diffuse.active[k] { in_lanes[k] } else { bsdf.sample(u_bsdf[k]) };
                continue_path(&mut self.paths[k], s, sample, u_rr[k].x)
            });
        }
        for k in (0..samples).filter(|&k| members[k]) {
            out[k].radiance = self.paths[k].l;
            out[k].rays = self.paths[k].rays;
        }
    }
}

/// The surface and BSDF of a live path's vertex, from its hit and the BSDF `arrive` made.
#[inline]
fn vertex<'b>(hit: &'b Option<Hit>, bsdf: &'b Option<Bsdf>) -> (&'b Surface, &'b Bsdf) {
    match (hit, bsdf) {
        (Some(Hit::Surface(s)), Some(b)) => (s, b),
        _ => unreachable!("a live path stands on a surface"),
    }
}

/// A next-event sampler of the emissive triangles or the environment map.
type OtherLight = fn(&SceneTracer<'_>, &Surface, &Bsdf, glam::Vec3, Vec2, RectStrategy) -> Option<ShadowRay>;

/// Keeps, in order, the first `n` lanes of `lanes` for which `keep` is true (it is called
/// once for each, in order) and returns how many they are.
fn compact(lanes: &mut [usize; LANES], n: usize, mut keep: impl FnMut(usize) -> bool) -> usize {
    let mut kept = 0;
    for i in 0..n {
        let k = lanes[i];
        if keep(k) {
            lanes[kept] = k;
            kept += 1;
        }
    }
    kept
}
