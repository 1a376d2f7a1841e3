//! What a job decides once over its whole frame range, whatever subset a run renders: the
//! box the clip moves in (camera framing and the ground height) and which meshes never move
//! (their BVH is built once). Computing it poses and skins every frame of the job, so it is
//! cached beside the outputs (`<out>/<name>.plan.json`, keyed by the job's content hash): a
//! farm that renders a 1,000-frame job as 1,000 one-frame tasks pays for it once, not 1,000
//! times. Both values are bit-exact in the cache (serde_json writes the shortest text that
//! reads back to the same `f32`), so a cached plan gives the same frames as a fresh one.

use std::path::Path;

use glam::Vec3;
use serde::{Deserialize, Serialize};

use crate::camera::ClipBounds;
use crate::error::JobError;
use crate::evaluate::Evaluator;
use crate::load::LoadedJob;

/// Version of the cache format; other versions are recomputed.
const PLAN_VERSION: u32 = 1;

/// What a job decides once over its whole frame range (see the module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(crate) struct JobPlan {
    /// Bounds of every skinned vertex over the job's frames.
    pub bounds_min: [f32; 3],
    /// Largest corner of those bounds (the smallest is `bounds_min`).
    pub bounds_max: [f32; 3],
    /// Per rig mesh: its skinned positions are bitwise the same on every frame.
    pub static_meshes: Vec<bool>,
}

#[derive(Serialize, Deserialize)]
struct CachedPlan {
    format_version: u32,
    job_hash: String,
    frames: String,
    plan: JobPlan,
}

/// Where the plan came from, for the log and tests.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlanSource {
    /// Posed and skinned over every frame of the job now.
    Computed,
    /// Read from `<out>/<name>.plan.json`, written for the same job content.
    Cached,
}

impl JobPlan {
    /// The bounds as a box.
    pub(crate) fn bounds(&self) -> ClipBounds {
        ClipBounds { min: Vec3::from_array(self.bounds_min), max: Vec3::from_array(self.bounds_max) }
    }

    /// The plan of `job`, read from `out_dir`'s cache when it is there for this job, else
    /// computed with `eval` over the job's frames and cached (a cache that cannot be written
    /// is only logged: the run does not depend on it).
    pub(crate) fn for_job(
        job: &LoadedJob,
        eval: &mut Evaluator,
        out_dir: &Path,
    ) -> Result<(JobPlan, PlanSource), JobError> {
        let path = out_dir.join(crate::layout::plan(&job.spec.name));
        if let Some(plan) = std::fs::read(&path)
            .ok()
            .and_then(|b| serde_json::from_slice::<CachedPlan>(&b).ok())
            .filter(|c| {
                c.format_version == PLAN_VERSION
                    && c.job_hash == job.content_hash
                    && c.frames == job.frames.spec()
                    && c.plan.static_meshes.len() == job.rig.meshes.len()
            })
            .map(|c| c.plan)
        {
            return Ok((plan, PlanSource::Cached));
        }
        let plan = Self::compute(job, eval);
        let cached = CachedPlan {
            format_version: PLAN_VERSION,
            job_hash: job.content_hash.clone(),
            frames: job.frames.spec().to_string(),
            plan: plan.clone(),
        };
        let bytes = serde_json::to_vec_pretty(&cached).expect("plans always serialise");
        if let Err(e) = crate::files::write_atomic(&path, &bytes) {
            tracing::warn!("cannot cache the job plan: {e}");
        }
        Ok((plan, PlanSource::Computed))
    }

    /// Poses and skins every frame of the job.
    pub(crate) fn compute(job: &LoadedJob, eval: &mut Evaluator) -> JobPlan {
        let mut bounds: Option<ClipBounds> = None;
        let mut statics = StaticMeshes::default();
        for &f in job.frames.frames() {
            eval.evaluate(f as f64 / job.spec.fps, true);
            statics.observe(eval);
            if let Some((lo, hi)) = eval.bounds() {
                bounds = Some(match bounds {
                    None => ClipBounds { min: lo, max: hi },
                    Some(b) => ClipBounds { min: b.min.min(lo), max: b.max.max(hi) },
                });
            }
        }
        let b = bounds.unwrap_or(ClipBounds { min: Vec3::splat(-1.0), max: Vec3::splat(1.0) });
        JobPlan { bounds_min: b.min.to_array(), bounds_max: b.max.to_array(), static_meshes: statics.flags() }
    }
}

/// Finds the meshes whose skinned positions are bitwise the same on every frame observed
/// (a glTF without skin or node animation is all static).
#[derive(Default)]
struct StaticMeshes {
    first: Vec<Vec<Vec3>>,
    moving: Vec<bool>,
}

impl StaticMeshes {
    fn observe(&mut self, eval: &Evaluator) {
        if self.first.is_empty() {
            self.first = eval.skinned.iter().map(|s| s.positions.clone()).collect();
            self.moving = vec![false; self.first.len()];
            return;
        }
        let bits = |v: &Vec3| v.to_array().map(f32::to_bits);
        for ((first, now), moving) in self.first.iter().zip(&eval.skinned).zip(&mut self.moving) {
            *moving = *moving
                || first.len() != now.positions.len()
                || first.iter().zip(&now.positions).any(|(a, b)| bits(a) != bits(b));
        }
    }

    fn flags(&self) -> Vec<bool> {
        self.moving.iter().map(|m| !m).collect()
    }
}
