//! Pops: a joint that snaps and (usually) back within a frame or two: a marker swap, a bad
//! solve, a retarget flip. Per joint, the angular acceleration of its local rotation
//! (`|w_t - w_{t-1}| * fps`, with `w_t` the rotation vector of `q_t^-1 q_{t+1}` times fps)
//! and, for the root, the linear acceleration of its position, are compared with what the
//! same joint does over the rest of the clip: a frame pops where the acceleration exceeds
//! the joint's median by `k` robust spreads (the MAD scaled to a standard deviation), and
//! also the absolute floors ([`MIN_ANGULAR`], [`MIN_LINEAR`], and per frame [`MIN_SPIKE_DEG`]
//! of second difference), so a joint that hardly moves does not pop on rounding. A run of
//! flagged frames longer than [`MAX_POP_SECONDS`] (at least 3 frames) is fast motion, not a pop.

use glam::{DQuat, DVec3};
use serde::{Deserialize, Serialize};

use super::{MotionSeries, MotionSubject, PLOTTED_JOINTS, median, runs};

/// Least angular acceleration of a pop (rad/s^2).
pub const MIN_ANGULAR: f64 = 300.0;
/// Least root linear acceleration of a pop (sizes/s^2, about 3 g on a human).
pub const MIN_LINEAR: f64 = 30.0;
/// Least second difference of a pop on its frame (degrees; for the root, this fraction of a
/// degree as a fraction of the size: 1.5 degrees ~ 0.026 sizes).
pub const MIN_SPIKE_DEG: f64 = 1.5;
/// Longest run of flagged frames that is a pop (seconds; at least 3 frames).
pub const MAX_POP_SECONDS: f64 = 0.05;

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
    /// The acceleration there: degrees/s^2, or sizes/s^2 for the root's position.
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
    /// Acceleration per frame (0 on the first and last).
    pub acceleration: Vec<f32>,
    /// The threshold.
    pub threshold: f64,
}

struct Signal {
    joint: usize,
    linear: bool,
    speed: Vec<f64>,
    accel: Vec<f64>,
    /// Per frame, the second difference (degrees, or sizes for the root).
    spike: Vec<f64>,
}

fn angular(series: &MotionSeries, joint: usize) -> Signal {
    let n = series.frames();
    let fps = series.fps;
    let omega: Vec<DVec3> = (0..n.saturating_sub(1))
        .map(|t| {
            let mut d = series.rotation(t, joint).inverse() * series.rotation(t + 1, joint);
            if d.w < 0.0 {
                d = -d;
            }
            rotation_vector(d) * fps
        })
        .collect();
    let mut speed = vec![0.0; n];
    let mut accel = vec![0.0; n];
    let mut spike = vec![0.0; n];
    for t in 0..n {
        let (a, b) = (t.checked_sub(1).and_then(|i| omega.get(i)), omega.get(t));
        speed[t] = match (a, b) {
            (Some(a), Some(b)) => 0.5 * (a.length() + b.length()),
            (Some(w), None) | (None, Some(w)) => w.length(),
            (None, None) => 0.0,
        }
        .to_degrees();
        if let (Some(a), Some(b)) = (a, b) {
            accel[t] = ((*b - *a).length() * fps).to_degrees();
            spike[t] = accel[t] / (fps * fps);
        }
    }
    Signal { joint, linear: false, speed, accel, spike }
}

fn linear(series: &MotionSeries, joint: usize, size: f64) -> Signal {
    let n = series.frames();
    let fps = series.fps;
    let p = series.positions_of(joint);
    let mut speed = vec![0.0; n];
    let mut accel = vec![0.0; n];
    let mut spike = vec![0.0; n];
    for t in 0..n {
        speed[t] = super::contacts::velocity(&p, t, fps).length() / size;
        if t > 0 && t + 1 < n {
            let d2 = (p[t + 1] - 2.0 * p[t] + p[t - 1]).length() / size;
            accel[t] = d2 * fps * fps;
            // On the degrees scale of MIN_SPIKE_DEG (1 degree ~ 1/57 of the size).
            spike[t] = d2.to_degrees();
        }
    }
    Signal { joint, linear: true, speed, accel, spike }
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
        let mut inner: Vec<f64> = s.accel[1..n - 1].to_vec();
        let med = median(&mut inner);
        let mut dev: Vec<f64> = inner.iter().map(|a| (a - med).abs()).collect();
        let spread = 1.4826 * median(&mut dev);
        let floor = if s.linear { MIN_LINEAR } else { MIN_ANGULAR.to_degrees() };
        let threshold = (med + k * spread).max(floor);
        let flagged = (0..n).map(|t| s.accel[t] > threshold && s.spike[t] > MIN_SPIKE_DEG);
        let mut found = false;
        for (a, b) in runs(flagged) {
            if b - a + 1 > max_run {
                continue;
            }
            let frame = (a..=b).max_by(|x, y| s.accel[*x].total_cmp(&s.accel[*y])).unwrap_or(a);
            found = true;
            pops.push(Pop {
                joint: s.joint,
                name: subject.names.get(s.joint).cloned().unwrap_or_default(),
                frame,
                start: a,
                end: b,
                acceleration: s.accel[frame],
                threshold,
                linear: s.linear,
            });
        }
        let peak = s.accel.iter().copied().fold(0.0, f64::max);
        let score = if found { f64::INFINITY } else { peak / threshold };
        scored.push((
            score,
            PopTrack {
                joint: s.joint,
                name: subject.names.get(s.joint).cloned().unwrap_or_default(),
                linear: s.linear,
                speed: s.speed.iter().map(|&v| v as f32).collect(),
                acceleration: s.accel.iter().map(|&v| v as f32).collect(),
                threshold,
            },
        ));
    }
    pops.sort_by_key(|p| (p.frame, p.joint, p.linear));
    scored.sort_by(|a, b| b.0.total_cmp(&a.0));
    (pops, scored.into_iter().take(PLOTTED_JOINTS).map(|(_, t)| t).collect())
}
