//! Motion QA: what an animation lead checks first on captured or retargeted motion, as
//! maths on every joint's world position and local rotation over a run of evenly spaced
//! frames ([`MotionSeries`]). Four checks, each measured relative to the character's own
//! size ([`MotionSubject::size`]: its leg length, thigh plus shin, or half its rest height
//! when it has no humanoid legs), so they mean the same in centimetres, inches or metres:
//!
//! * [`contacts`]: the feet and toes (found by structure, or named) are *in contact* when
//!   low, vertically still and not fast, with hysteresis; a contact phase that travels
//!   horizontally is a **foot slide**.
//! * [`floor`]: the floor height, estimated robustly from the frames where a contact is
//!   still (the lowest point is not the floor when the feet go through it); the skin (or a
//!   contact's sole) **below the floor**, and **hovering**: airborne for longer than a short
//!   window while the hips' height does not fall ballistically.
//! * [`pops`]: a joint's angular acceleration (the root's linear one) far outside what the
//!   rest of the clip does: robust statistics (median and MAD) over the clip plus absolute
//!   floors; a **pop** lasts one or a few frames.
//! * [`jitter`]: the residual after a Savitzky-Golay smoothing ([`savgol`]): its robust
//!   size (median over a window, so a pop does not count as noise) beyond a threshold.
//!
//! Up is +y (glTF's and kinetrace's convention; a BVH's up axis is set when it is read).
//! Frames here are sample indices `0..n`; the caller maps them to its frame numbers.

pub mod contacts;
pub mod floor;
#[cfg(any(test, feature = "test-fixtures"))]
pub mod inject;
pub mod jitter;
pub mod pops;
pub mod savgol;
#[cfg(test)]
mod tests;

use glam::{DAffine3, DQuat, DVec3};
use serde::{Deserialize, Serialize};

use crate::skeleton::Skeleton;

pub use contacts::{ContactTrack, Slide};
pub use floor::{FloorReport, Hover, Penetration};
pub use jitter::{JitterSpan, JitterTrack};
pub use pops::{Pop, PopTrack};

/// Every joint's motion over evenly spaced frames: world positions and local rotations,
/// frame-major (`[frame * joints + joint]`), and the skin's lowest point per frame.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MotionSeries {
    /// Samples per second.
    pub fps: f64,
    /// Joints per frame.
    pub joints: usize,
    /// World positions, `[frame * joints + joint]`.
    pub positions: Vec<DVec3>,
    /// Local rotations (relative to the parent joint; world for a root), same layout.
    pub rotations: Vec<DQuat>,
    /// Per frame, the lowest skinned vertex's height (empty when there is no skin).
    pub lowest: Vec<f64>,
}

impl MotionSeries {
    /// An empty series of `joints` joints sampled `fps` times per second.
    pub fn new(fps: f64, joints: usize) -> Self {
        MotionSeries { fps, joints, ..Default::default() }
    }

    /// Appends one frame from its world matrices (in skeleton order) and, when the rig has a
    /// skin, its lowest skinned point's height.
    pub fn push_frame(&mut self, skeleton: &Skeleton, world: &[DAffine3], lowest: Option<f64>) {
        for (j, w) in world.iter().enumerate().take(self.joints) {
            self.positions.push(w.translation);
            let local = match skeleton.joints().get(j).and_then(|jt| jt.parent).and_then(|p| world.get(p)) {
                Some(parent) => parent.inverse() * *w,
                None => *w,
            };
            let (_, r, _) = local.to_scale_rotation_translation();
            self.rotations.push(if r.is_finite() { r.normalize() } else { DQuat::IDENTITY });
        }
        if let Some(h) = lowest {
            self.lowest.push(h);
        }
    }

    /// Frames held.
    pub fn frames(&self) -> usize {
        self.positions.len().checked_div(self.joints).unwrap_or(0)
    }

    /// Joint `joint`'s world position on `frame`.
    pub fn position(&self, frame: usize, joint: usize) -> DVec3 {
        self.positions[frame * self.joints + joint]
    }

    /// Joint `joint`'s local rotation on `frame`.
    pub fn rotation(&self, frame: usize, joint: usize) -> DQuat {
        self.rotations[frame * self.joints + joint]
    }

    /// One joint's positions over every frame.
    pub fn positions_of(&self, joint: usize) -> Vec<DVec3> {
        (0..self.frames()).map(|f| self.position(f, joint)).collect()
    }

    /// Seconds between frames.
    pub fn dt(&self) -> f64 {
        1.0 / self.fps
    }
}

/// What the checks know of the character: joint names, its size, its root and contacts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MotionSubject {
    /// Joint names, in skeleton order.
    pub names: Vec<String>,
    /// The character's size (rig units): every threshold is a fraction of it.
    pub size: f64,
    /// What `size` is: `leg length` or `half the rest height`.
    pub size_source: String,
    /// The root whose linear acceleration counts and whose height is tested for hovering:
    /// the hips of a humanoid, else the root joint with the most descendants.
    pub root: usize,
    /// The contact joints (feet and toes; paws).
    pub contacts: Vec<usize>,
    /// Per contact, the foot it belongs to (an ankle and its toe share one).
    pub feet: Vec<usize>,
    /// Each joint's parent (empty: unknown, every joint judged as having children).
    #[serde(default)]
    pub parents: Vec<Option<usize>>,
    /// Per contact: its rest height above the rest pose's lowest point (its "sole").
    pub sole_offsets: Vec<f64>,
}

impl MotionSubject {
    /// Labels `skeleton`: size and root from the humanoid labeller when it recognises the
    /// body, contacts from [`contacts::find_contacts`] unless `named` gives them. `counted`
    /// marks the joints that matter (a glTF rig's skin joints), `rest_lowest` is the rest
    /// skin's lowest height (else the lowest rest joint's). Named contacts are feet of their
    /// own.
    pub fn new(skeleton: &Skeleton, counted: Option<&[bool]>, rest_lowest: Option<f64>, named: &[usize]) -> Self {
        let rest = crate::retarget::body::rest_positions(skeleton);
        let body = crate::retarget::label(skeleton, counted).ok();
        let counts = |j: usize| counted.is_none_or(|c| c.get(j).copied().unwrap_or(false));
        let (lo, hi) = rest
            .iter()
            .enumerate()
            .filter(|(j, _)| counts(*j))
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), (_, p)| (lo.min(p.y), hi.max(p.y)));
        let height = if hi > lo { hi - lo } else { 1.0 };
        let (size, size_source) = match &body {
            Some(b) if b.leg_length() > 1e-9 => (b.leg_length(), "leg length"),
            _ => (0.5 * height, "half the rest height"),
        };
        let root = match &body {
            Some(b) => b.hips,
            None => (0..skeleton.len())
                .filter(|&j| skeleton.joint(j).parent.is_none())
                .max_by_key(|&r| (0..skeleton.len()).filter(|&j| descends(skeleton, j, r)).count())
                .unwrap_or(0),
        };
        let found: Vec<(usize, usize)> = if named.is_empty() {
            contacts::find_contacts(skeleton, counted)
        } else {
            named.iter().enumerate().map(|(k, &j)| (j, k)).collect()
        };
        let (contacts, feet): (Vec<usize>, Vec<usize>) = found.into_iter().unzip();
        let floor = rest_lowest.unwrap_or(if lo.is_finite() { lo } else { 0.0 });
        let sole_offsets = contacts.iter().map(|&c| (rest[c].y - floor).max(0.0)).collect();
        MotionSubject {
            names: skeleton.joints().iter().map(|j| j.name.clone()).collect(),
            size,
            size_source: size_source.into(),
            root,
            contacts,
            feet,
            parents: skeleton.joints().iter().map(|j| j.parent).collect(),
            sole_offsets,
        }
    }
}

fn descends(skeleton: &Skeleton, mut j: usize, root: usize) -> bool {
    loop {
        if j == root {
            return true;
        }
        match skeleton.joint(j).parent {
            Some(p) => j = p,
            None => return false,
        }
    }
}

/// The checks' thresholds, each a fraction of the character's size (or a count of robust
/// spreads for pops); `None` turns a check off.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MotionLimits {
    /// Horizontal travel of one contact phase, over the size.
    pub foot_slide: Option<f64>,
    /// Depth below the floor, over the size.
    pub floor: Option<f64>,
    /// The floor's height when known (rig units); else estimated.
    pub floor_height: Option<f64>,
    /// How long (seconds) the character may be airborne without falling before it hovers.
    pub hover_seconds: f64,
    /// How many robust spreads (MAD as a standard deviation) beyond the joint's median
    /// angular acceleration a pop is.
    pub pop: Option<f64>,
    /// The jitter's robust size (median residual over a window), over the size.
    pub jitter: Option<f64>,
}

/// Everything the four checks found, with the series the plots draw.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MotionAnalysis {
    /// Frames analysed.
    pub frames: usize,
    /// Samples per second.
    pub fps: f64,
    /// The character's size (rig units).
    pub size: f64,
    /// The horizontal velocity (x, z; rig units per second) planted contacts share: the
    /// treadmill of an in-place cycle, about zero for a clip that travels.
    pub treadmill: [f64; 2],
    /// Per contact joint: heights and phases (empty when neither foot slide nor floor runs).
    pub contacts: Vec<ContactTrack>,
    /// Contact phases that slid beyond the threshold.
    pub slides: Vec<Slide>,
    /// The floor, penetrations and hovering (`None` when the check is off or there are no contacts).
    pub floor: Option<FloorReport>,
    /// Pops, in frame order.
    pub pops: Vec<Pop>,
    /// The joints the pop plots draw (the flagged ones first, then the nearest to their threshold).
    pub pop_tracks: Vec<PopTrack>,
    /// Jittery spans, per joint.
    pub jitter: Vec<JitterSpan>,
    /// The joints the jitter plots draw.
    pub jitter_tracks: Vec<JitterTrack>,
}

/// Joints the plots draw per chart.
pub const PLOTTED_JOINTS: usize = 6;

/// Runs the checks that `limits` turns on over `series`.
pub fn analyse(series: &MotionSeries, subject: &MotionSubject, limits: &MotionLimits) -> MotionAnalysis {
    let n = series.frames();
    let size = if subject.size.is_finite() && subject.size > 0.0 { subject.size } else { 1.0 };
    let needs_contacts = limits.foot_slide.is_some() || limits.floor.is_some();
    let smoothed: Vec<Vec<DVec3>> = if needs_contacts {
        let m = savgol::half_window(series.fps, contacts::SMOOTHING_SECONDS);
        subject.contacts.iter().map(|&c| savgol::smooth(&series.positions_of(c), m)).collect()
    } else {
        Vec::new()
    };
    let (floor_height, floor_source) = match limits.floor_height {
        Some(h) => (h, floor::FloorSource::Given),
        None if needs_contacts => floor::estimate(series, subject, &smoothed, size),
        None => (0.0, floor::FloorSource::Given),
    };
    let belt =
        if needs_contacts { contacts::treadmill(series, subject, &smoothed, floor_height, size) } else { DVec3::ZERO };
    let contacts =
        if needs_contacts { contacts::track(series, subject, &smoothed, floor_height, size, belt) } else { Vec::new() };
    let slides = match limits.foot_slide {
        Some(max) => contacts::slides(&contacts, max, series.fps),
        None => Vec::new(),
    };
    let floor = match limits.floor {
        Some(max) if !subject.contacts.is_empty() => {
            Some(floor::check(series, subject, &contacts, floor_height, floor_source, max, limits.hover_seconds, size))
        }
        _ => None,
    };
    let (pops, pop_tracks) = match limits.pop {
        Some(k) => pops::find(series, subject, k, size),
        None => (Vec::new(), Vec::new()),
    };
    let (jitter, jitter_tracks) = match limits.jitter {
        Some(max) => jitter::find(series, subject, max, size),
        None => (Vec::new(), Vec::new()),
    };
    MotionAnalysis {
        frames: n,
        fps: series.fps,
        size,
        treadmill: [belt.x, belt.z],
        contacts,
        slides,
        floor,
        pops,
        pop_tracks,
        jitter,
        jitter_tracks,
    }
}

/// The median of `v` (reordered); NaN when empty.
pub(crate) fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let mid = v.len() / 2;
    let (_, m, _) = v.select_nth_unstable_by(mid, f64::total_cmp);
    *m
}

/// Maximal runs of `true` as `(first, last)` index pairs.
pub(crate) fn runs(flags: impl IntoIterator<Item = bool>) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut start = None;
    let mut last = 0;
    for (i, f) in flags.into_iter().enumerate() {
        last = i;
        match (f, start) {
            (true, None) => start = Some(i),
            (false, Some(s)) => {
                out.push((s, i - 1));
                start = None;
            }
            _ => {}
        }
    }
    if let Some(s) = start {
        out.push((s, last));
    }
    out
}
