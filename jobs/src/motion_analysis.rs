//! Sampling a job for the motion checks and caching the analysis (the checks' verdicts
//! per frame are [`crate::checks::MotionChecks::results`]). Every frame from the job's first
//! to its last is posed (and skinned, for the floor) once; the analysis is cached beside the
//! outputs (`<out>/<name>.motion.json`, keyed by the job's content hash and frame range),
//! like the plan, so a one-frame farm task pays for it once. serde_json's `float_roundtrip`
//! reads every number back to the same bits, so a cached analysis gives the very verdicts
//! and values of a fresh one.

use std::path::Path;

use anim::motion::{MotionLimits, MotionSeries, MotionSubject, analyse};
use serde::{Deserialize, Serialize};

use crate::checks::{MotionChecks, any_motion_check};
use crate::error::{FieldPath, InputError, JobError, Problem};
use crate::evaluate::Evaluator;
use crate::load::LoadedJob;
use crate::plan::PlanSource;

/// Version of the cache format; other versions are recomputed.
const MOTION_VERSION: u32 = 1;

/// Most joint samples (frames times joints) analysed: about 220 MB of series. Longer jobs
/// get a warning instead of motion verdicts.
pub(crate) const MAX_SAMPLES: usize = 4_000_000;

#[derive(Serialize, Deserialize)]
struct CachedMotion {
    format_version: u32,
    job_hash: String,
    frames: String,
    motion: MotionChecks,
}

impl MotionChecks {
    /// The analysis of `job`, read from `out_dir`'s cache when it is there for this job,
    /// else computed with `eval` and cached (a cache that cannot be written is only logged).
    pub fn for_job(
        job: &LoadedJob,
        eval: &mut Evaluator,
        out_dir: Option<&Path>,
    ) -> Result<(MotionChecks, PlanSource), JobError> {
        let path = out_dir.map(|d| d.join(crate::layout::motion_json(&job.spec.name)));
        if let Some(m) = path
            .as_ref()
            .and_then(|p| std::fs::read(p).ok())
            .and_then(|b| serde_json::from_slice::<CachedMotion>(&b).ok())
            .filter(|c| {
                c.format_version == MOTION_VERSION && c.job_hash == job.content_hash && c.frames == job.frames.spec()
            })
            .map(|c| c.motion)
        {
            return Ok((m, PlanSource::Cached));
        }
        let motion = Self::compute(job, eval)?;
        if let Some(path) = path {
            let cached = CachedMotion {
                format_version: MOTION_VERSION,
                job_hash: job.content_hash.clone(),
                frames: job.frames.spec().to_string(),
                motion: motion.clone(),
            };
            let bytes = serde_json::to_vec(&cached).expect("motion analyses always serialise");
            if let Err(e) = crate::files::write_atomic(&path, &bytes) {
                tracing::warn!("cannot cache the motion analysis: {e}");
            }
        }
        Ok((motion, PlanSource::Computed))
    }

    /// Samples every frame from the job's first to its last and runs the checks that are on.
    /// An unknown joint in `checks.contacts` is an input error naming it.
    pub fn compute(job: &LoadedJob, eval: &mut Evaluator) -> Result<MotionChecks, JobError> {
        let spec = &job.spec;
        let checks = &spec.checks;
        let skeleton = &job.rig.skeleton;
        let named = contact_joints(job)?;
        let rest_lowest = rest_lowest(job, eval);
        let counted = crate::load::skin_joints(&job.rig);
        let subject = MotionSubject::new(skeleton, counted.as_deref(), rest_lowest, &named);
        let frames = job.frames.frames();
        let (first, last) = match (frames.iter().min(), frames.iter().max()) {
            (Some(a), Some(b)) => (*a, *b),
            _ => (0, -1),
        };
        let mut out = MotionChecks { first_frame: first, fps: spec.fps, subject, analysis: None, warnings: Vec::new() };
        if !any_motion_check(checks) || last < first {
            return Ok(out);
        }
        let span = (last - first) as usize + 1;
        if span.saturating_mul(skeleton.len().max(1)) > MAX_SAMPLES {
            out.warnings.push(format!(
                "motion checks skipped: frames {first}-{last} of {} joints are more than {MAX_SAMPLES} joint samples",
                skeleton.len()
            ));
            return Ok(out);
        }
        let contacts_needed = checks.foot_slide.is_some() || checks.floor.is_some();
        if contacts_needed && out.subject.contacts.is_empty() {
            out.warnings.push(
                "foot_slide, floor: no contact joints found (no humanoid legs, no low leaves); name them in checks.contacts"
                    .into(),
            );
        }
        if checks.jitter.is_some() && !anim::motion::jitter::jitter_measurable(spec.fps) {
            out.warnings.push(format!(
                "jitter: not judged at {} fps (the smoothing needs 60 fps or more to tell noise from motion)",
                spec.fps
            ));
        }
        let with_skin = checks.floor.is_some() && !job.rig.meshes.is_empty();
        let mut series = MotionSeries::new(spec.fps, skeleton.len());
        for f in first..=last {
            eval.evaluate(f as f64 / spec.fps, with_skin);
            let lowest = if with_skin { eval.bounds().map(|(lo, _)| lo.y as f64) } else { None };
            series.push_frame(skeleton, &eval.world, lowest);
        }
        if series.lowest.len() != series.frames() {
            series.lowest.clear();
        }
        let limits = MotionLimits {
            foot_slide: checks.foot_slide,
            floor: checks.floor,
            floor_height: checks.floor_height.or(checks.ground_height.map(f64::from)),
            hover_seconds: checks.hover_seconds,
            pop: checks.pop,
            jitter: checks.jitter,
        };
        out.analysis = Some(analyse(&series, &out.subject, &limits));
        Ok(out)
    }
}

/// The joints `checks.contacts` names; every unknown name is a problem.
fn contact_joints(job: &LoadedJob) -> Result<Vec<usize>, JobError> {
    let skeleton = &job.rig.skeleton;
    let mut found = Vec::new();
    let mut problems = Vec::new();
    for (i, name) in job.spec.checks.contacts.iter().enumerate() {
        match skeleton.find(name) {
            Some(j) => found.push(j),
            None => {
                let p = Problem::not_found(
                    FieldPath::root().key("checks").key("contacts").index(i),
                    format!("the rig has no joint named '{name}'"),
                );
                problems.push(match &job.spec_path {
                    Some(file) => p.in_file(file),
                    None => p,
                });
            }
        }
    }
    match InputError::new(problems) {
        Some(e) => Err(e.into()),
        None => Ok(found),
    }
}

/// The rest pose's lowest skinned point (`None` without a skin).
fn rest_lowest(job: &LoadedJob, eval: &Evaluator) -> Option<f64> {
    if job.rig.meshes.is_empty() {
        return None;
    }
    let rest = anim::Clip::Rest;
    let mut e = Evaluator::new(&job.rig, &rest, eval.skinning);
    e.mesh_skinning = eval.mesh_skinning.clone();
    e.evaluate(0.0, true);
    e.bounds().map(|(lo, _)| lo.y as f64)
}
