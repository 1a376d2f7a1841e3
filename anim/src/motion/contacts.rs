//! Contacts and foot slide. The contacts are the joints a character stands on: for a
//! humanoid (the retargeting labeller's legs, [`crate::retarget::body`]) each ankle and toe;
//! for another skeleton the lowest leaves of its rest pose (a quadruped's four paws). A
//! contact's *sole* is its rest height above the rest pose's lowest point, so its height
//! above the floor is comparable for an ankle and a toe.
//!
//! A contact is **in contact** when low, vertically still and not fast, with hysteresis so
//! that it does not flicker: it enters below [`ENTER_HEIGHT`] with a vertical speed below
//! [`ENTER_VERTICAL`] and a horizontal one below [`ENTER_HORIZONTAL`], and leaves above the
//! looser `EXIT_*` values (all fractions of the character's size, per second for speeds;
//! vertical stillness is what biomechanics tools detect stance by, so a foot sliding
//! horizontally stays in contact while it slides). Phases shorter than
//! [`MIN_PHASE_SECONDS`] are dropped. A phase whose contact travels horizontally farther
//! than the threshold is a [`Slide`]; the travel is that of its foot's pivot (of the foot's
//! points within [`PIVOT_TOLERANCE`] of its lowest, the one that moves least: a heel rising
//! about a planted toe, or a foot turning on its heel, does not slip). Speeds and travel are
//! taken relative to the velocity all planted contacts share ([`treadmill`]), zero unless
//! the clip is an in-place cycle.

use glam::DVec3;
use serde::{Deserialize, Serialize};

use super::{MotionSeries, MotionSubject, runs};
use crate::skeleton::Skeleton;

/// The Savitzky-Golay window (seconds) that contact positions are smoothed over before
/// speeds are taken (capture noise would otherwise dominate a 120 fps difference).
pub const SMOOTHING_SECONDS: f64 = 0.1;
/// A contact enters contact below this sole height over the floor (fraction of the size).
pub const ENTER_HEIGHT: f64 = 0.06;
/// ... and leaves it above this one.
pub const EXIT_HEIGHT: f64 = 0.1;
/// Vertical speed to enter contact (sizes per second).
pub const ENTER_VERTICAL: f64 = 0.5;
/// Vertical speed that ends a contact.
pub const EXIT_VERTICAL: f64 = 1.0;
/// Horizontal speed to enter contact (sizes per second): a slide slower than this is caught.
pub const ENTER_HORIZONTAL: f64 = 0.5;
/// Horizontal speed that ends a contact (a step, not a slide).
pub const EXIT_HORIZONTAL: f64 = 1.0;
/// A contact is its foot's pivot while no other point of the foot is lower by more than
/// this (fraction of the size).
pub const PIVOT_TOLERANCE: f64 = 0.01;
/// Shortest contact phase counted (seconds).
pub const MIN_PHASE_SECONDS: f64 = 0.08;

/// One contact joint over the clip.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ContactTrack {
    /// The joint.
    pub joint: usize,
    /// Its name.
    pub name: String,
    /// Per frame, its sole's height above the floor over the size.
    pub height: Vec<f32>,
    /// Its contact phases.
    pub phases: Vec<ContactPhase>,
}

/// A run of frames in contact.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ContactPhase {
    /// First frame in contact.
    pub start: usize,
    /// Last frame in contact.
    pub end: usize,
    /// Farthest horizontal distance from where the phase started, over the size.
    pub travel: f64,
}

/// A contact phase that travelled too far.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Slide {
    /// The contact joint.
    pub joint: usize,
    /// Its name.
    pub name: String,
    /// First frame of the phase.
    pub start: usize,
    /// Last frame of the phase.
    pub end: usize,
    /// Horizontal travel over the size.
    pub distance: f64,
    /// Mean horizontal speed over the phase (sizes per second).
    pub speed: f64,
    /// The threshold it exceeded.
    pub threshold: f64,
}

/// The contact joints of `skeleton` found by structure (see the module docs), each with the
/// foot it belongs to (a humanoid's ankle and toe share one); empty when it has no legs the
/// labeller finds and no low leaves.
pub fn find_contacts(skeleton: &Skeleton, counted: Option<&[bool]>) -> Vec<(usize, usize)> {
    if let Ok(body) = crate::retarget::label(skeleton, counted) {
        let mut out = Vec::new();
        for (foot, leg) in body.legs.iter().enumerate() {
            out.push((leg.end, foot));
            if let Some(t) = leg.toe.filter(|t| *t != leg.end) {
                out.push((t, foot));
            }
        }
        return out;
    }
    let n = skeleton.len();
    let rest = crate::retarget::body::rest_positions(skeleton);
    let counts = |j: usize| counted.is_none_or(|c| c.get(j).copied().unwrap_or(false));
    let mut has_child = vec![false; n];
    for j in (0..n).filter(|&j| counts(j)) {
        let mut p = skeleton.joint(j).parent;
        while let Some(q) = p {
            if counts(q) {
                has_child[q] = true;
                break;
            }
            p = skeleton.joint(q).parent;
        }
    }
    let ys = (0..n).filter(|&j| counts(j)).map(|j| rest[j].y);
    let (lo, hi) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), y| (lo.min(y), hi.max(y)));
    if hi.partial_cmp(&lo) != Some(std::cmp::Ordering::Greater) {
        return Vec::new();
    }
    let band = 0.1 * (hi - lo);
    (0..n).filter(|&j| counts(j) && !has_child[j] && rest[j].y <= lo + band).enumerate().map(|(k, j)| (j, k)).collect()
}

/// The horizontal velocity (x, z; rig units per second) that planted contacts share: the
/// median over every contact and frame that is low and vertically still. About zero for a
/// clip that travels; the treadmill speed of an in-place cycle (a game walk whose root motion
/// is extracted), whose stance feet all move backwards at the walking speed. Contacts are
/// judged in the frame moving with it, so an in-place cycle does not slide and a slide in
/// it still does.
pub(crate) fn treadmill(
    series: &MotionSeries,
    subject: &MotionSubject,
    smoothed: &[Vec<DVec3>],
    floor: f64,
    size: f64,
) -> DVec3 {
    let fps = series.fps;
    let (mut vx, mut vz) = (Vec::new(), Vec::new());
    for (p, &sole) in smoothed.iter().zip(&subject.sole_offsets) {
        let mut on = false;
        for f in 0..p.len() {
            let v = velocity(p, f, fps);
            let h = (p[f].y - sole - floor) / size;
            let vy = v.y.abs() / size;
            on = if on { h <= EXIT_HEIGHT && vy <= EXIT_VERTICAL } else { h <= ENTER_HEIGHT && vy <= ENTER_VERTICAL };
            if on {
                vx.push(v.x);
                vz.push(v.z);
            }
        }
    }
    if vx.len() < 10 {
        return DVec3::ZERO;
    }
    let belt = DVec3::new(super::median(&mut vx.clone()), 0.0, super::median(&mut vz.clone()));
    // A treadmill moves every planted contact: most samples must share it, else (a slide
    // in a clip that mostly stands) there is none.
    let near = vx.iter().zip(&vz).filter(|(x, z)| (*x - belt.x).hypot(*z - belt.z) / size < BELT_SPREAD).count();
    if 3 * near >= 2 * vx.len() { belt } else { DVec3::ZERO }
}

/// How close (sizes per second) two thirds of the planted samples must be to the shared
/// velocity for it to be a treadmill.
pub const BELT_SPREAD: f64 = 0.25;

/// Per contact: heights and phases, from the smoothed positions, judged in the frame moving
/// with `belt` (see [`treadmill`]).
pub(crate) fn track(
    series: &MotionSeries,
    subject: &MotionSubject,
    smoothed: &[Vec<DVec3>],
    floor: f64,
    size: f64,
    belt: DVec3,
) -> Vec<ContactTrack> {
    let n = series.frames();
    let fps = series.fps;
    let min_len = ((MIN_PHASE_SECONDS * fps).ceil() as usize).max(2);
    let heights: Vec<Vec<f64>> = smoothed
        .iter()
        .zip(&subject.sole_offsets)
        .map(|(p, &sole)| p.iter().map(|q| (q.y - sole - floor) / size).collect())
        .collect();
    subject
        .contacts
        .iter()
        .enumerate()
        .zip(smoothed)
        .map(|((k, &joint), p)| {
            let height = &heights[k];
            let foot = subject.feet.get(k).copied().unwrap_or(k);
            // Per frame: the foot's pivot, of its points within PIVOT_TOLERANCE of its lowest
            // the one that moves least (a foot turning on its heel or its ball pivots there),
            // and the pivot's horizontal step relative to the treadmill.
            let same_foot: Vec<usize> =
                (0..heights.len()).filter(|&o| subject.feet.get(o).copied().unwrap_or(o) == foot).collect();
            let step = |o: usize, f: usize| {
                let d = smoothed[o][f] - smoothed[o][f - 1] - belt / fps;
                DVec3::new(d.x, 0.0, d.z)
            };
            let pivot_step: Vec<DVec3> = (0..n)
                .map(|f| {
                    if f == 0 {
                        return DVec3::ZERO;
                    }
                    let lowest = same_foot.iter().map(|&o| heights[o][f]).fold(f64::INFINITY, f64::min);
                    same_foot
                        .iter()
                        .filter(|&&o| heights[o][f] <= lowest + PIVOT_TOLERANCE)
                        .map(|&o| step(o, f))
                        .min_by(|x, y| x.length().total_cmp(&y.length()))
                        .unwrap_or(DVec3::ZERO)
                })
                .collect();
            let mut on = false;
            let flags: Vec<bool> = (0..n)
                .map(|f| {
                    let v = (velocity(p, f, fps) - belt) / size;
                    let (vy, vh) = (v.y.abs(), v.x.hypot(v.z));
                    let h = height[f];
                    on = if on {
                        h <= EXIT_HEIGHT && vy <= EXIT_VERTICAL && vh <= EXIT_HORIZONTAL
                    } else {
                        h <= ENTER_HEIGHT && vy <= ENTER_VERTICAL && vh <= ENTER_HORIZONTAL
                    };
                    on
                })
                .collect();
            let phases = runs(flags)
                .into_iter()
                .filter(|(a, b)| b - a + 1 >= min_len)
                .map(|(start, end)| {
                    // The foot's travel while this contact is planted: its pivot's steps (a
                    // heel lifting about a planted toe moves, the foot does not slip).
                    let mut moved = DVec3::ZERO;
                    let mut travel: f64 = 0.0;
                    for step in &pivot_step[start + 1..=end] {
                        moved += *step;
                        travel = travel.max(moved.length());
                    }
                    ContactPhase { start, end, travel: travel / size }
                })
                .collect();
            ContactTrack {
                joint,
                name: subject.names.get(joint).cloned().unwrap_or_default(),
                height: height.iter().map(|&h| h as f32).collect(),
                phases,
            }
        })
        .collect()
}

/// Central-difference velocity (one-sided at the ends; zero for a single frame).
pub(crate) fn velocity(p: &[DVec3], f: usize, fps: f64) -> DVec3 {
    let a = f.saturating_sub(1);
    let b = (f + 1).min(p.len().saturating_sub(1));
    if b <= a { DVec3::ZERO } else { (p[b] - p[a]) * (fps / (b - a) as f64) }
}

/// The phases that travelled farther than `max` (a fraction of the size).
pub(crate) fn slides(tracks: &[ContactTrack], max: f64, fps: f64) -> Vec<Slide> {
    let mut out = Vec::new();
    for t in tracks {
        for ph in t.phases.iter().filter(|ph| ph.travel > max) {
            let seconds = (ph.end - ph.start).max(1) as f64 / fps;
            out.push(Slide {
                joint: t.joint,
                name: t.name.clone(),
                start: ph.start,
                end: ph.end,
                distance: ph.travel,
                speed: ph.travel / seconds,
                threshold: max,
            });
        }
    }
    out.sort_by_key(|s| (s.start, s.joint));
    out
}
