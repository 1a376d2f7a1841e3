//! Splitting a job's frames into the chunks a farm runs as tasks, and writing frame lists
//! back in the dialects the farms read.
//!
//! A chunk is `size` consecutive frames *of the job's list* (Deadline's "frames per task",
//! Flamenco's `chunk_size`): a job `1-48:2` in chunks of 4 gives `1-7:2`, `9-15:2`, ...,
//! and only the last chunk may be shorter. Every frame is in exactly one chunk, in order.

use jobs::FrameSet;

/// One task's share of the frames.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Chunk {
    /// Position of the chunk (0-based): a Slurm array index or a Kubernetes completion index.
    pub index: usize,
    /// The chunk's frames, in order (never empty).
    pub frames: Vec<i64>,
    /// The frames as a `--frames` argument (`1-7:2`), see [`compact_spec`].
    pub spec: String,
}

impl Chunk {
    /// The chunk's first frame.
    pub fn first(&self) -> i64 {
        self.frames[0]
    }

    /// The chunk's last frame.
    pub fn last(&self) -> i64 {
        self.frames[self.frames.len() - 1]
    }
}

/// The chunks of `frames`, `size` frames each (the last one may hold fewer).
/// `size` must be at least 1 (the callers validate it).
pub fn plan_chunks(frames: &FrameSet, size: usize) -> Vec<Chunk> {
    assert!(size >= 1, "chunk size must be at least 1");
    frames
        .frames()
        .chunks(size)
        .enumerate()
        .map(|(index, f)| Chunk { index, frames: f.to_vec(), spec: compact_spec(f) })
        .collect()
}

/// A sorted, duplicate-free frame list written as the shortest obvious range string that
/// kinetrace, Open Job Description and Deadline all read: runs of three or more frames
/// with one step become `a-b` or `a-b:s`, two neighbours `a-b`, the rest single frames,
/// joined by commas. `[1, 3, 5, 6, 10]` gives `1-5:2,6,10`.
pub fn compact_spec(frames: &[i64]) -> String {
    let mut parts = Vec::new();
    let mut i = 0;
    while i < frames.len() {
        let start = frames[i];
        // The longest run from i with the step of its first gap.
        let mut j = i;
        if i + 1 < frames.len() {
            let step = frames[i + 1] - start;
            while j + 1 < frames.len() && frames[j + 1] - frames[j] == step {
                j += 1;
            }
            let len = j - i + 1;
            if len >= 3 || (len == 2 && step == 1) {
                let end = frames[j];
                parts.push(if step == 1 { format!("{start}-{end}") } else { format!("{start}-{end}:{step}") });
                i = j + 1;
                continue;
            }
        }
        parts.push(start.to_string());
        i += 1;
    }
    parts.join(",")
}

/// The frames in Flamenco's grammar, which has no steps: contiguous runs `a-b` and single
/// frames, comma-separated (`1-48:2` becomes `1,3,5,...`). Its `frameChunker` reads this.
pub fn contiguous_spec(frames: &[i64]) -> String {
    FrameSet::describe(frames)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn set(s: &str) -> FrameSet {
        FrameSet::parse(s).unwrap()
    }

    #[test]
    fn chunks_cover_every_frame_once_in_order() {
        for (spec, size) in [("1-24", 8), ("1-25", 8), ("1-48:2", 4), ("-3-3", 2), ("7", 5), ("1-5,10,20-22", 3)] {
            let frames = set(spec);
            let chunks = plan_chunks(&frames, size);
            let joined: Vec<i64> = chunks.iter().flat_map(|c| c.frames.clone()).collect();
            assert_eq!(joined, frames.frames(), "{spec} / {size}");
            for (i, c) in chunks.iter().enumerate() {
                assert_eq!(c.index, i);
                assert!(c.frames.len() <= size && !c.frames.is_empty());
                if i + 1 < chunks.len() {
                    assert_eq!(c.frames.len(), size, "only the last chunk may be short");
                }
                // The spec names exactly the chunk's frames.
                assert_eq!(set(&c.spec).frames(), c.frames.as_slice(), "{}", c.spec);
            }
        }
    }

    #[test]
    fn chunk_specs_are_compact() {
        let specs: Vec<String> = plan_chunks(&set("1-48:2"), 4).into_iter().map(|c| c.spec).collect();
        assert_eq!(specs[0], "1-7:2");
        assert_eq!(specs[5], "41-47:2");
        assert_eq!(
            plan_chunks(&set("1-10"), 4).iter().map(|c| c.spec.as_str()).collect::<Vec<_>>(),
            ["1-4", "5-8", "9-10"]
        );
        assert_eq!(compact_spec(&[1, 3, 5, 6, 10]), "1-5:2,6,10");
        assert_eq!(compact_spec(&[1, 3]), "1,3");
        assert_eq!(compact_spec(&[-2, -1]), "-2--1");
        assert_eq!(compact_spec(&[4]), "4");
    }

    #[test]
    fn contiguous_specs_have_no_steps() {
        assert_eq!(contiguous_spec(set("1-9:2").frames()), "1,3,5,7,9");
        assert_eq!(contiguous_spec(set("1-4,6,8-9").frames()), "1-4,6,8-9");
        assert_eq!(contiguous_spec(&[-3, -2, 5]), "-3--2,5");
    }
}
