//! Motion capture: Biovision BVH files and the clips they hold.

pub mod bvh;

use crate::pose::Pose;
use crate::track::Animatable;
use crate::transform::Transform;
use glam::{DQuat, DVec3};

pub use bvh::{BvhFile, BvhOptions, Channel, RootPosition, UpAxis, load_bvh, parse_bvh};

/// Frames of local joint transforms on the clip's own skeleton, sampled at a fixed rate.
///
/// Stored compactly, frame-major: a frame keeps only what its channels move (a rotation for
/// each joint with rotation channels, a translation for each joint with position channels);
/// every other part of a joint's transform is its rest value, stored once. A BVH file's text
/// spends about 7 bytes on a channel value; a full transform per joint per frame would take
/// 80 bytes (and End Sites, which have no channels, would take them too), so a 70 MB file
/// would need half a gigabyte. This way a frame costs 32 bytes per rotating joint and 24 per
/// moving one. Sampling is a copy of the rest values plus one slerp per rotating joint.
#[derive(Debug, Clone, PartialEq)]
pub struct MocapClip {
    joint_count: usize,
    frame_time: f64,
    frame_count: usize,
    /// Each joint's transform where no channel moves it.
    still: Vec<Transform>,
    /// Joints whose rotation the frames carry, in order.
    rotated: Vec<usize>,
    /// Joints whose translation the frames carry, in order.
    moved: Vec<usize>,
    /// `frame_count * rotated.len()` rotations, frame-major.
    rotations: Vec<DQuat>,
    /// `frame_count * moved.len()` translations, frame-major.
    translations: Vec<DVec3>,
}

impl MocapClip {
    /// A clip from whole transforms, `frames.len()` a multiple of `joint_count` (frame-major);
    /// `frame_time` > 0. A joint's rotation (or translation) is stored per frame only when it
    /// changes; a scale must not change (motion capture does not scale joints).
    pub fn new(joint_count: usize, frame_time: f64, frames: Vec<Transform>) -> Result<MocapClip, crate::Error> {
        if joint_count == 0 || !frames.len().is_multiple_of(joint_count) || frames.is_empty() {
            return Err(crate::Error::new(format!(
                "{} transforms do not make whole frames of {joint_count} joints",
                frames.len()
            )));
        }
        let still: Vec<Transform> = frames[..joint_count].to_vec();
        let varies = |j: usize, f: &dyn Fn(&Transform, &Transform) -> bool| {
            frames.chunks_exact(joint_count).any(|fr| f(&fr[j], &still[j]))
        };
        if (0..joint_count).any(|j| varies(j, &|a, b| a.scale != b.scale)) {
            return Err(crate::Error::new("motion capture frames cannot scale joints"));
        }
        let rotated: Vec<usize> = (0..joint_count).filter(|&j| varies(j, &|a, b| a.rotation != b.rotation)).collect();
        let moved: Vec<usize> =
            (0..joint_count).filter(|&j| varies(j, &|a, b| a.translation != b.translation)).collect();
        let mut rotations = Vec::with_capacity(frames.len() / joint_count * rotated.len());
        let mut translations = Vec::with_capacity(frames.len() / joint_count * moved.len());
        for fr in frames.chunks_exact(joint_count) {
            rotations.extend(rotated.iter().map(|&j| fr[j].rotation));
            translations.extend(moved.iter().map(|&j| fr[j].translation));
        }
        MocapClip::from_channels(frame_time, still, rotated, moved, rotations, translations)
    }

    /// A clip from its parts: each joint's still transform, the joints the frames rotate and
    /// move, and the frames' rotations and translations (frame-major). Checks that they fit.
    pub fn from_channels(
        frame_time: f64,
        still: Vec<Transform>,
        rotated: Vec<usize>,
        moved: Vec<usize>,
        rotations: Vec<DQuat>,
        translations: Vec<DVec3>,
    ) -> Result<MocapClip, crate::Error> {
        if !(frame_time > 0.0 && frame_time.is_finite()) {
            return Err(crate::Error::new(format!(
                "frame time must be a positive number of seconds, got {frame_time}"
            )));
        }
        let joint_count = still.len();
        if joint_count == 0 || rotated.iter().chain(&moved).any(|&j| j >= joint_count) {
            return Err(crate::Error::new("a clip's channels must name joints of its skeleton"));
        }
        let frame_count = match (rotated.len(), moved.len()) {
            (0, 0) => 1,
            (r, _) if r > 0 => rotations.len() / r,
            (_, m) => translations.len() / m,
        };
        if frame_count == 0
            || rotations.len() != frame_count * rotated.len()
            || translations.len() != frame_count * moved.len()
        {
            return Err(crate::Error::new(format!(
                "{} rotations and {} translations do not make whole frames of {} rotating and {} moving joints",
                rotations.len(),
                translations.len(),
                rotated.len(),
                moved.len()
            )));
        }
        Ok(MocapClip { joint_count, frame_time, frame_count, still, rotated, moved, rotations, translations })
    }

    /// Number of frames in the clip.
    pub fn frame_count(&self) -> usize {
        self.frame_count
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

    fn rotations_of(&self, f: usize) -> &[DQuat] {
        &self.rotations[f * self.rotated.len()..(f + 1) * self.rotated.len()]
    }

    fn translations_of(&self, f: usize) -> &[DVec3] {
        &self.translations[f * self.moved.len()..(f + 1) * self.moved.len()]
    }

    /// The local transforms of frame `index` (clamped to the last frame).
    pub fn frame(&self, index: usize) -> Vec<Transform> {
        let mut out = self.still.clone();
        self.write_frame(index, &mut out);
        out
    }

    fn write_frame(&self, index: usize, out: &mut [Transform]) {
        let f = index.min(self.frame_count - 1);
        out.copy_from_slice(&self.still);
        for (&j, &q) in self.rotated.iter().zip(self.rotations_of(f)) {
            out[j].rotation = q;
        }
        for (&j, &t) in self.moved.iter().zip(self.translations_of(f)) {
            out[j].translation = t;
        }
    }

    /// Exactly frame `index`, no interpolation.
    pub fn sample_frame(&self, index: usize, pose: &mut Pose) {
        self.write_frame(index, &mut pose.local);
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
        // Every joint is interpolated, still ones too (the same arithmetic, so the same bits, as
        // when every frame held every transform).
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
