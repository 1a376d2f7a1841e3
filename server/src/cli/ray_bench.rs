//! `kinetrace bench rays`: closest-hit throughput of the renderer's BVH on a ray file, for
//! comparison with other tracers (`tests/peers/embree/run.sh` traces the same rays with
//! Embree).
//!
//! The mesh file's triangles are taken in their bind pose with world transforms applied
//! (the rig is evaluated in its rest pose and skinned, which places static meshes by their
//! node transforms and skinned ones as bound). The ray file is raw little-endian `f32`, six
//! per ray: origin xyz, unit direction xyz; each ray spans `t` in `[0, inf)`.
//! Only the tracing is timed (not loading or the BVH build).

use std::path::Path;
use std::time::Instant;

use jobs::anim::{self, Pose, skinning::SkinnedVertices, skinning::Skinning};
use jobs::raytracer::glam::{DAffine3, Vec3};
use jobs::raytracer::{Environment, Material, Scene, SceneAccel, TriangleMesh};
use jobs::{ErrorKind, JobError, Problem};

type Result<T> = std::result::Result<T, JobError>;

/// Most a ray direction's length may differ from 1.
const UNIT_TOLERANCE: f32 = 1e-3;

/// What `bench rays` prints, as one JSON line.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct RaysResult {
    /// Triangles in the BVH.
    pub(crate) triangles: usize,
    /// Rays traced.
    pub(crate) rays: usize,
    /// Rays that hit a triangle.
    pub(crate) hits: usize,
    /// Sum of the hit distances `t` over the rays that hit: a checksum to compare with
    /// another tracer's.
    pub(crate) sum_t: f64,
    /// Wall-clock seconds of the tracing alone.
    pub(crate) seconds: f64,
    /// Threads that traced.
    pub(crate) threads: usize,
}

impl RaysResult {
    /// `{"triangles": T, "rays": R, "hits": H, "sum_t": S, "seconds": s, "mrays_per_s": M, "threads": N}`
    pub(crate) fn json_line(&self) -> String {
        let mrays = if self.seconds > 0.0 { self.rays as f64 / self.seconds / 1e6 } else { 0.0 };
        format!(
            "{{\"triangles\": {}, \"rays\": {}, \"hits\": {}, \"sum_t\": {}, \"seconds\": {}, \"mrays_per_s\": {}, \"threads\": {}}}",
            self.triangles,
            self.rays,
            self.hits,
            json_f64(self.sum_t),
            json_f64(self.seconds),
            json_f64(mrays),
            self.threads
        )
    }
}

/// A finite `f64` as a JSON number (`Display` of f64 never uses exponents or NaN here).
fn json_f64(v: f64) -> String {
    if v.is_finite() { format!("{v}") } else { "null".into() }
}

/// CPU time so far of all threads of this process (Linux `/proc/self/task/*/schedstat`,
/// whose first field is the time on CPU in ns); `None` where that is not available.
fn cpu_seconds() -> Option<f64> {
    let mut ns = 0u64;
    for task in std::fs::read_dir("/proc/self/task").ok()? {
        let stat = std::fs::read_to_string(task.ok()?.path().join("schedstat")).ok()?;
        ns += stat.split_whitespace().next()?.parse::<u64>().ok()?;
    }
    Some(ns as f64 * 1e-9)
}

/// Reads a ray file, checking its size, finiteness and unit directions.
pub(crate) fn read_rays(path: &Path) -> Result<Vec<[f32; 6]>> {
    let bytes = std::fs::read(path).map_err(|e| JobError::unreadable(path, "the ray file", e))?;
    if bytes.len() % 24 != 0 {
        let message = format!("{} bytes is not a multiple of 24 (6 little-endian f32 per ray)", bytes.len());
        return Err(Problem::new(message).kind(ErrorKind::Shape).in_file(path).into());
    }
    let mut rays = Vec::with_capacity(bytes.len() / 24);
    for (i, chunk) in bytes.chunks_exact(24).enumerate() {
        let mut r = [0f32; 6];
        for (k, v) in r.iter_mut().enumerate() {
            *v = f32::from_le_bytes(chunk[4 * k..4 * k + 4].try_into().expect("4 bytes"));
        }
        let len = Vec3::new(r[3], r[4], r[5]).length();
        if !r.iter().all(|v| v.is_finite()) || (len - 1.0).abs() > UNIT_TOLERANCE {
            let message = format!("ray {i} is {r:?}; origins must be finite and directions of unit length");
            return Err(Problem::new(message).in_file(path).into());
        }
        rays.push(r);
    }
    Ok(rays)
}

/// The triangles of a mesh file in bind pose, world space, one scene mesh per primitive.
pub(crate) fn load_scene(path: &Path) -> Result<Scene> {
    let rig = anim::load_rig(path)?;
    if rig.meshes.is_empty() {
        return Err(Problem::new("the mesh file has no meshes").in_file(path).into());
    }
    // The rest pose, posed and skinned as the pipeline's evaluator would at time 0 of
    // `Clip::Rest` (linear blend; at rest every method gives the bind positions).
    let pose = Pose::rest(&rig.skeleton);
    let mut world = Vec::with_capacity(rig.skeleton.len());
    anim::forward_kinematics(&rig.skeleton, &pose.local, DAffine3::IDENTITY, &mut world);
    let meshes = rig
        .meshes
        .iter()
        .map(|m| {
            let mut skinned = SkinnedVertices::default();
            anim::skinning::skin(m, &world, Skinning::Lbs, &m.default_morph_weights, &mut skinned);
            (m, skinned)
        })
        .map(|(m, sk)| TriangleMesh {
            name: format!("{}#{}", m.name, m.primitive),
            positions: sk.positions,
            normals: None,
            indices: m.indices.clone(),
            material: 0,
            face_channels: Vec::new(),
            ..Default::default()
        })
        .collect();
    Ok(Scene {
        meshes,
        materials: vec![Material::Diffuse { albedo: Vec3::splat(0.5) }],
        lights: Vec::new(),
        ground: None,
        environment: Environment::Constant(Vec3::ZERO),
        ..Default::default()
    })
}

/// Runs the benchmark on `threads` worker threads.
pub(crate) fn bench_rays(mesh: &Path, rays: &Path, threads: usize) -> Result<RaysResult> {
    let pool = jobs::worker_pool(threads)?;
    let scene = load_scene(mesh)?;
    let rays = read_rays(rays)?;
    pool.install(|| {
        let accel = SceneAccel::build(&scene).map_err(|e| Problem::new(e.to_string()).in_file(mesh).with_source(e))?;
        let (start, cpu_start) = (Instant::now(), cpu_seconds());
        let ts = accel.closest_hits(&rays);
        let seconds = start.elapsed().as_secs_f64();
        // CPU time of the tracing, to stderr: on a shared machine rates per CPU second are
        // steadier than wall-clock ones (the Embree script compares both).
        if let (Some(a), Some(b)) = (cpu_start, cpu_seconds()) {
            eprintln!("{{\"cpu_seconds\": {}}}", json_f64(b - a));
        }
        let hits = ts.iter().filter(|t| t.is_finite()).count();
        let sum_t = ts.iter().filter(|t| t.is_finite()).map(|&t| f64::from(t)).sum();
        Ok(RaysResult { triangles: accel.triangle_count(), rays: rays.len(), hits, sum_t, seconds, threads })
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn json_line_has_the_documented_keys_in_order() {
        let r = RaysResult { triangles: 3, rays: 2_000_000, hits: 1, sum_t: 2.5, seconds: 0.5, threads: 2 };
        assert_eq!(
            r.json_line(),
            "{\"triangles\": 3, \"rays\": 2000000, \"hits\": 1, \"sum_t\": 2.5, \"seconds\": 0.5, \"mrays_per_s\": 4, \"threads\": 2}"
        );
        let v: serde_json::Value = serde_json::from_str(&r.json_line()).unwrap();
        assert_eq!(v["mrays_per_s"], 4.0);
    }

    #[test]
    fn bad_ray_files_are_rejected_with_the_reason() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("r.bin");
        std::fs::write(&p, [0u8; 25]).unwrap();
        assert!(read_rays(&p).unwrap_err().to_string().contains("multiple of 24"));
        let ray = |v: [f32; 6]| v.iter().flat_map(|f| f.to_le_bytes()).collect::<Vec<u8>>();
        std::fs::write(&p, ray([0.0, 0.0, 0.0, 0.0, 0.0, 2.0])).unwrap();
        assert!(read_rays(&p).unwrap_err().to_string().contains("ray 0"));
        std::fs::write(&p, [ray([0.0, 0.0, 0.0, 0.0, 0.0, 1.0]), ray([f32::NAN, 0.0, 0.0, 1.0, 0.0, 0.0])].concat())
            .unwrap();
        assert!(read_rays(&p).unwrap_err().to_string().contains("ray 1"));
        std::fs::write(&p, ray([1.0, 2.0, 3.0, 0.0, 1.0, 0.0])).unwrap();
        assert_eq!(read_rays(&p).unwrap(), vec![[1.0, 2.0, 3.0, 0.0, 1.0, 0.0]]);
        assert!(read_rays(&dir.path().join("missing.bin")).unwrap_err().to_string().contains("missing.bin"));
    }
}
