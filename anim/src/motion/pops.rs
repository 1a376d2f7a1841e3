//! Pops: a joint that snaps (and usually back) within a frame or two: a marker swap, a bad
//! solve, a retarget flip, the jump from a calibration pose to the first captured one. Per
//! joint, its local rotation's angular speed over each frame interval (for the root, also
//! its position's speed), and the interval's **jump**: how far its speed exceeds the median
//! speed of the three intervals on each side, per frame time (an angular acceleration:
//! deg/s^2, sizes/s^2 for the root's position). Smooth motion, however fast, changes speed
//! gradually, so its jumps are small; a capture's heel strike changes a knee's speed in a
//! frame but not beyond its neighbours'. An interval pops where the jump exceeds the
//! joint's median jump over the clip by `k` robust spreads (the MAD scaled to a standard
//! deviation) and the absolute floors: [`MIN_JUMP_DEG`] per frame (for the root,
//! [`MIN_JUMP_SIZES`]) so that a joint that hardly moves does not pop on rounding, and
//! [`MIN_ANGULAR_ACCELERATION`] ([`MIN_LINEAR_ACCELERATION`]) so that at a low frame rate
//! fast motion does not. A pop is
//! reported on the frame the interval arrives at (the first captured frame after a
//! calibration pose is frame 1); a run of flagged intervals longer than [`MAX_POP_SECONDS`]
//! (at least 3) is fast motion, not a pop.

use glam::{DQuat, DVec3};
use serde::{Deserialize, Serialize};

use super::{MotionSeries, MotionSubject, PLOTTED_JOINTS, median, runs};

/// Least jump of a pop: degrees per frame beyond the neighbouring intervals' speed (a snap
/// that shows; CMU captures' toe joints flick by up to 14 degrees in a frame).
pub const MIN_JUMP_DEG: f64 = 15.0;
/// Least jump of the root's position: a fraction of the size per frame.
pub const MIN_JUMP_SIZES: f64 = 0.02;
/// Least jump per frame time (deg/s^2), whatever the frame rate: at 24 fps a fast paw
/// changes speed by 50 degrees in a frame (the sample Fox's walk), so a pop there must
/// exceed 69 degrees; at 60 fps and above [`MIN_JUMP_DEG`] is the larger.
pub const MIN_ANGULAR_ACCELERATION: f64 = 40_000.0;
/// The same for the root's position (sizes/s^2).
pub const MIN_LINEAR_ACCELERATION: f64 = 60.0;
/// Longest run of flagged intervals that is a pop (seconds; at least 3 intervals).
pub const MAX_POP_SECONDS: f64 = 0.05;
/// Intervals on each side whose median speed a jump is measured from.
const NEIGHBOURS: usize = 3;

/// One pop.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Pop {
    /// The joint.
    pub joint: usize,
    /// Its name.
    pub name: String,
    /// The frame of the largest acceleration.
    pub frame: usize,
    /// First flagged frame.
    pub start: usize,
    /// Last flagged frame.
    pub end: usize,
    /// The jump there per frame time: degrees/s^2, or sizes/s^2 for the root's position.
    pub acceleration: f64,
    /// The joint's threshold, same unit.
    pub threshold: f64,
    /// The root's position, not a rotation.
    pub linear: bool,
}

/// One joint's series for the plots.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PopTrack {
    /// The joint.
    pub joint: usize,
    /// Its name.
    pub name: String,
    /// The root's position (sizes/s, sizes/s^2), not a rotation (degrees/s, degrees/s^2).
    pub linear: bool,
    /// Speed per frame.
    pub speed: Vec<f32>,
    /// The jump arriving at each frame, per frame time (0 on the first).
    pub acceleration: Vec<f32>,
    /// The threshold.
    pub threshold: f64,
}

struct Signal {
    joint: usize,
    linear: bool,
    /// Per frame: the mean speed of the intervals on each side (for the plots).
    speed: Vec<f64>,
    /// Per frame: the jump of the interval arriving at it, per frame time.
    jump: Vec<f64>,
    /// Per frame: that jump per frame (degrees, or sizes for the root).
    per_frame: Vec<f64>,
}

/// Per-frame speeds and jumps from the speeds of the `n - 1` intervals.
fn signal(joint: usize, linear: bool, interval: &[f64], fps: f64) -> Signal {
    let n = interval.len() + 1;
    let mut speed = vec![0.0; n];
    let mut jump = vec![0.0; n];
    let mut per_frame = vec![0.0; n];
    let mut around = Vec::with_capacity(2 * NEIGHBOURS);
    for (f, v) in speed.iter_mut().enumerate() {
        let (a, b) = (f.checked_sub(1).map(|i| interval[i]), interval.get(f).copied());
        *v = match (a, b) {
            (Some(a), Some(b)) => 0.5 * (a + b),
            (Some(w), None) | (None, Some(w)) => w,
            (None, None) => 0.0,
        };
    }
    for (t, &w) in interval.iter().enumerate() {
        around.clear();
        let lo = t.saturating_sub(NEIGHBOURS);
        let hi = (t + NEIGHBOURS).min(interval.len() - 1);
        around.extend((lo..=hi).filter(|&i| i != t).map(|i| interval[i]));
        let base = if around.is_empty() { 0.0 } else { median(&mut around) };
        let j = (w - base).max(0.0);
        jump[t + 1] = j * fps;
        per_frame[t + 1] = j / fps;
    }
    Signal { joint, linear, speed, jump, per_frame }
}

fn angular(series: &MotionSeries, joint: usize) -> Signal {
    let n = series.frames();
    let fps = series.fps;
    let interval: Vec<f64> = (0..n.saturating_sub(1))
        .map(|t| {
            let mut d = series.rotation(t, joint).inverse() * series.rotation(t + 1, joint);
            if d.w < 0.0 {
                d = -d;
            }
            (rotation_vector(d).length() * fps).to_degrees()
        })
        .collect();
    signal(joint, false, &interval, fps)
}

fn linear(series: &MotionSeries, joint: usize, size: f64) -> Signal {
    let n = series.frames();
    let fps = series.fps;
    let interval: Vec<f64> = (0..n.saturating_sub(1))
        .map(|t| (series.position(t + 1, joint) - series.position(t, joint)).length() * fps / size)
        .collect();
    signal(joint, true, &interval, fps)
}

/// The rotation vector (axis times angle, radians) of a unit quaternion with `w >= 0`.
fn rotation_vector(q: DQuat) -> DVec3 {
    let v = DVec3::new(q.x, q.y, q.z);
    let s = v.length();
    if s < 1e-12 { v * 2.0 } else { v * (2.0 * s.atan2(q.w) / s) }
}

/// The pops of every joint (and the root's position), and the tracks the plots draw.
pub(crate) fn find(series: &MotionSeries, subject: &MotionSubject, k: f64, size: f64) -> (Vec<Pop>, Vec<PopTrack>) {
    let n = series.frames();
    if n < 3 {
        return (Vec::new(), Vec::new());
    }
    let max_run = ((MAX_POP_SECONDS * series.fps).round() as usize).max(3);
    let mut signals: Vec<Signal> = (0..series.joints).map(|j| angular(series, j)).collect();
    if subject.root < series.joints {
        signals.push(linear(series, subject.root, size));
    }
    let mut pops = Vec::new();
    let mut scored: Vec<(f64, PopTrack)> = Vec::new();
    for s in &signals {
        let mut inner: Vec<f64> = s.jump[1..].to_vec();
        let med = median(&mut inner);
        let mut dev: Vec<f64> = inner.iter().map(|a| (a - med).abs()).collect();
        let spread = 1.4826 * median(&mut dev);
        let least = if s.linear { MIN_JUMP_SIZES } else { MIN_JUMP_DEG };
        let absolute = if s.linear { MIN_LINEAR_ACCELERATION } else { MIN_ANGULAR_ACCELERATION };
        let threshold = (med + k * spread).max(least * series.fps * series.fps).max(absolute);
        let flagged = (0..n).map(|t| s.jump[t] > threshold && s.per_frame[t] > least);
        let mut found = false;
        for (a, b) in runs(flagged) {
            if b - a + 1 > max_run {
                continue;
            }
            let frame = (a..=b).max_by(|x, y| s.jump[*x].total_cmp(&s.jump[*y])).unwrap_or(a);
            found = true;
            pops.push(Pop {
                joint: s.joint,
                name: subject.names.get(s.joint).cloned().unwrap_or_default(),
                frame,
                start: a,
                end: b,
                acceleration: s.jump[frame],
                threshold,
                linear: s.linear,
            });
        }
        let peak = s.jump.iter().copied().fold(0.0, f64::max);
        let score = if found { f64::INFINITY } else { peak / threshold };
        scored.push((
            score,
            PopTrack {
                joint: s.joint,
                name: subject.names.get(s.joint).cloned().unwrap_or_default(),
                linear: s.linear,
                speed: s.speed.iter().map(|&v| v as f32).collect(),
                acceleration: s.jump.iter().map(|&v| v as f32).collect(),
                threshold,
            },
        ));
    }
    pops.sort_by_key(|p| (p.frame, p.joint, p.linear));
    scored.sort_by(|a, b| b.0.total_cmp(&a.0));
    (pops, scored.into_iter().take(PLOTTED_JOINTS).map(|(_, t)| t).collect())
}
