//! A job's frame numbers, stored compactly: arithmetic runs `(first, count, step)`.
//!
//! A job's frames are known at submission (`1-1000000`, `1-100x2,500`), and most of them sit
//! queued for most of the job's life, so the store keeps no row for a frame until it leaves
//! that state: the job row holds its frames as runs (a few bytes for a million frames), and a
//! frame without a row is in the job's *rest state* (`queued`, or `canceled` once the job was
//! canceled). The frames table then grows only with the work done.

use serde::{Deserialize, Serialize};

/// `count` frames `first, first + step, ...`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub(crate) struct Run {
    pub(crate) first: i64,
    pub(crate) count: i64,
    pub(crate) step: i64,
}

impl Run {
    fn last(&self) -> i64 {
        self.first + (self.count - 1) * self.step
    }

    fn contains(&self, frame: i64) -> bool {
        frame >= self.first && frame <= self.last() && (frame - self.first) % self.step == 0
    }
}

/// A job's frames in increasing order, as runs.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(transparent)]
pub(crate) struct FrameList(Vec<Run>);

impl FrameList {
    /// The runs of `frames` (increasing, as a job's frame range gives them).
    pub(crate) fn new(frames: &[i64]) -> FrameList {
        let mut runs: Vec<Run> = Vec::new();
        for &f in frames {
            match runs.last_mut() {
                Some(r) if r.count == 1 && f > r.first => {
                    r.step = f - r.first;
                    r.count = 2;
                }
                Some(r) if r.count > 1 && f == r.last() + r.step => r.count += 1,
                _ => runs.push(Run { first: f, count: 1, step: 1 }),
            }
        }
        FrameList(runs)
    }

    /// How many frames.
    pub(crate) fn len(&self) -> i64 {
        self.0.iter().map(|r| r.count).sum()
    }

    pub(crate) fn contains(&self, frame: i64) -> bool {
        self.0.iter().any(|r| r.contains(frame))
    }

    /// Every frame, in order.
    pub(crate) fn iter(&self) -> impl Iterator<Item = i64> + '_ {
        self.0.iter().flat_map(|r| (0..r.count).map(move |i| r.first + i * r.step))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_round_trip_through_runs_and_a_million_frames_is_one_run() {
        for frames in [vec![], vec![7], vec![1, 2, 3, 10, 12, 14, 15], vec![1, 3, 5, 100], vec![-5, 0, 5, 6]] {
            let l = FrameList::new(&frames);
            assert_eq!(l.iter().collect::<Vec<_>>(), frames);
            assert_eq!(l.len(), frames.len() as i64);
            for f in -10..120 {
                assert_eq!(l.contains(f), frames.contains(&f), "{frames:?} {f}");
            }
        }
        let million: Vec<i64> = (1..=1_000_000).collect();
        let l = FrameList::new(&million);
        assert_eq!(l.0.len(), 1);
        assert!(serde_json::to_string(&l).unwrap().len() < 50);
    }
}
