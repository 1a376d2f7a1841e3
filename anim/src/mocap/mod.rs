//! Motion capture: Biovision BVH files and the clips they hold.

pub mod bvh;

use crate::pose::Pose;
use crate::track::Animatable;
use crate::transform::Transform;
use glam::DQuat;

pub use bvh::{BvhFile, BvhOptions, Channel, RootPosition, UpAxis, load_bvh, parse_bvh};

/// Frames of local joint transforms on the clip's own skeleton, sampled at a fixed rate.
///
/// Stored flat, frame-major (`frames[f * joints + j]`), each frame already converted from
/// channel values to local transforms, so sampling is a lookup plus one slerp per joint.
#[derive(Debug, Clone, PartialEq)]
pub struct MocapClip {
    joint_count: usize,
    frame_time: f64,
    frames: Vec<Transform>,
}

impl MocapClip {
    /// `frames.len()` must be a multiple of `joint_count`; `frame_time` > 0.
    pub fn new(joint_count: usize, frame_time: f64, frames: Vec<Transform>) -> Result<MocapClip, crate::Error> {
        if !(frame_time > 0.0 && frame_time.is_finite()) {
            return Err(crate::Error::new(format!(
                "frame time must be a positive number of seconds, got {frame_time}"
            )));
        }
        if joint_count == 0 || !frames.len().is_multiple_of(joint_count) || frames.is_empty() {
            return Err(crate::Error::new(format!(
                "{} transforms do not make whole frames of {joint_count} joints",
                frames.len()
            )));
        }
        Ok(MocapClip { joint_count, frame_time, frames })
    }

    /// Number of frames in the clip.
    pub fn frame_count(&self) -> usize {
        self.frames.len() / self.joint_count
    }

    /// Number of joints each frame holds a transform for.
    pub fn joint_count(&self) -> usize {
        self.joint_count
    }

    /// Seconds between frames (the file's `Frame Time`).
    pub fn frame_time(&self) -> f64 {
        self.frame_time
    }

    /// Time of the last frame; frame `i` is at `i * frame_time`.
    pub fn duration(&self) -> f64 {
        (self.frame_count() - 1) as f64 * self.frame_time
    }

    /// The local transforms of frame `index` (clamped to the last frame).
    pub fn frame(&self, index: usize) -> &[Transform] {
        let f = index.min(self.frame_count() - 1);
        &self.frames[f * self.joint_count..(f + 1) * self.joint_count]
    }

    /// Exactly frame `index`, no interpolation.
    pub fn sample_frame(&self, index: usize, pose: &mut Pose) {
        pose.local.copy_from_slice(self.frame(index));
    }

    /// The pose at `time` seconds: frames are interpolated (translation linearly, rotation by
    /// shortest-path slerp) so a job at another frame rate resamples smoothly; times outside
    /// the clip hold the first or last frame.
    pub fn sample(&self, time: f64, pose: &mut Pose) {
        let x = (time / self.frame_time).max(0.0);
        let i = x.floor() as usize;
        let u = x - i as f64;
        if i + 1 >= self.frame_count() || u < 1e-12 {
            self.sample_frame(i, pose);
            return;
        }
        let (a, b) = (self.frame(i), self.frame(i + 1));
        for (j, out) in pose.local.iter_mut().enumerate() {
            *out = Transform {
                translation: a[j].translation.lerp(b[j].translation, u),
                rotation: DQuat::interpolate(a[j].rotation, b[j].rotation, u),
                scale: a[j].scale.lerp(b[j].scale, u),
            };
        }
    }
}
