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
//! sample layout ([`VertexDimensions`]): the caller traces a batch once for each layout its
//! paths have, each time with the paths of that layout alone.

use glam::Vec2;

use crate::{
    integrator::{
        PathSample, PathState, RR_START_DEPTH, RectStrategy, ShadowRay, VertexDimensions, arrive, continue_path,
        emitter_sample, environment_sample, light_sample,
    },
    material::{Bsdf, BsdfSample},
    render::CAMERA_DIMENSIONS,
    sampler::{PixelSampler, lanes::LANES},
    shade_lanes::{DiffuseLanes, diffuse_samples, light_samples},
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
    /// The lane kernels' inputs and outputs (`shade_lanes`), kept here so that no stage
    /// fills or moves them in bulk.
    diffuse: DiffuseLanes,
    lane_rays: [Option<ShadowRay>; LANES],
    lane_bsdfs: [Option<BsdfSample>; LANES],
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
            diffuse: DiffuseLanes::default(),
            lane_rays: [None; LANES],
            lane_bsdfs: [None; LANES],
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
        let mut live = Live::default();
        for k in (0..self.samples).filter(|&k| members[k]) {
            live.lanes[live.n] = k;
            live.n += 1;
            out[k].hit = self.hits[k].is_some();
        }
        // Every path sees the same scene (no motion slices apart): the lane kernels apply.
        let one_scene = live.iter().all(|k| std::ptr::eq(self.tracers[k], self.tracers[live.lanes[0]]));
        let mut draws = Draws { sampler, start: self.start, samples: self.samples, kernel: how.kernel };
        let mut bsdfs: [Option<Bsdf>; LANES] = [None; LANES];
        let mut dim = CAMERA_DIMENSIONS;
        let mut first = true;
        loop {
            if !first {
                self.intersect(&live);
            }
            first = false;
            self.arrive(&mut live, &mut bsdfs, how);
            if live.n == 0 {
                break;
            }
            self.diffuse_lanes(&live, &bsdfs);
            self.sample_lights(&live, &bsdfs, dims, how, one_scene, &mut draws, &mut dim);
            self.shadow();
            self.continue_paths(&mut live, &bsdfs, &mut draws, &mut dim);
        }
        for k in (0..self.samples).filter(|&k| members[k]) {
            out[k].radiance = self.paths[k].l;
            out[k].rays = self.paths[k].rays;
        }
    }

    /// Intersect: the closest hit of every live path's ray.
    fn intersect(&mut self, live: &Live) {
        for k in live.iter() {
            self.hits[k] = self.tracers[k].closest(self.paths[k].ray);
        }
    }

    /// Arrive: what each segment adds where it ends; the paths that end there leave `live`.
    fn arrive(&mut self, live: &mut Live, bsdfs: &mut [Option<Bsdf>; LANES], how: Tracing) {
        live.retain(|k| {
            bsdfs[k] = arrive(self.tracers[k], &mut self.paths[k], &self.hits[k], how.max_depth, how.strategy);
            bsdfs[k].is_some()
        });
    }

    /// The live paths' Lambertian vertices, for the kernels in lanes (`shade_lanes`).
    fn diffuse_lanes(&mut self, live: &Live, bsdfs: &[Option<Bsdf>; LANES]) {
        self.diffuse.clear();
        for k in live.iter() {
            if let (s, Bsdf::Diffuse(d)) = vertex(&self.hits[k], &bsdfs[k]) {
                self.diffuse.set(k, s, d, self.paths[k].beta);
            }
        }
    }

    /// Sample lights: one next-event sample per light, then the emissive triangles and the
    /// environment map, for every live path, each one that can contribute queued with its
    /// shadow ray (in that order, per path the order of `integrator::trace_path`). Rect,
    /// point and sun lights are sampled in lanes for the Lambertian vertices when all paths
    /// see one scene.
    #[allow(clippy::too_many_arguments)] // The stage's inputs, each named.
    fn sample_lights(
        &mut self,
        live: &Live,
        bsdfs: &[Option<Bsdf>; LANES],
        dims: VertexDimensions,
        how: Tracing,
        one_scene: bool,
        draws: &mut Draws<'_, '_>,
        dim: &mut u32,
    ) {
        self.shadow.clear();
        for index in 0..dims.lights {
            let u = draws.draw(*dim);
            *dim += 2;
            // A light with a surface is left to BSDF rays by BSDF-only estimation.
            let light = &self.tracers[live.lanes[0]].lights[index];
            let mis = how.strategy == RectStrategy::Mis;
            let in_lanes = one_scene
                && self.diffuse.any()
                && !(light.has_surface() && how.strategy == RectStrategy::BsdfOnly)
                && light_samples(how.kernel, &self.diffuse, light, index, &u, mis, &mut self.lane_rays);
            let lanes = if in_lanes { self.diffuse.active } else { [false; LANES] };
            for k in live.iter() {
                let ray = if lanes[k] {
                    self.lane_rays[k]
                } else {
                    let (s, bsdf) = vertex(&self.hits[k], &bsdfs[k]);
                    light_sample(self.tracers[k], index, s, bsdf, self.paths[k].beta, u[k], how.strategy)
                };
                self.shadow.extend(ray.map(|r| (k, r)));
            }
        }
        let others: [(bool, OtherLight); 2] = [(dims.emitters, emitter_sample), (dims.environment, environment_sample)];
        for (present, sample) in others {
            if !present {
                continue;
            }
            let u = draws.draw(*dim);
            *dim += 2;
            for k in live.iter() {
                let (s, bsdf) = vertex(&self.hits[k], &bsdfs[k]);
                let ray = sample(self.tracers[k], s, bsdf, self.paths[k].beta, u[k], how.strategy);
                self.shadow.extend(ray.map(|r| (k, r)));
            }
        }
    }

    /// Shadow: the queued shadow rays, each unblocked one adding its contribution.
    ///
    /// One by one, not as packets: a shaft around each light's run of up to eight queued
    /// rays (four side planes from the rays' slopes around their mean direction, two caps),
    /// its leaves gathered as for a camera frustum and tested eight rays at a time with an
    /// any-hit form of the packet kernel, gave the same images but cost more than it saved.
    /// The gather is paid per eight rays, where a camera frustum's is paid per pixel (16-1024
    /// rays), and a shadow shaft is long: callgrind, the whole `kinetrace render` of the
    /// Mitsuba reference scene at 96x96 and 16 spp, one thread: 1107 M instructions one by
    /// one, 1313 M with shafts at the first vertex only (the gathers 149 M more, the
    /// occlusion tests 12 M fewer), 1532 M at every vertex.
    fn shadow(&mut self) {
        for &(k, ref s) in &self.shadow {
            self.paths[k].rays += 1;
            if self.tracers[k].unoccluded(s.origin, s.dir, s.dist, s.skip) {
                self.paths[k].l += s.contribution;
            }
        }
    }

    /// Continue: a BSDF sample (in lanes for the Lambertian vertices) and the roulette for
    /// every live path; the paths that end leave `live`. The BSDF sample's two dimensions,
    /// then the roulette's one (reserved at every vertex, drawn only where it is read; all
    /// live paths share one depth). A 1-D dimension is the first coordinate of the 2-D draw
    /// at it.
    fn continue_paths(
        &mut self,
        live: &mut Live,
        bsdfs: &[Option<Bsdf>; LANES],
        draws: &mut Draws<'_, '_>,
        dim: &mut u32,
    ) {
        let u_bsdf = draws.draw(*dim);
        let u_rr =
            if self.paths[live.lanes[0]].depth >= RR_START_DEPTH { draws.draw(*dim + 2) } else { [Vec2::ZERO; LANES] };
        *dim += 3;
        if self.diffuse.any() {
            diffuse_samples(draws.kernel, &self.diffuse, &u_bsdf, &mut self.lane_bsdfs);
        }
        live.retain(|k| {
            let (s, bsdf) = vertex(&self.hits[k], &bsdfs[k]);
            let sample = if self.diffuse.active[k] { self.lane_bsdfs[k] } else { bsdf.sample(u_bsdf[k]) };
            continue_path(&mut self.paths[k], s, sample, u_rr[k].x)
        });
    }
}

/// The lanes of a batch whose paths are still going, in lane order.
#[derive(Debug, Default)]
struct Live {
    lanes: [usize; LANES],
    n: usize,
}

impl Live {
    fn iter(&self) -> impl Iterator<Item = usize> + '_ {
        self.lanes[..self.n].iter().copied()
    }

    /// Keeps, in order, the lanes for which `keep` is true (called once for each, in order):
    /// the compaction between stages.
    fn retain(&mut self, mut keep: impl FnMut(usize) -> bool) {
        let mut kept = 0;
        for i in 0..self.n {
            let k = self.lanes[i];
            if keep(k) {
                self.lanes[kept] = k;
                kept += 1;
            }
        }
        self.n = kept;
    }
}

/// The sampler's values for a batch: one dimension (pair) of all its samples at a time.
struct Draws<'s, 'f> {
    sampler: &'s mut PixelSampler<'f>,
    start: u32,
    samples: usize,
    kernel: Simd,
}

impl Draws<'_, '_> {
    /// Dimensions `dim` and `dim + 1` of every lane's sample.
    fn draw(&mut self, dim: u32) -> [Vec2; LANES] {
        let mut u = [Vec2::ZERO; LANES];
        self.sampler.next_2d_of_samples(dim, self.start, &mut u[..self.samples], self.kernel);
        u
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
