//! Warnings about a job that runs but may not do what its author meant, found once the job
//! is loaded: frames past the clip's end (they hold its last pose), and a rig with no skin
//! (the deformation checks then have nothing to judge and trivially pass). The rig joints a
//! mapped clip leaves undriven are reported where the clip is bound
//! ([`crate::load::bind_job_clip`], from the retargeting report). They go into the report's
//! `warnings`, `render` and `validate` print them on stderr, and the service can show them.

use anim::Clip;

use crate::frames::FrameSet;
use crate::load::LoadedJob;

/// How far past the clip's last key (in frames) a frame may be before it is "past the end":
/// half a frame, so a clip whose last key falls between two frames does not warn.
const END_SLACK_FRAMES: f64 = 0.5;

/// The job's warnings, one sentence each (empty when there is nothing to say).
pub fn job_warnings(job: &LoadedJob) -> Vec<String> {
    let mut out = Vec::new();
    out.extend(frames_past_the_end(job));
    out.extend(no_skin(job));
    out
}

fn clip_loops(clip: &Clip) -> bool {
    match clip {
        Clip::Keyframes(k) => k.is_looped(),
        _ => false,
    }
}

fn frames_past_the_end(job: &LoadedJob) -> Option<String> {
    if matches!(job.clip, Clip::Rest) || clip_loops(&job.clip) {
        return None;
    }
    let fps = job.spec.fps;
    let (_, end) = job.clip.time_range();
    let last_frame = end * fps;
    let past: Vec<i64> =
        job.frames.frames().iter().copied().filter(|&f| f as f64 > last_frame + END_SLACK_FRAMES).collect();
    if past.is_empty() {
        return None;
    }
    Some(format!(
        "frames: {} of the job's frames ({}) are past the clip's end ({end:.3} s, frame {last_frame:.1} at {fps} fps): they hold its last pose",
        past.len(),
        FrameSet::describe(&past)
    ))
}

fn no_skin(job: &LoadedJob) -> Option<String> {
    let meshes = &job.rig.meshes;
    if meshes.is_empty() {
        return Some(format!(
            "rig: {} has no mesh: the deformation checks (volume, cross-sections, intersections) have nothing to judge",
            job.rig_path.display()
        ));
    }
    // A mesh bound to one joint only moves rigidly: volume and cross-sections cannot change.
    let skinned = meshes.iter().any(|m| m.joints.len() > 1);
    (!skinned).then(|| {
        format!(
            "rig: {} has no skin (every mesh follows one joint rigidly): the volume and cross-section checks have nothing to judge",
            job.rig_path.display()
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn example_job(edit: impl FnOnce(&mut serde_json::Value)) -> (tempfile::TempDir, LoadedJob) {
        let ex = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/leg_walk");
        let mut job: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(ex.join("leg_walk.job.json")).unwrap()).unwrap();
        job["rig"]["path"] = ex.join("leg.rig.json").to_str().unwrap().into();
        job["clip"] = serde_json::json!({"kind": "keyframes", "channels": [
            {"joint": "knee", "keys": [{"time": 0, "value": -10}, {"time": 0.5, "value": -20}]}]});
        edit(&mut job);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("job.json");
        std::fs::write(&path, job.to_string()).unwrap();
        let loaded = crate::load::load_job(&path).unwrap();
        (dir, loaded)
    }

    #[test]
    fn frames_past_the_clip_end_are_named() {
        let (_d, job) = example_job(|j| {
            j["frames"] = "1-20".into();
            j["fps"] = 24.into();
        });
        let w = job_warnings(&job);
        assert_eq!(w.len(), 1, "{w:?}");
        assert!(
            w[0].starts_with("frames: 8 of the job's frames (13-20) are past the clip's end (0.500 s, frame 12.0"),
            "{w:?}"
        );
        let (_d, job) = example_job(|j| j["frames"] = "1-12".into());
        assert!(job_warnings(&job).is_empty(), "frame 12 is the clip's last key at 24 fps");
    }
}
