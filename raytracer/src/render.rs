//! Frame rendering: tiles in parallel, pixels and samples in a fixed order.
//!
//! The image is cut into 16x16 tiles rendered with rayon on whatever pool is current (the
//! caller picks the thread count with `ThreadPool::install`). Each pixel's samples are
//! drawn, traced and summed inside one task in sample-index order, and tiles are collected in
//! tile order and then scattered into the film, so no floating-point sum ever depends on
//! scheduling: the film is bit-identical for any thread count.
//!
//! Every camera sample draws its first five sampler dimensions in this fixed order, whatever
//! the camera and whether or not motion blur is on (so turning a feature off, or giving it a
//! degenerate value, leaves every other dimension where it was): 0-1 the position inside
//! the pixel, 2-3 the lens sample (depth of field, see `camera`), 4 the time slice (motion
//! blur). The integrator's dimensions start at 5 (`CAMERA_DIMENSIONS`).
//!
//! # Stages
//!
//! A pixel's samples go through the stages of a wavefront path tracer (pbrt-v4's
//! `WavefrontPathIntegrator`; Laine, Karras & Aila 2013, "Megakernels Considered Harmful")
//! `LANES` (8) samples at a time: *generate* draws their camera dimensions and rays,
//! *intersect* finds their first hits together (one 8-lane packet against the pixel's
//! frustum leaves, `accel::packet`, where the frustum applies; one by one otherwise), and
//! the batch is then traced bounce by bounce (`wavefront`: arrive, sample lights, shadow,
//! continue, intersect). Every sample reads the same dimensions and every ray gets the same
//! hit as when each sample was traced start to finish (`integrator::trace_path`), and the
//! pixel sums its samples in the same order, so the images are bit-identical to that loop.
//!
//! Measured on the Mitsuba reference scene (`tests/peers/mitsuba`, 256x256, 64 spp, one
//! thread, three runs each, byte-identical EXRs): the start-to-finish loop 1465-1540 ms;
//! bounce by bounce 1350-1385 ms once the 160-byte hits stayed in place (moving them cost
//! 6.5 % of a frame in `memmove`); 1314-1325 with the frustum gather's box tests in lanes;
//! 1288-1291 with the lane kernels of `shade_lanes`.
//!
//! # Motion blur
//!
//! [`render_motion`] takes the scene at several instants inside the shutter interval
//! (`slices`, each with its own BVH and camera, so both objects and the camera may move) and
//! gives each camera sample the slice `floor(u * n)` of its time dimension `u`. The sampler
//! is an Owen-scrambled Sobol sequence, stratified in each dimension, so a pixel's samples
//! cover the slices evenly (exactly `spp / n` each when `n` is a power of two dividing
//! `spp`). This is a box shutter sampled at `n` discrete times. The AOVs (depth, normal,
//! albedo, ids, face channels) come from the `frame` slice, the scene at the frame's own
//! time, through the pixel centre.

use std::sync::atomic::{AtomicBool, Ordering};

use glam::{DVec3, Vec2, Vec3};
use obvhs::ray::Ray;
use rayon::prelude::*;

use crate::{
    Camera, Film, RenderError, RenderSettings, RenderStats, Scene, SceneAccel,
    accel::{
        frustum::{Frustum, PixelLeaves},
        packet::LANES,
    },
    camera::CameraRays,
    geometry::make_ray,
    integrator::{PathSample, PrimaryHit, RectStrategy, VertexDimensions, primary_hit},
    sampler::{FrameSampler, PixelSampler},
    simd::Simd,
    tracer::{FirstHit, SceneTracer},
    wavefront::{PathBatch, Tracing},
};

/// Tile edge length in pixels.
const TILE: u32 = 16;

// The generate stage's sampler lanes and the intersect stage's packet lanes are the same samples.
const _: () = assert!(LANES == crate::sampler::lanes::LANES);

/// Sampler dimensions every camera sample draws before the integrator's (see the module
/// documentation).
pub(crate) const CAMERA_DIMENSIONS: u32 = 5;

/// Renders `scene` (whose triangles `accel` was built from) through `camera`.
///
/// Validates the settings, camera, materials, lights, ground and environment first and
/// returns an error naming what is wrong instead of rendering garbage.
pub fn render(
    scene: &Scene,
    accel: &SceneAccel,
    camera: &Camera,
    settings: &RenderSettings,
) -> Result<Film, RenderError> {
    render_with_strategy(scene, accel, camera, settings, RectStrategy::Mis)
}

/// One instant of a motion-blurred frame: the scene, the BVH built from it, the camera.
#[derive(Debug, Clone, Copy)]
pub struct SceneSlice<'a> {
    /// The scene at this instant.
    pub scene: &'a Scene,
    /// The accelerator built (or updated) from `scene`.
    pub accel: &'a SceneAccel,
    /// The camera at this instant (it may move over the shutter interval).
    pub camera: &'a Camera,
}

/// Renders a motion-blurred frame: the beauty (and its alpha) averages `slices`, the scene
/// at instants spread over the shutter interval; the AOVs come from `frame`, the scene at
/// the frame time. With no slices this is [`render`] of `frame`; with one slice equal to
/// `frame` it is bit-identical to it. See the module documentation for the sampling.
pub fn render_motion(
    frame: SceneSlice<'_>,
    slices: &[SceneSlice<'_>],
    settings: &RenderSettings,
) -> Result<Film, RenderError> {
    render_slices(frame, slices, settings, RectStrategy::Mis, None, Simd::detect())
}

/// [`render_motion`] that gives up as soon as `stop` is raised: the flag is read before each
/// tile starts, so a frame stops within one tile's work per thread and returns
/// [`RenderError::Stopped`]. Tiles that did run are thrown away; a frame that was not stopped
/// is bit-identical to [`render_motion`]'s.
pub fn render_motion_until(
    frame: SceneSlice<'_>,
    slices: &[SceneSlice<'_>],
    settings: &RenderSettings,
    stop: &AtomicBool,
) -> Result<Film, RenderError> {
    render_slices(frame, slices, settings, RectStrategy::Mis, Some(stop), Simd::detect())
}

/// The views a pixel is rendered through: the frame's (AOVs) and the beauty slices'.
struct Views<'a> {
    tracer: SceneTracer<'a>,
    cam: CameraRays,
    beauty: Vec<(SceneTracer<'a>, CameraRays)>,
    sampler: FrameSampler,
    /// Some beauty camera has a lens (depth of field).
    lens: bool,
    /// Camera rays may be traced against their pixel's frustum leaves (`accel::frustum`):
    /// one pinhole view, so all of a pixel's camera rays share one frustum, and enough
    /// samples to repay collecting them (about the cost of one traced ray).
    frustum: bool,
    /// Which 8-lane kernels the stages run (`simd`).
    kernel: Simd,
    /// The sample layout of each beauty slice's path vertices.
    dims: Vec<VertexDimensions>,
    /// What the wavefront's paths share.
    how: Tracing,
}

/// One pixel's results.
#[derive(Debug, Clone, Copy)]
struct PixelOut {
    beauty: [f32; 4],
    primary: PrimaryHit,
}

/// One tile's results, pixels row-major within the tile.
struct TileOut {
    x0: u32,
    y0: u32,
    w: u32,
    pixels: Vec<PixelOut>,
    stats: RenderStats,
}

/// [`render`] with a choice of rect-light strategy (tests compare them).
pub(crate) fn render_with_strategy(
    scene: &Scene,
    accel: &SceneAccel,
    camera: &Camera,
    settings: &RenderSettings,
    strategy: RectStrategy,
) -> Result<Film, RenderError> {
    render_slices(SceneSlice { scene, accel, camera }, &[], settings, strategy, None, Simd::detect())
}

/// [`render`] with the stages' 8-lane kernels `kernel` (tests compare them).
#[cfg(test)]
pub(crate) fn render_with_kernel(
    scene: &Scene,
    accel: &SceneAccel,
    camera: &Camera,
    settings: &RenderSettings,
    kernel: Simd,
) -> Result<Film, RenderError> {
    render_slices(SceneSlice { scene, accel, camera }, &[], settings, RectStrategy::Mis, None, kernel)
}

/// [`render_motion`] with a choice of rect-light strategy and packet kernel.
fn render_slices(
    frame: SceneSlice<'_>,
    slices: &[SceneSlice<'_>],
    settings: &RenderSettings,
    strategy: RectStrategy,
    stop: Option<&AtomicBool>,
    kernel: Simd,
) -> Result<Film, RenderError> {
    settings.validate()?;
    let accel = frame.accel;
    let cam = CameraRays::new(frame.camera, settings.width, settings.height)?;
    let tracer = SceneTracer::new(frame.scene, accel)?;
    let beauty = if slices.is_empty() { std::slice::from_ref(&frame) } else { slices };
    let beauty = beauty
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let at = |e: RenderError| RenderError::scene(format!("motion slice {i}: {e}"));
            let cam = CameraRays::new(s.camera, settings.width, settings.height).map_err(at)?;
            Ok((SceneTracer::new(s.scene, s.accel).map_err(at)?, cam))
        })
        .collect::<Result<Vec<_>, RenderError>>()?;
    let sampler = FrameSampler::new(settings.seed, settings.frame, settings.width, settings.height, settings.spp);
    let lens = beauty.iter().any(|(_, c)| c.has_lens());
    let frustum = !lens && beauty.len() == 1 && settings.spp >= 4;
    let dims = beauty.iter().map(|(t, _)| VertexDimensions::of(t)).collect();
    let how = Tracing { max_depth: settings.max_depth, strategy, kernel };
    let views = Views { tracer, cam, beauty, sampler, lens, frustum, kernel, dims, how };

    let tiles_x = settings.width.div_ceil(TILE);
    let tiles_y = settings.height.div_ceil(TILE);
    let tiles: Vec<(u32, u32)> =
        (0..tiles_y).flat_map(|ty| (0..tiles_x).map(move |tx| (tx * TILE, ty * TILE))).collect();

    let start = std::time::Instant::now();
    let stopped = || stop.is_some_and(|s| s.load(Ordering::Relaxed));
    // `None` from a tile short-circuits the collect: the remaining tiles never start.
    let outs: Option<Vec<TileOut>> =
        tiles.par_iter().map(|&(x0, y0)| (!stopped()).then(|| render_tile(&views, settings, x0, y0))).collect();
    let Some(outs) = outs.filter(|_| !stopped()) else { return Err(RenderError::Stopped) };

    let mut film = Film::new(settings.width, settings.height);
    let n = film.pixel_count();
    film.face_channels = accel
        .face_channel_names()
        .iter()
        .map(|name| crate::film::FilmChannel { name: name.clone(), values: vec![0.0; n] })
        .collect();
    for tile in outs {
        for (i, px) in tile.pixels.iter().enumerate() {
            let x = tile.x0 + i as u32 % tile.w;
            let y = tile.y0 + i as u32 / tile.w;
            let idx = film.index(x, y);
            film.beauty[idx] = px.beauty;
            film.depth[idx] = px.primary.depth;
            film.normal[idx] = px.primary.normal.to_array();
            film.albedo[idx] = px.primary.albedo.to_array();
            film.mesh_id[idx] = px.primary.mesh_id;
            film.joint_id[idx] = px.primary.joint_id;
            if let Some(slot) = px.primary.slot {
                for (c, channel) in film.face_channels.iter_mut().enumerate() {
                    channel.values[idx] = accel.face_value(c, slot);
                }
            }
        }
        film.stats.camera_rays += tile.stats.camera_rays;
        film.stats.total_rays += tile.stats.total_rays;
        film.stats.nonfinite_samples += tile.stats.nonfinite_samples;
    }
    tracing::debug!(
        width = settings.width,
        height = settings.height,
        spp = settings.spp,
        rays = film.stats.total_rays,
        nonfinite = film.stats.nonfinite_samples,
        ms = start.elapsed().as_secs_f64() * 1e3,
        "rendered frame"
    );
    if film.stats.nonfinite_samples > 0 {
        tracing::warn!(count = film.stats.nonfinite_samples, "dropped non-finite samples");
    }
    Ok(film)
}

fn render_tile(views: &Views<'_>, settings: &RenderSettings, x0: u32, y0: u32) -> TileOut {
    let x1 = (x0 + TILE).min(settings.width);
    let y1 = (y0 + TILE).min(settings.height);
    let mut stats = RenderStats::default();
    let mut pixels = Vec::with_capacity(((x1 - x0) * (y1 - y0)) as usize);
    let mut leaves = PixelLeaves::default();
    let mut batch = PathBatch::new(&views.beauty[0].0);
    for y in y0..y1 {
        for x in x0..x1 {
            pixels.push(render_pixel(views, settings, x, y, &mut leaves, &mut batch, &mut stats));
        }
    }
    TileOut { x0, y0, w: x1 - x0, pixels, stats }
}

/// A camera sample's ray and the motion slice it sees.
#[derive(Debug, Clone, Copy, Default)]
struct CameraSample {
    origin: Vec3,
    dir: Vec3,
    slice: usize,
}

impl CameraSample {
    fn ray(&self) -> Ray {
        make_ray(self.origin, self.dir, f32::INFINITY)
    }
}

/// Draws the camera dimensions that follow the position in the pixel (`jitter`, dimensions
/// 0 and 1) of the sample `sampler` stands at (see the module documentation) and returns
/// its camera ray.
fn camera_sample(views: &Views<'_>, sampler: &mut PixelSampler<'_>, x: u32, y: u32, jitter: Vec2) -> CameraSample {
    // Box filter: a uniform position inside the pixel.
    let raster = Vec2::new(x as f32 + jitter.x, y as f32 + jitter.y);
    // Dimensions nothing reads are passed over (which leaves every later one where it
    // was), not computed: a pinhole has no lens sample, one slice no time sample.
    let lens = if views.lens {
        sampler.next_2d()
    } else {
        sampler.skip(2);
        Vec2::ZERO
    };
    let n = views.beauty.len();
    let slice = if n > 1 {
        ((sampler.next_1d() * n as f32) as usize).min(n - 1)
    } else {
        sampler.skip(1);
        0
    };
    let (origin, dir) = views.beauty[slice].1.ray(raster, lens);
    CameraSample { origin, dir, slice }
}

fn render_pixel<'v, 'a>(
    views: &'v Views<'a>,
    settings: &RenderSettings,
    x: u32,
    y: u32,
    leaves: &mut PixelLeaves,
    batch: &mut PathBatch<'v, 'a>,
    stats: &mut RenderStats,
) -> PixelOut {
    let mut sampler = views.sampler.pixel(x, y);
    // With one pinhole view, the pixel's camera rays test only the leaves of its frustum.
    let (view_tracer, view_cam) = &views.beauty[0];
    let gathered = views.frustum
        && Frustum::pixel(view_cam.origin(), x, y, |r| view_cam.direction(r))
            .is_some_and(|f| view_tracer.gather_pixel_leaves(&f, leaves));
    // f64 accumulation in sample order: deterministic and free of f32 round-off build-up at
    // high sample counts.
    let mut sum = DVec3::ZERO;
    let mut finite = 0u32;
    let mut hits = 0u32;
    // The stages of the wavefront, over up to `LANES` samples of the pixel at a time.
    let mut rays = [CameraSample::default(); LANES];
    let mut jitters = [Vec2::ZERO; LANES];
    let mut first_hits = [FirstHit::default(); LANES];
    let mut start = 0;
    while start < settings.spp {
        let n = (settings.spp - start).min(LANES as u32) as usize;
        // Generate: the camera rays of samples `start..start + n`, their positions in the
        // pixel (dimensions 0 and 1) drawn for all of them at once.
        sampler.next_2d_of_samples(0, start, &mut jitters[..n], views.kernel);
        for (k, r) in rays[..n].iter_mut().enumerate() {
            sampler.start_sample(start + k as u32);
            sampler.skip(2);
            *r = camera_sample(views, &mut sampler, x, y, jitters[k]);
        }
        // Intersect: all at once against the pixel's frustum leaves, else one by one.
        if gathered {
            let batch: [Ray; LANES] = std::array::from_fn(|k| rays[k].ray());
            view_tracer.first_hits_packet(&batch[..n], leaves, views.kernel, &mut first_hits);
        } else {
            for (hit, r) in first_hits.iter_mut().zip(&rays[..n]) {
                *hit = views.beauty[r.slice].0.first_hit(&r.ray());
            }
        }
        // The rest of every path, bounce by bounce (`wavefront`), the paths of one sample
        // layout together; then summed in sample order.
        (batch.start, batch.samples) = (start, n);
        for (k, (r, &first)) in rays[..n].iter().zip(&first_hits).enumerate() {
            let tracer = &views.beauty[r.slice].0;
            batch.set_lane(k, tracer, r.origin, r.dir, tracer.resolve(&r.ray(), first));
        }
        let mut results = [PathSample::default(); LANES];
        let mut todo: [bool; LANES] = std::array::from_fn(|k| k < n);
        while let Some(lead) = todo.iter().position(|&t| t) {
            let dims = views.dims[rays[lead].slice];
            let members: [bool; LANES] = std::array::from_fn(|k| todo[k] && views.dims[rays[k].slice] == dims);
            batch.trace(members, dims, views.how, &mut sampler, &mut results);
            todo = std::array::from_fn(|k| todo[k] && !members[k]);
        }
        for s in &results[..n] {
            stats.total_rays += s.rays;
            hits += u32::from(s.hit);
            if s.radiance.is_finite() {
                sum += s.radiance.as_dvec3();
                finite += 1;
            } else {
                stats.nonfinite_samples += 1;
            }
        }
        start += n as u32;
    }
    let mean = if finite > 0 { sum / f64::from(finite) } else { DVec3::ZERO };
    let alpha = f64::from(hits) / f64::from(settings.spp);
    let primary = primary_hit(&views.tracer, &views.cam, x, y);
    stats.camera_rays += u64::from(settings.spp) + 1;
    stats.total_rays += 1;
    PixelOut { beauty: [mean.x as f32, mean.y as f32, mean.z as f32, alpha as f32], primary }
}

#[cfg(test)]
mod tests;
