//! kinetrace's CPU path tracer.
//!
//! The crate knows nothing of rigs, clips or jobs: it takes a [`Scene`] of world-space
//! triangles, lights and a camera, builds a BVH over it with `obvhs`, path-traces it into a
//! [`Film`] (beauty plus AOVs), and writes that film as OpenEXR and as a PNG preview.
//!
//! Data flow: `Scene` -> [`SceneAccel::build`] -> [`render()`] -> `Film` -> [`write_exr`] /
//! [`write_png_preview`].
//!
//! Conventions: y-up, right-handed, pixel (0, 0) top-left. Rendering is deterministic: a
//! film is a pure function of the scene, camera and [`RenderSettings`] (seed and frame
//! included), independent of the rayon thread count.
//!
//! Module map (one concept per file, pbrt-v4 style): `scene` (input types), `accel` (BVH),
//! `camera`, `sampler`, `warp` (sample warping, MIS heuristic), `geometry` (frames, ray
//! offsets), `material` (BSDF), `light` (light sampling), `tracer` (scene ray queries),
//! `integrator` (path tracing), `render` (tiles, film assembly), `film`, `output` (EXR, PNG).

pub mod accel;
mod batch;
mod camera;
pub mod error;
pub mod film;
mod geometry;
mod ggx;
mod integrator;
mod light;
mod material;
pub mod output;
pub mod render;
mod sampler;
pub mod scene;
pub mod settings;
mod tracer;
mod warp;
mod wide_bvh;
mod wide_traverse;

/// Simple meshes and scenes (icosphere, floor quad) for tests, benchmarks and examples.
pub mod shapes;

pub use accel::SceneAccel;
pub use error::RenderError;
pub use film::{Film, FilmChannel, RenderStats};
pub use glam;
pub use output::{
    exr::{Compression, ExrOptions, PixelType, write_exr},
    png::{PreviewOptions, write_png_preview},
};
pub use render::render;
pub use scene::*;
pub use settings::RenderSettings;
