//! `expect_failing` of a golden case: the checks a case exists to show failing, and on
//! which frames.
//!
//! Two forms, both in `case.json`:
//!
//! * a list, `["local_volume", "cross_section"]`: each check fails on every frame of the case;
//! * a map from check to frames, `{"intersection": "9-10"}` (the job spec's range syntax):
//!   the check fails on those frames and passes on the others; `"*"` is every frame.
//!
//! `check` fails a frame where an expected check passes, and lists the failures it expected
//! as such; `bless` refuses frames whose checks fail unexpectedly unless told
//! `--accept-failing`, which records exactly those checks and frames here.

use std::collections::BTreeMap;
use std::fmt;

use serde::de::{self, MapAccess, SeqAccess, Visitor};
use serde::{Deserialize, Deserializer, Serialize, Serializer};

use jobs::CheckName;
use jobs::FrameSet;

/// The failures a case expects: per check, every frame (`None`) or these frames.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ExpectFailing {
    checks: BTreeMap<CheckName, Option<FrameSet>>,
}

impl ExpectFailing {
    /// Every check on every frame (the list form).
    pub fn every_frame(checks: impl IntoIterator<Item = CheckName>) -> Self {
        ExpectFailing { checks: checks.into_iter().map(|c| (c, None)).collect() }
    }

    /// Per check, its frames (the map form).
    pub fn per_frame(checks: impl IntoIterator<Item = (CheckName, FrameSet)>) -> Self {
        ExpectFailing { checks: checks.into_iter().map(|(c, f)| (c, Some(f))).collect() }
    }

    /// Per check, every frame (`None`) or these frames.
    pub fn from_entries(checks: BTreeMap<CheckName, Option<FrameSet>>) -> Self {
        ExpectFailing { checks }
    }

    /// No check is expected to fail.
    pub fn is_empty(&self) -> bool {
        self.checks.is_empty()
    }

    /// Whether `check` is expected to fail on `frame`.
    pub fn expects(&self, check: CheckName, frame: i64) -> bool {
        match self.checks.get(&check) {
            None => false,
            Some(None) => true,
            Some(Some(frames)) => frames.frames().contains(&frame),
        }
    }

    /// The checks expected to fail on `frame`.
    pub fn checks_at(&self, frame: i64) -> Vec<CheckName> {
        self.checks.keys().copied().filter(|c| self.expects(*c, frame)).collect()
    }

    /// Each check with its frames (`None`: every frame), in report order.
    pub fn entries(&self) -> impl Iterator<Item = (CheckName, Option<&FrameSet>)> {
        self.checks.iter().map(|(c, f)| (*c, f.as_ref()))
    }
}

impl Serialize for ExpectFailing {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        if self.checks.values().all(Option::is_none) {
            s.collect_seq(self.checks.keys())
        } else {
            // A check on every frame has no range of its own in the map form; it cannot be
            // mixed with per-frame checks, so `--accept-failing` writes their frames out.
            s.collect_map(self.checks.iter().map(|(c, f)| (c, f.as_ref().map(FrameSet::spec).unwrap_or("*"))))
        }
    }
}

/// A frame range as the map form's value: parsed where it is read, so its error carries the
/// path `expect_failing.<check>`.
struct Frames(Option<FrameSet>);

impl<'de> Deserialize<'de> for Frames {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        if s.trim() == "*" {
            return Ok(Frames(None));
        }
        FrameSet::parse(&s).map(|f| Frames(Some(f))).map_err(|e| de::Error::custom(format!("frames {s:?}: {e}")))
    }
}

impl<'de> Deserialize<'de> for ExpectFailing {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = ExpectFailing;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str(
                    "a list of check names (failing on every frame) or a map from check name to frames, e.g. {\"intersection\": \"9-10\"}",
                )
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<ExpectFailing, A::Error> {
                let mut checks = BTreeMap::new();
                while let Some(c) = seq.next_element::<CheckName>()? {
                    checks.insert(c, None);
                }
                Ok(ExpectFailing { checks })
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<ExpectFailing, A::Error> {
                let mut checks = BTreeMap::new();
                // Keys as text, so that an error in the value carries the key in its path.
                while let Some(name) = map.next_key::<String>()? {
                    let Frames(f) = map.next_value()?;
                    let c = CheckName::parse(&name).ok_or_else(|| {
                        let names: Vec<&str> = CheckName::ALL.iter().map(|c| c.as_str()).collect();
                        de::Error::custom(format!("{name:?} is no check (checks: {})", names.join(", ")))
                    })?;
                    if checks.insert(c, f).is_some() {
                        return Err(de::Error::custom(format!("check {c} is named twice")));
                    }
                }
                Ok(ExpectFailing { checks })
            }
        }
        d.deserialize_any(V)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(s: &str) -> Result<ExpectFailing, String> {
        let de = &mut serde_json::Deserializer::from_str(s);
        serde_path_to_error::deserialize(de).map_err(|e| format!("{}: {}", e.path(), e.inner()))
    }

    #[test]
    fn the_list_means_every_frame_and_the_map_names_frames() {
        let every = parse(r#"["local_volume", "cross_section"]"#).unwrap();
        assert!(every.expects(CheckName::LocalVolume, 1) && every.expects(CheckName::CrossSection, 99));
        assert!(!every.expects(CheckName::Intersection, 1));
        let some = parse(r#"{"intersection": "9-10", "joint_limits": "*"}"#).unwrap();
        assert!(some.expects(CheckName::Intersection, 9) && some.expects(CheckName::Intersection, 10));
        assert!(!some.expects(CheckName::Intersection, 8));
        assert!(some.expects(CheckName::JointLimits, 8));
        assert_eq!(some.checks_at(9), [CheckName::JointLimits, CheckName::Intersection]);
        assert_eq!(serde_json::to_string(&every).unwrap(), r#"["local_volume","cross_section"]"#);
        assert_eq!(serde_json::to_string(&some).unwrap(), r#"{"joint_limits":"*","intersection":"9-10"}"#);
        assert_eq!(parse(&serde_json::to_string(&some).unwrap()).unwrap(), some);
    }

    #[test]
    fn wrong_names_and_frames_carry_their_path() {
        let e = parse(r#"["local_volume", "local_volumes"]"#).unwrap_err();
        assert!(e.starts_with("[1]: ") && e.contains("local_volumes"), "{e}");
        let e = parse(r#"{"intersection": "10-9"}"#).unwrap_err();
        assert!(e.starts_with("intersection: frames \"10-9\""), "{e}");
        let e = parse(r#"{"intersections": "1"}"#).unwrap_err();
        assert!(e.contains("intersections"), "{e}");
        let e = parse("3").unwrap_err();
        assert!(e.contains("a list of check names"), "{e}");
    }
}
