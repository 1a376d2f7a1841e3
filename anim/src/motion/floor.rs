//! The floor: its height, where the character goes through it, and where it hovers.
//!
//! * **Height.** Given by the job, else estimated: the median, over the frames where some
//!   contact is vertically still (smoothed vertical speed below [`STILL_SPEED`]: an in-place
//!   cycle's planted feet move horizontally), of the character's lowest
//!   point on that frame (the skin's lowest vertex, else the lowest contact sole). A sunk
//!   stretch or a jump moves only its own frames, so the lowest point over the clip is not
//!   taken for the floor when the feet go through it.
//! * **Below the floor.** Frames whose lowest point is deeper than the threshold.
//! * **Hovering.** Airborne frames (lowest point more than [`AIRBORNE_HEIGHT`] above the
//!   floor, no contact in contact) for longer than `hover_seconds`, over which the root's
//!   height does not fall like a body in flight: a least-squares parabola through it must
//!   curve down at least [`MIN_FALL`] of gravity. Gravity in sizes is 9.81 m/s^2 over a
//!   0.9 m leg ([`GRAVITY`]), so a jump or a run's flight phase passes and a character held
//!   up does not. (A clip that is raised on every frame has a raised floor estimate: give
//!   `floor_height` to test it.)

use glam::DVec3;
use serde::{Deserialize, Serialize};

use super::{ContactTrack, MotionSeries, MotionSubject, median, runs};

/// A contact is vertically still below this smoothed vertical speed (sizes per second).
pub const STILL_SPEED: f64 = 0.3;
/// Airborne: the lowest point more than this above the floor (fraction of the size).
pub const AIRBORNE_HEIGHT: f64 = 0.08;
/// Gravity in sizes per second squared: 9.81 m/s^2 over a 0.9 m leg.
pub const GRAVITY: f64 = 9.81 / 0.9;
/// The least downward curvature of a flight, as a fraction of gravity.
pub const MIN_FALL: f64 = 0.3;

/// Where the floor height came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FloorSource {
    /// The job gave it.
    Given,
    /// The median lowest point over the frames where a contact is still.
    StillContacts,
    /// No contact is ever still: the median lowest point over every frame.
    AllFrames,
}

/// The floor check's findings and the series its plot draws.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FloorReport {
    /// The floor's height (rig units).
    pub height: f64,
    /// Where it came from.
    pub source: FloorSource,
    /// The lowest point is the skin's (else the contact soles').
    pub from_skin: bool,
    /// Per frame, the lowest point's height above the floor over the size.
    pub clearance: Vec<f32>,
    /// The depth threshold (fraction of the size).
    pub threshold: f64,
    /// Stretches below the floor.
    pub penetrations: Vec<Penetration>,
    /// Stretches hovering.
    pub hovers: Vec<Hover>,
}

/// A stretch of frames below the floor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Penetration {
    /// First frame.
    pub start: usize,
    /// Last frame.
    pub end: usize,
    /// The deepest frame.
    pub frame: usize,
    /// Its depth over the size.
    pub depth: f64,
    /// What is lowest there: `skin`, or the contact joint's name.
    pub subject: String,
}

/// A stretch of frames airborne without falling.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Hover {
    /// First frame.
    pub start: usize,
    /// Last frame.
    pub end: usize,
    /// Mean clearance over the size.
    pub height: f64,
    /// The root height's fitted downward acceleration as a fraction of gravity (about 1 in
    /// flight, about 0 when held up).
    pub fall: f64,
}

/// Per frame: the lowest point's height (rig units) and what it is (`None`: the skin).
fn lowest(series: &MotionSeries, subject: &MotionSubject, f: usize) -> (f64, Option<usize>) {
    if let Some(&h) = series.lowest.get(f) {
        return (h, None);
    }
    subject
        .contacts
        .iter()
        .zip(&subject.sole_offsets)
        .map(|(&c, &sole)| (series.position(f, c).y - sole, Some(c)))
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .unwrap_or((f64::NAN, None))
}

/// The estimated floor height (see the module docs).
pub(crate) fn estimate(
    series: &MotionSeries,
    subject: &MotionSubject,
    smoothed: &[Vec<DVec3>],
    size: f64,
) -> (f64, FloorSource) {
    let n = series.frames();
    let still =
        |f: usize| smoothed.iter().any(|p| super::contacts::velocity(p, f, series.fps).y.abs() / size < STILL_SPEED);
    let mut at_rest: Vec<f64> =
        (0..n).filter(|&f| still(f)).map(|f| lowest(series, subject, f).0).filter(|h| h.is_finite()).collect();
    if !at_rest.is_empty() {
        return (median(&mut at_rest), FloorSource::StillContacts);
    }
    let mut all: Vec<f64> = (0..n).map(|f| lowest(series, subject, f).0).filter(|h| h.is_finite()).collect();
    let h = median(&mut all);
    (if h.is_finite() { h } else { 0.0 }, FloorSource::AllFrames)
}

/// Penetrations and hovering against the floor at `height`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn check(
    series: &MotionSeries,
    subject: &MotionSubject,
    contacts: &[ContactTrack],
    height: f64,
    source: FloorSource,
    max: f64,
    hover_seconds: f64,
    size: f64,
) -> FloorReport {
    let n = series.frames();
    let low: Vec<(f64, Option<usize>)> = (0..n).map(|f| lowest(series, subject, f)).collect();
    let clearance: Vec<f64> = low.iter().map(|(h, _)| (h - height) / size).collect();
    let name = |c: Option<usize>| match c {
        None => "skin".to_string(),
        Some(j) => subject.names.get(j).cloned().unwrap_or_default(),
    };
    let penetrations = runs(clearance.iter().map(|c| -c > max))
        .into_iter()
        .map(|(start, end)| {
            let frame = (start..=end).min_by(|a, b| clearance[*a].total_cmp(&clearance[*b])).unwrap_or(start);
            Penetration { start, end, frame, depth: -clearance[frame], subject: name(low[frame].1) }
        })
        .collect();
    let in_contact = |f: usize| contacts.iter().any(|t| t.phases.iter().any(|p| p.start <= f && f <= p.end));
    let min_len = ((hover_seconds.max(0.0) * series.fps).ceil() as usize).max(3);
    let hovers = runs((0..n).map(|f| clearance[f] > AIRBORNE_HEIGHT && !in_contact(f)))
        .into_iter()
        .filter(|(a, b)| b - a + 1 >= min_len)
        .filter_map(|(start, end)| {
            let ys: Vec<f64> = (start..=end).map(|f| series.position(f, subject.root).y / size).collect();
            let fall = -2.0 * quadratic_coefficient(&ys, series.dt()) / GRAVITY;
            (fall < MIN_FALL).then(|| Hover {
                start,
                end,
                height: clearance[start..=end].iter().sum::<f64>() / (end - start + 1) as f64,
                fall,
            })
        })
        .collect();
    FloorReport {
        height,
        source,
        from_skin: !series.lowest.is_empty(),
        clearance: clearance.iter().map(|&c| c as f32).collect(),
        threshold: max,
        penetrations,
        hovers,
    }
}

/// The `t^2` coefficient of the least-squares parabola through `ys` sampled every `dt`.
/// Hand-written: the 3x3 normal equations in a centred time, solved by Cramer's rule.
pub(crate) fn quadratic_coefficient(ys: &[f64], dt: f64) -> f64 {
    let n = ys.len();
    if n < 3 {
        return 0.0;
    }
    let mid = (n - 1) as f64 / 2.0;
    let (mut s0, mut s2, mut s4, mut y0, mut y2) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for (i, y) in ys.iter().enumerate() {
        let t = (i as f64 - mid) * dt;
        s0 += 1.0;
        s2 += t * t;
        s4 += t * t * t * t;
        y0 += y;
        y2 += y * t * t;
    }
    // With centred t the odd sums vanish: [s0 s2; s2 s4] [c; a] = [y0; y2].
    let det = s0 * s4 - s2 * s2;
    if det.abs() < 1e-300 { 0.0 } else { (s0 * y2 - s2 * y0) / det }
}
