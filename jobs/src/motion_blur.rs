//! Motion blur: the rig (and a glTF camera) posed at several instants of the shutter
//! interval, one scene and BVH per instant, handed to `raytracer::render_motion`.
//!
//! With `shutter` the open fraction of the frame interval `1 / fps`, centred on the frame's
//! time `t`, the interval `[t - s/2, t + s/2]` (`s = shutter / fps`) is cut into `steps`
//! equal strata and the rig is evaluated at their centres,
//! `t_k = t + s ((k + 1/2) / steps - 1/2)`: the midpoint rule for the box-shutter average
//! of the frame's neighbouring poses (the clip sampled at fractional frame times; an IK
//! clip warm-starts such times from the grid frame before them). Each camera sample picks
//! one slice (see `raytracer::render`), so the beauty converges to that average.
//!
//! What stays at the frame's own instant: the checks and their masks, the AOVs (depth,
//! normals, ids, check channels come from the frame's scene), IK residuals and the
//! reported camera. `steps = 1` or `shutter = 0` is no motion blur: one pose at `t` exactly.
//!
//! Each slice keeps its own BVH from frame to frame and updates it like the frame's own
//! (refit or rebuild, see `raytracer::accel::bvh_update`): slice `k` of one frame is close to
//! slice `k` of the next.

use std::time::{Duration, Instant};

use raytracer::{Camera, Scene, SceneAccel, SceneSlice, UpdateHint};

use crate::camera::CameraPlan;
use crate::error::JobError;
use crate::evaluate::{EvalTimings, Evaluator};
use crate::spec::MotionBlurSpec;

/// The slice time offsets from the frame time, in seconds; empty when `spec` asks for no
/// blur (`steps <= 1` or `shutter == 0`).
pub(crate) fn slice_offsets(spec: &MotionBlurSpec, fps: f64) -> Vec<f64> {
    if spec.steps <= 1 || spec.shutter <= 0.0 {
        return Vec::new();
    }
    let open = spec.shutter / fps;
    let n = f64::from(spec.steps);
    (0..spec.steps).map(|k| open * ((f64::from(k) + 0.5) / n - 0.5)).collect()
}

/// The motion slices of the frame being rendered, with buffers reused across frames.
pub(crate) struct MotionSlices<'a> {
    offsets: Vec<f64>,
    eval: Evaluator<'a>,
    scenes: Vec<Scene>,
    accels: Vec<SceneAccel>,
    cameras: Vec<Camera>,
}

/// Time spent on the slices of one frame.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct SliceTimings {
    /// Sampling, FK and skinning, summed over the slices.
    pub eval: EvalTimings,
    /// Scene assembly and BVH updates of every slice.
    pub bvh: Duration,
}

impl<'a> MotionSlices<'a> {
    /// Slices for `spec`, evaluating with a copy of `eval`'s rig, clip and skinning (so the
    /// frame's own evaluation is left as it is); `None` when there is no blur.
    pub(crate) fn new(spec: Option<&MotionBlurSpec>, fps: f64, eval: &Evaluator<'a>) -> Option<Self> {
        let offsets = slice_offsets(spec?, fps);
        if offsets.is_empty() {
            return None;
        }
        let mut own = Evaluator::new(eval.rig, eval.clip, eval.skinning);
        own.mesh_skinning = eval.mesh_skinning.clone();
        let n = offsets.len();
        Some(MotionSlices {
            offsets,
            eval: own,
            scenes: vec![Scene::default(); n],
            accels: vec![SceneAccel::default(); n],
            cameras: Vec::with_capacity(n),
        })
    }

    /// Poses the rig at every slice time around `time`, builds each slice's scene with
    /// `build` (the frame's scene recipe, without check masks) and updates its BVH.
    pub(crate) fn prepare(
        &mut self,
        frame: i64,
        time: f64,
        camera: &CameraPlan,
        hint: &UpdateHint,
        mut build: impl FnMut(&Evaluator) -> Scene,
    ) -> Result<SliceTimings, JobError> {
        let mut timings = SliceTimings::default();
        self.cameras.clear();
        for (k, &dt) in self.offsets.iter().enumerate() {
            let et = self.eval.evaluate(time + dt, true);
            timings.eval.sample += et.sample;
            timings.eval.fk += et.fk;
            timings.eval.skin += et.skin;
            let t0 = Instant::now();
            self.cameras.push(camera.camera(&self.eval.world).map_err(|source| JobError::Camera {
                frame,
                slice: Some(k),
                source: Box::new(source),
            })?);
            self.scenes[k] = build(&self.eval);
            self.accels[k].update(&self.scenes[k], hint).map_err(|source| JobError::Render {
                frame,
                slice: Some(k),
                source,
            })?;
            timings.bvh += t0.elapsed();
        }
        Ok(timings)
    }

    /// The slices prepared last, for `raytracer::render_motion`.
    pub(crate) fn slices(&self) -> Vec<SceneSlice<'_>> {
        (self.scenes.iter().zip(&self.accels).zip(&self.cameras))
            .map(|((scene, accel), camera)| SceneSlice { scene, accel, camera })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn offsets_are_stratum_centres_inside_the_shutter() {
        let o = slice_offsets(&MotionBlurSpec { shutter: 0.5, steps: 4 }, 25.0);
        // Interval 0.5 / 25 = 0.02 s, strata of 0.005 s centred on -0.0075 .. 0.0075.
        let want = [-0.0075, -0.0025, 0.0025, 0.0075];
        assert_eq!(o.len(), 4);
        for (a, b) in o.iter().zip(want) {
            assert!((a - b).abs() < 1e-15, "{o:?}");
        }
        assert!(slice_offsets(&MotionBlurSpec { shutter: 0.5, steps: 1 }, 25.0).is_empty());
        assert!(slice_offsets(&MotionBlurSpec { shutter: 0.0, steps: 8 }, 25.0).is_empty());
        // Odd step counts put the middle slice on the frame time exactly.
        assert_eq!(slice_offsets(&MotionBlurSpec { shutter: 1.0, steps: 3 }, 24.0)[1], 0.0);
    }
}
