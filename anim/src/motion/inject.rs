//! A defect injector for tests: samples a clip on a skeleton into a [`MotionSeries`] with
//! known defects at known frames, applied where they happen in a real pipeline: pops and
//! noise on a joint's local rotation before forward kinematics, slides and sunk or raised
//! roots as a world-space move of the root's whole subtree after it. Only in test builds
//! and with the `test-fixtures` feature.

use glam::{DAffine3, DQuat, DVec3};

use super::MotionSeries;
use crate::clip::Clip;
use crate::fk::forward_kinematics;
use crate::pose::Pose;
use crate::skeleton::Skeleton;

/// One defect at known frames (frame indices of the sampled series).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Defect {
    /// `joint`'s local rotation turned by `degrees` about its local x axis on `frame` only
    /// (a snap and back).
    Pop {
        /// The joint.
        joint: usize,
        /// The frame.
        frame: usize,
        /// How far it snaps.
        degrees: f64,
    },
    /// The root's subtree moved horizontally along x, ramping from 0 at `start` to
    /// `distance` (rig units) at `end` and staying there (feet planted then slide).
    Slide {
        /// First frame of the slide.
        start: usize,
        /// Last frame of the slide.
        end: usize,
        /// How far it slides.
        distance: f64,
    },
    /// The root's subtree moved vertically by `offset` (negative: sunk) over `start..=end`,
    /// eased in and out over `ramp` frames on each side.
    Shift {
        /// First frame at the full offset.
        start: usize,
        /// Last frame at the full offset.
        end: usize,
        /// Rig units, up positive.
        offset: f64,
        /// Frames of easing each side.
        ramp: usize,
    },
    /// `joint`'s local rotation turned by a random rotation of up to `degrees` on every frame
    /// of `start..=end` (deterministic).
    Noise {
        /// The joint.
        joint: usize,
        /// First frame.
        start: usize,
        /// Last frame.
        end: usize,
        /// Largest angle.
        degrees: f64,
    },
}

/// `frames` frames of `clip` from `first_time`, `fps` per second, with `defects`; `root` is
/// the joint whose subtree slides and shifts. No skin (the lowest point is the contacts').
pub fn sample(
    skeleton: &Skeleton,
    clip: &Clip,
    first_time: f64,
    fps: f64,
    frames: usize,
    root: usize,
    defects: &[Defect],
) -> MotionSeries {
    let mut series = MotionSeries::new(fps, skeleton.len());
    let mut pose = Pose::rest(skeleton);
    let mut world = Vec::new();
    let in_subtree: Vec<bool> = (0..skeleton.len())
        .map(|j| {
            let mut k = Some(j);
            while let Some(i) = k {
                if i == root {
                    return true;
                }
                k = skeleton.joint(i).parent;
            }
            false
        })
        .collect();
    let mut rng = 0x9e37_79b9_7f4a_7c15u64;
    let mut unit = move || {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        (rng >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    for f in 0..frames {
        pose.reset(skeleton);
        clip.sample(skeleton, first_time + f as f64 / fps, &mut pose);
        let mut offset = DVec3::ZERO;
        for d in defects {
            match *d {
                Defect::Pop { joint, frame, degrees } if frame == f && joint < skeleton.len() => {
                    let r = &mut pose.local[joint].rotation;
                    *r *= DQuat::from_rotation_x(degrees.to_radians());
                }
                Defect::Noise { joint, start, end, degrees }
                    if (start..=end).contains(&f) && joint < skeleton.len() =>
                {
                    let axis = DVec3::new(unit(), unit(), unit()).normalize_or(DVec3::X);
                    let r = &mut pose.local[joint].rotation;
                    *r *= DQuat::from_axis_angle(axis, degrees.to_radians() * unit());
                }
                Defect::Slide { start, end, distance } if f >= start => {
                    let s = if end > start { ((f - start) as f64 / (end - start) as f64).min(1.0) } else { 1.0 };
                    offset.x += distance * s;
                }
                Defect::Shift { start, end, offset: dy, ramp } => {
                    let w = if (start..=end).contains(&f) {
                        1.0
                    } else if f < start && start - f <= ramp {
                        1.0 - (start - f) as f64 / (ramp + 1) as f64
                    } else if f > end && f - end <= ramp {
                        1.0 - (f - end) as f64 / (ramp + 1) as f64
                    } else {
                        0.0
                    };
                    // Smoothstep easing: no kink for the pop check to find.
                    offset.y += dy * w * w * (3.0 - 2.0 * w);
                }
                _ => {}
            }
        }
        forward_kinematics(skeleton, &pose.local, DAffine3::IDENTITY, &mut world);
        for (w, moved) in world.iter_mut().zip(&in_subtree) {
            if *moved {
                w.translation += offset;
            }
        }
        series.push_frame(skeleton, &world, None);
    }
    series
}
