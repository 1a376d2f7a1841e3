//! Jitter: high-frequency noise on a joint's motion (capture noise, an unstable solve). Per
//! joint, the residual of its world position after a Savitzky-Golay smoothing over
//! [`SMOOTHING_SECONDS`] is what a cleanup filter would remove; its *energy* on a frame is
//! the median residual length over the [`WINDOW_SECONDS`] around it, over the character's
//! size. The median makes it robust: a pop (one or two frames) leaves a large residual on a
//! few frames and is the pop check's, while noise raises the residual on every frame. Leaf
//! joints (BVH End Sites, finger tips) are not judged: they only repeat their parent's
//! rotation noise, amplified by the bone's length (CMU's thumb tips).

use serde::{Deserialize, Serialize};

use super::{MotionSeries, MotionSubject, PLOTTED_JOINTS, median, runs, savgol};

/// The smoothing window (seconds).
pub const SMOOTHING_SECONDS: f64 = 0.1;
/// The window the residual's median is taken over (seconds).
pub const WINDOW_SECONDS: f64 = 0.5;
/// The smoothing window must span at least `2 * 3 + 1` samples (60 fps for 0.1 s): with
/// fewer, a fast motion's own curvature (a fox's run at 24 fps) is as large as noise, and
/// the check gives no verdicts ([`jitter_measurable`]).
pub const MIN_HALF_WINDOW: usize = 3;

/// Whether `fps` samples the motion finely enough to tell noise from motion.
pub fn jitter_measurable(fps: f64) -> bool {
    savgol::half_window(fps, SMOOTHING_SECONDS) >= MIN_HALF_WINDOW
}

/// A jittery stretch of one joint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JitterSpan {
    /// The joint.
    pub joint: usize,
    /// Its name.
    pub name: String,
    /// First frame over the threshold.
    pub start: usize,
    /// Last frame over the threshold.
    pub end: usize,
    /// The frame of the highest energy.
    pub frame: usize,
    /// The energy there (fraction of the size).
    pub energy: f64,
    /// The threshold.
    pub threshold: f64,
}

/// One joint's jitter energy per frame, for the plots.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JitterTrack {
    /// The joint.
    pub joint: usize,
    /// Its name.
    pub name: String,
    /// Energy per frame (fraction of the size).
    pub energy: Vec<f32>,
}

/// The energy per frame of one joint.
pub fn energy(series: &MotionSeries, joint: usize, size: f64) -> Vec<f64> {
    let n = series.frames();
    let p = series.positions_of(joint);
    let smooth = savgol::smooth(&p, savgol::half_window(series.fps, SMOOTHING_SECONDS));
    let residual: Vec<f64> = p.iter().zip(&smooth).map(|(a, b)| (*a - *b).length() / size).collect();
    let w = savgol::half_window(series.fps, WINDOW_SECONDS);
    let mut scratch = Vec::with_capacity(2 * w + 1);
    (0..n)
        .map(|t| {
            let (a, b) = (t.saturating_sub(w), (t + w).min(n - 1));
            scratch.clear();
            scratch.extend_from_slice(&residual[a..=b]);
            median(&mut scratch)
        })
        .collect()
}

/// The jittery stretches of every joint, and the tracks the plots draw.
pub(crate) fn find(
    series: &MotionSeries,
    subject: &MotionSubject,
    max: f64,
    size: f64,
) -> (Vec<JitterSpan>, Vec<JitterTrack>) {
    if series.frames() < 5 {
        return (Vec::new(), Vec::new());
    }
    let mut spans = Vec::new();
    let mut scored = Vec::new();
    if savgol::half_window(series.fps, SMOOTHING_SECONDS) < MIN_HALF_WINDOW {
        return (Vec::new(), Vec::new());
    }
    let mut has_child = vec![false; series.joints];
    for p in subject.parents.iter().flatten() {
        if let Some(h) = has_child.get_mut(*p) {
            *h = true;
        }
    }
    for joint in (0..series.joints).filter(|&j| has_child[j] || subject.parents.is_empty()) {
        let e = energy(series, joint, size);
        let name = subject.names.get(joint).cloned().unwrap_or_default();
        let mut found = false;
        for (start, end) in runs(e.iter().map(|&v| v > max)) {
            let frame = (start..=end).max_by(|a, b| e[*a].total_cmp(&e[*b])).unwrap_or(start);
            found = true;
            spans.push(JitterSpan { joint, name: name.clone(), start, end, frame, energy: e[frame], threshold: max });
        }
        let peak = e.iter().copied().fold(0.0, f64::max);
        let score = if found { f64::INFINITY } else { peak };
        scored.push((score, JitterTrack { joint, name, energy: e.iter().map(|&v| v as f32).collect() }));
    }
    spans.sort_by_key(|s| (s.start, s.joint));
    scored.sort_by(|a, b| b.0.total_cmp(&a.0));
    (spans, scored.into_iter().take(PLOTTED_JOINTS).map(|(_, t)| t).collect())
}
