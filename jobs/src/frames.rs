//! Frame-range strings, the render-farm way: `7`, `1-48`, `1-48:2` (every 2nd frame),
//! `1-48x2` (the same, Deadline/Houdini spelling), and comma lists of those.
//! Overlapping parts and empty ranges are errors. Frames may be negative (`-5--1`).

use std::fmt;

/// An ordered, duplicate-free list of frame numbers.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FrameSet {
    frames: Vec<i64>,
    spec: String,
}

/// Why a frame-range string is not valid.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FrameRangeError(pub String);

impl fmt::Display for FrameRangeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for FrameRangeError {}

/// Parses a signed integer at the start of `s`; returns it and the rest.
fn int_prefix(s: &str) -> Option<(i64, &str)> {
    let digits_start = usize::from(s.starts_with('-'));
    let len = s[digits_start..].bytes().take_while(u8::is_ascii_digit).count();
    if len == 0 {
        return None;
    }
    let end = digits_start + len;
    s[..end].parse().ok().map(|v| (v, &s[end..]))
}

/// Upper bound on the frames one spec may name, so a typo like `1-999999999` is refused
/// instead of allocating gigabytes.
pub(crate) const MAX_FRAMES: usize = 1_000_000;

impl FrameSet {
    /// Parses a frame-range string (see the module docs); the error says what is wrong.
    pub fn parse(spec: &str) -> Result<FrameSet, FrameRangeError> {
        let err = |m: String| Err(FrameRangeError(m));
        if spec.trim().is_empty() {
            return err("the frame range is empty".into());
        }
        let mut parts: Vec<(i64, i64, i64, &str)> = Vec::new();
        for raw in spec.split(',') {
            let part = raw.trim();
            let Some((start, rest)) = int_prefix(part) else {
                return err(format!("'{part}' is not a frame range (expected N, A-B, A-B:S or A-BxS)"));
            };
            let (end, rest) = match rest.strip_prefix('-') {
                Some(r) => match int_prefix(r) {
                    Some(x) => x,
                    None => return err(format!("'{part}': expected a frame number after '-'")),
                },
                None => (start, rest),
            };
            let step = match rest.chars().next() {
                None => 1,
                Some(':' | 'x') => match rest[1..].parse::<i64>() {
                    Ok(s) if s > 0 => s,
                    _ => return err(format!("'{part}': the step must be a whole number > 0")),
                },
                Some(_) => return err(format!("'{part}' is not a frame range (expected N, A-B, A-B:S or A-BxS)")),
            };
            if end < start {
                return err(format!("'{part}' is an empty range: it ends before it starts"));
            }
            if ((end - start) / step) as usize >= MAX_FRAMES {
                return err(format!("'{part}' names more than {MAX_FRAMES} frames"));
            }
            parts.push((start, end, step, part));
        }
        let mut frames: Vec<(i64, usize)> = Vec::new();
        for (i, &(start, end, step, _)) in parts.iter().enumerate() {
            frames.extend((start..=end).step_by(step as usize).map(|f| (f, i)));
            if frames.len() > MAX_FRAMES {
                return err(format!("the range names more than {MAX_FRAMES} frames"));
            }
        }
        frames.sort_unstable();
        if let Some(w) = frames.windows(2).find(|w| w[0].0 == w[1].0) {
            return err(format!("'{}' and '{}' overlap at frame {}", parts[w[0].1].3, parts[w[1].1].3, w[0].0));
        }
        Ok(FrameSet { frames: frames.into_iter().map(|(f, _)| f).collect(), spec: spec.trim().to_string() })
    }

    /// The frames, in order.
    pub fn frames(&self) -> &[i64] {
        &self.frames
    }

    /// How many frames.
    pub fn len(&self) -> usize {
        self.frames.len()
    }

    /// Whether there are no frames.
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    /// The range string as given.
    pub fn spec(&self) -> &str {
        &self.spec
    }

    /// Sorted frame numbers written back as a short range string: `[1, 2, 3, 7, 9, 10]` is
    /// `1-3,7,9-10` (runs of consecutive frames; what `kinetrace merge` prints as missing).
    pub fn describe(frames: &[i64]) -> String {
        let mut parts = Vec::new();
        let mut i = 0;
        while i < frames.len() {
            let mut j = i;
            while j + 1 < frames.len() && frames[j + 1] == frames[j] + 1 {
                j += 1;
            }
            parts.push(if i == j { frames[i].to_string() } else { format!("{}-{}", frames[i], frames[j]) });
            i = j + 1;
        }
        parts.join(",")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn describe_writes_runs_back_as_ranges() {
        assert_eq!(FrameSet::describe(&[1, 2, 3, 7, 9, 10]), "1-3,7,9-10");
        assert_eq!(FrameSet::describe(&[-2, -1, 0]), "-2-0");
        assert_eq!(FrameSet::describe(&[]), "");
        let again = FrameSet::parse(&FrameSet::describe(&[1, 2, 3, 7, 9, 10])).unwrap();
        assert_eq!(again.frames(), [1, 2, 3, 7, 9, 10]);
    }

    fn frames(s: &str) -> Vec<i64> {
        FrameSet::parse(s).unwrap().frames().to_vec()
    }

    #[test]
    fn accepts_every_form() {
        assert_eq!(frames("7"), vec![7]);
        assert_eq!(frames("1-4"), vec![1, 2, 3, 4]);
        assert_eq!(frames("1-9:4"), vec![1, 5, 9]);
        assert_eq!(frames("1-10x3"), vec![1, 4, 7, 10]);
        assert_eq!(frames("10, 1-3"), vec![1, 2, 3, 10]);
        assert_eq!(frames("-3--1"), vec![-3, -2, -1]);
        assert_eq!(frames("0"), vec![0]);
    }

    #[test]
    fn rejects_bad_ranges_clearly() {
        let e = |s: &str| FrameSet::parse(s).unwrap_err().0;
        assert!(e("").contains("empty"));
        assert!(e("5-1").contains("ends before it starts"));
        assert!(e("1-10,5").contains("overlap at frame 5"));
        assert!(e("1-10:0").contains("step"));
        assert!(e("abc").contains("not a frame range"));
        assert!(e("1-").contains("after '-'"));
        assert!(e("1-5y2").contains("not a frame range"));
        assert!(e("1-99999999999").contains("more than"));
        // Steps that skip each other do not overlap.
        assert_eq!(frames("1-9:2,2-10:2").len(), 10);
    }
}
