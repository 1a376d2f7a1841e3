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
//! Module map (one concept per file, pbrt-v4 style): `scene` (input types), `accel` (the
//! ray-triangle acceleration structure, a folder: `accel::bvh_update` (static and dynamic BVH
//! layers, refit or rebuild per frame via [`SceneAccel::update`]), `accel::wide_bvh` (the
//! 8-wide tree), `accel::wide_traverse` (its SIMD traversal), `accel::batch` (ray streams)),
//! `camera`, `sampler`, `warp` (sample warping, MIS heuristic), `geometry` (frames, ray
//! offsets), `material` (BSDF, texture resolution, normal maps), `texture` (RGBA8 textures,
//! glTF samplers, sRGB), `light` (light sampling), `sphere` (sphere lights),
//! `envmap` (equirectangular environment maps), `distribution` (piecewise-constant sampling),
//! `emitters` (emissive triangles as lights),
//! `tracer` (scene ray queries),
//! `integrator` (the estimator, per path vertex), `wavefront` (paths traced bounce by bounce
//! in batches), `shade_lanes` (the commonest vertex in 8 lanes), `render` (tiles, film assembly), `film`, `output` (EXR, PNG),
//! `fixtures` (meshes and scenes for tests, benchmarks and examples).
//!
//! Unit tests: the tests of module `foo` are its child module `foo::tests`, in `foo/tests.rs`
//! beside `foo.rs` (the rust-analyzer layout); render tests of one feature each (camera,
//! lights, materials) are children of `render::tests`. End-to-end tests live in the
//! workspace's `tests/`.

pub mod accel;
mod camera;
mod distribution;
mod emitters;
pub mod envmap;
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
mod shade_lanes;
mod simd;
mod sphere;
pub mod srgb;
pub mod texture;
mod tracer;
mod warp;
mod wavefront;

/// Test and benchmark fixtures: simple meshes and scenes (icosphere, floor quad) for tests,
/// benchmarks and examples.
pub mod fixtures;

pub use accel::SceneAccel;
pub use accel::bvh_update::{BvhUpdate, DynamicUpdate, StaticUpdate, UpdateHint, UpdateMode};
pub use envmap::EnvironmentMap;
pub use error::RenderError;
pub use film::{Film, FilmChannel, RenderStats};
pub use glam;
pub use output::{
    atomic::{copy_atomically as copy_file_atomically, write_atomically as write_file_atomically},
    exr::{Compression, ExrOptions, PixelType, write_exr},
    png::{PreviewOptions, write_png_preview},
};
/// What a render's bits depend on besides the scene and settings: the CPU architecture, the
/// OS (its maths library) and the traversal kernel chosen at run time, e.g.
/// `x86_64-linux avx2+fma`. Two machines with the same platform (and kinetrace version) give
/// bit-identical frames; golden checks compare exactly only then.
pub fn render_platform() -> String {
    format!("{}-{} {}", std::env::consts::ARCH, std::env::consts::OS, accel::wide_traverse::kernel_name())
}

pub use render::{SceneSlice, render, render_motion, render_motion_until};
pub use scene::*;
pub use settings::RenderSettings;
pub use texture::{ColorSpace, Texture, TextureFilter, WrapMode};
