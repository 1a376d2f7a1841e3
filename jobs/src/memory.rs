//! What a job will need in memory, known before any frame runs, and the one check of it
//! against a limit (`kinetrace render`/`validate --max-job-memory`, the service at
//! submission and before each render).
//!
//! The estimate adds what one frame holds at its peak, from the loaded job:
//!
//! * **film**: the renderer collects every tile's pixel results (beauty, depth, normal,
//!   albedo, ids and the hit slot: [`PIXEL_RESULT_BYTES`]) before it scatters them into the
//!   film (beauty, depth, normal, albedo, two ids and one `f32` per face channel), so both
//!   are alive at once. That is 60 + 60 = 120 bytes a pixel with the two check channels
//!   (the audit of issue 22 measured ~121 at 16384x16384);
//! * **outputs**: the 8-bit preview and check overlay written from the film;
//! * **geometry**: per triangle the scene's copy (positions, normals, UVs, joint ids, face
//!   channels) and its BVH, the binary tree and the 8-wide tree collapsed from it
//!   ([`TRIANGLE_BYTES`]); per vertex the skinned positions and normals; both once per
//!   motion-blur slice, each slice having its own scene and accelerator;
//! * **checks**: the deformation checks' own BVH and per-face masks, per triangle;
//! * **textures** as decoded (RGBA8) and the environment map (RGB `f32` texels, their
//!   weights and the sampling distribution: [`ENVIRONMENT_TEXEL_BYTES`]);
//! * the rig as loaded, and a fixed [`BASE_BYTES`] for the program, its thread stacks and
//!   allocator slack.
//!
//! The constants were measured, not derived from first principles only: peak RSS of
//! `kinetrace render` over several image sizes and rigs (see the report of the change that
//! added this file); the unit tests check the parts, not timings.

use crate::error::{JobError, Problem};
use crate::load::LoadedJob;

/// Bytes of one pixel's result as a tile collects it (`raytracer::render::PixelOut`:
/// beauty `[f32; 4]`, depth, normal, albedo, mesh id, hit slot, joint id).
pub(crate) const PIXEL_RESULT_BYTES: u64 = 60;

/// Bytes of one pixel of the film before its face channels: beauty RGBA, depth, normal,
/// albedo (`f32`s) and the mesh and joint ids (`u32`).
pub(crate) const FILM_PIXEL_BYTES: u64 = 16 + 4 + 12 + 12 + 4 + 4;

/// Face channels every rendered frame carries (`check.intersection`, `check.volume`).
pub(crate) const FACE_CHANNELS: u64 = 2;

/// Bytes a pixel of the written outputs takes while they are encoded: the RGBA8 preview and
/// the RGBA8 check overlay.
pub(crate) const OUTPUT_PIXEL_BYTES: u64 = 8;

/// Bytes per triangle of one scene: the world-space triangle (3 x 3 `f32`), its normals and
/// UVs, joint ids and channels, the binary BVH (about two nodes per triangle) and the 8-wide
/// tree.
pub(crate) const TRIANGLE_BYTES: u64 = 320;

/// Bytes per skinned vertex of one evaluation: position and normal, `f32`, twice (the
/// skinned vertices and the scene's copy).
pub(crate) const VERTEX_BYTES: u64 = 48;

/// Bytes per triangle of the deformation checks: their own BVH over the skinned mesh and
/// the per-face masks.
pub(crate) const CHECK_TRIANGLE_BYTES: u64 = 96;

/// Bytes per environment-map texel: RGB `f32`, its sampling weight, and the 2-D
/// distribution's function, CDF and guide table (`raytracer::distribution`).
pub(crate) const ENVIRONMENT_TEXEL_BYTES: u64 = 12 + 4 + 12;

/// The program, its thread stacks and the allocator's slack, whatever the job.
pub(crate) const BASE_BYTES: u64 = 64 << 20;

/// A job's memory estimate, by part, in bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct MemoryEstimate {
    /// Tile results and the film of one frame.
    pub film: u64,
    /// The 8-bit outputs of one frame.
    pub outputs: u64,
    /// Scenes and their BVHs, and the skinned vertices, over every motion-blur slice.
    pub geometry: u64,
    /// The deformation checks' structures.
    pub checks: u64,
    /// Decoded textures and the environment map.
    pub textures: u64,
    /// The rig as loaded (its meshes and keyed tracks are counted with `geometry`).
    pub rig: u64,
    /// The program itself.
    pub base: u64,
}

impl MemoryEstimate {
    /// The sum of the parts.
    pub fn total(&self) -> u64 {
        self.film + self.outputs + self.geometry + self.checks + self.textures + self.rig + self.base
    }
}

/// How many scenes a frame holds: one, or one per motion-blur slice plus the frame's own
/// (the AOVs are traced at the frame's instant).
fn scenes_per_frame(job: &LoadedJob) -> u64 {
    match &job.spec.render.motion_blur {
        Some(m) if m.steps > 1 && m.shutter > 0.0 => u64::from(m.steps) + 1,
        _ => 1,
    }
}

/// The estimate of `job` (see the module docs).
pub(crate) fn estimate(job: &LoadedJob) -> MemoryEstimate {
    let r = &job.spec.render;
    let pixels = u64::from(r.width) * u64::from(r.height);
    let film = pixels * (PIXEL_RESULT_BYTES + FILM_PIXEL_BYTES + 4 * FACE_CHANNELS);
    let outputs = pixels * OUTPUT_PIXEL_BYTES;
    let (mut vertices, mut triangles) = (0u64, 0u64);
    for m in &job.rig.meshes {
        vertices += m.positions.len() as u64;
        triangles += m.indices.len() as u64;
    }
    // The ground is two triangles; lights are a few more: nothing next to a rig.
    let geometry = scenes_per_frame(job) * (triangles * TRIANGLE_BYTES + vertices * VERTEX_BYTES);
    let checks = triangles * CHECK_TRIANGLE_BYTES;
    let mut textures: u64 = job.assets.textures.iter().map(|t| u64::from(t.width()) * u64::from(t.height()) * 4).sum();
    if let raytracer::Environment::Map(m) = &job.environment {
        textures += u64::from(m.width()) * u64::from(m.height()) * ENVIRONMENT_TEXEL_BYTES;
    }
    // Bind-pose positions, normals, UVs and influences (about 64 bytes a vertex), indices.
    let rig = vertices * 64 + triangles * 12;
    MemoryEstimate { film, outputs, geometry, checks, textures, rig, base: BASE_BYTES }
}

/// `bytes` for a person: `31.6 GiB`, `412.0 MiB`.
pub fn human_bytes(bytes: u64) -> String {
    const UNITS: [&str; 4] = ["KiB", "MiB", "GiB", "TiB"];
    let mut v = bytes as f64;
    let mut unit = "bytes";
    for u in UNITS {
        if v < 1024.0 {
            break;
        }
        v /= 1024.0;
        unit = u;
    }
    if unit == "bytes" { format!("{bytes} bytes") } else { format!("{v:.1} {unit}") }
}

/// Refuses `job` when its estimate is over `limit` bytes, naming both (the field is
/// `max_job_memory`, which the CLI words as `--max-job-memory`). Returns the estimate.
pub fn check_memory(job: &LoadedJob, limit: u64) -> Result<MemoryEstimate, JobError> {
    let e = estimate(job);
    if e.total() > limit {
        let r = &job.spec.render;
        let message = format!(
            "the job needs an estimated {} of memory ({} for the {}x{} film and its buffers, {} for geometry over {} \
             scene(s), {} for textures), over the limit of {}; lower render.width x render.height, or raise the limit",
            human_bytes(e.total()),
            human_bytes(e.film + e.outputs),
            r.width,
            r.height,
            human_bytes(e.geometry + e.checks),
            scenes_per_frame(job),
            human_bytes(e.textures),
            human_bytes(limit),
        );
        return Err(Problem::field("max_job_memory", message).into());
    }
    Ok(e)
}

/// The default limit: half the machine's memory (`MemTotal` of `/proc/meminfo`), or `None`
/// where that cannot be read (then nothing is refused by default).
pub fn default_limit() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    mem_total(&text).map(|total| total / 2)
}

/// `MemTotal` of a `/proc/meminfo` text, in bytes.
fn mem_total(meminfo: &str) -> Option<u64> {
    let line = meminfo.lines().find(|l| l.starts_with("MemTotal:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    kib.checked_mul(1024)
}

/// A memory size as given on the command line: bytes, or with a unit `K`, `M`, `G`, `T`
/// (powers of 1024, an optional `iB`/`B`: `6G`, `6GiB`, `512MB`).
pub fn parse_size(text: &str) -> Result<u64, String> {
    let t = text.trim();
    let split = t.find(|c: char| !(c.is_ascii_digit() || c == '.')).unwrap_or(t.len());
    let (num, unit) = t.split_at(split);
    let value: f64 = num.parse().map_err(|_| format!("'{text}' is not a size (e.g. 6G, 512M, 1000000)"))?;
    let shift = match unit.trim().to_ascii_uppercase().trim_end_matches("IB").trim_end_matches('B') {
        "" => 0,
        "K" => 10,
        "M" => 20,
        "G" => 30,
        "T" => 40,
        _ => return Err(format!("'{text}': unknown unit '{unit}' (use K, M, G or T)")),
    };
    let bytes = value * (1u64 << shift) as f64;
    if !bytes.is_finite() || bytes < 1.0 || bytes > u64::MAX as f64 {
        return Err(format!("'{text}' is not a size between 1 byte and 16 EiB"));
    }
    Ok(bytes as u64)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn example(edit: impl FnOnce(&mut crate::spec::JobSpec)) -> LoadedJob {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/leg_walk");
        let mut job = crate::load::load_job(&dir.join("leg_walk.job.json")).unwrap();
        edit(&mut job.spec);
        job
    }

    #[test]
    fn the_film_costs_what_the_renderer_allocates_per_pixel() {
        let job = example(|s| {
            s.render.width = 16384;
            s.render.height = 16384;
            s.render.spp = 1;
        });
        let e = estimate(&job);
        // The audit measured about 121 bytes a pixel at this size (32 GB).
        assert_eq!(e.film, 16384 * 16384 * 120);
        assert_eq!(e.outputs, 16384 * 16384 * 8);
        let err = check_memory(&job, 6 << 30).unwrap_err().to_string();
        assert!(err.starts_with("max_job_memory: the job needs an estimated 32."), "{err}");
        assert!(err.contains("over the limit of 6.0 GiB") && err.contains("16384x16384"), "{err}");
        // The same job at 64x48 fits easily.
        let small = example(|s| {
            s.render.width = 64;
            s.render.height = 48;
        });
        assert!(check_memory(&small, 6 << 30).is_ok());
    }

    #[test]
    fn geometry_counts_every_motion_blur_slice() {
        let still = estimate(&example(|_| {}));
        assert!(still.geometry > 0 && still.checks > 0, "{still:?}");
        let blurred =
            estimate(&example(|s| s.render.motion_blur = Some(crate::spec::MotionBlurSpec { shutter: 0.5, steps: 4 })));
        assert_eq!(blurred.geometry, still.geometry * 5);
        assert_eq!(blurred.film, still.film);
        assert_eq!(
            still.total(),
            [still.film, still.outputs, still.geometry, still.checks, still.textures, still.rig, still.base]
                .iter()
                .sum::<u64>()
        );
    }

    #[test]
    fn sizes_and_meminfo_are_read() {
        assert_eq!(parse_size("6G"), Ok(6 << 30));
        assert_eq!(parse_size("6GiB"), Ok(6 << 30));
        assert_eq!(parse_size("512MB"), Ok(512 << 20));
        assert_eq!(parse_size("1000"), Ok(1000));
        assert_eq!(parse_size("2T"), Ok(2 << 40));
        assert!(parse_size("6X").is_err() && parse_size("G").is_err() && parse_size("0").is_err());
        let meminfo = "MemTotal:       16316412 kB\nMemFree:         1000 kB\n";
        assert_eq!(mem_total(meminfo), Some(16316412 * 1024));
        assert_eq!(mem_total("nothing"), None);
        assert_eq!(human_bytes(6 << 30), "6.0 GiB");
        assert_eq!(human_bytes(100), "100 bytes");
    }
}
