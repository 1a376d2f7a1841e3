//! Where a value sits inside a document: a list of object keys and array indices, written
//! `channels[2].keys[3].time`.

use std::fmt;

/// One step into a document: an object's key or an array's index.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub enum Segment {
    /// An object member, `time` in `keys[3].time`.
    Key(String),
    /// An array element (0-based), `3` in `keys[3].time`.
    Index(usize),
}

/// The path of a field inside a document, outermost first. Empty when the error is about the
/// document as a whole. Displayed as `a.b[2].c`.
#[derive(Debug, Clone, Default, PartialEq, Eq, Hash)]
pub struct FieldPath(Vec<Segment>);

impl FieldPath {
    /// The empty path: the document itself.
    pub fn root() -> Self {
        FieldPath(Vec::new())
    }

    /// Parses the written form `a.b[2].c` that code writes literally (`"goals[1].weight"`).
    /// Every `[n]` with a decimal `n` is an index, every other part between dots a key.
    pub fn parse(text: &str) -> Self {
        let mut segments = Vec::new();
        for part in text.split('.').filter(|p| !p.is_empty()) {
            let (key, mut rest) = match part.find('[') {
                Some(i) => (&part[..i], &part[i..]),
                None => (part, ""),
            };
            if !key.is_empty() {
                segments.push(Segment::Key(key.to_string()));
            }
            while let Some(inner) = rest.strip_prefix('[') {
                let Some(end) = inner.find(']') else {
                    segments.push(Segment::Key(rest.to_string()));
                    break;
                };
                match inner[..end].parse() {
                    Ok(i) => segments.push(Segment::Index(i)),
                    Err(_) => segments.push(Segment::Key(inner[..end].to_string())),
                }
                rest = &inner[end + 1..];
            }
        }
        FieldPath(segments)
    }

    /// This path with the key `key` appended.
    pub fn key(mut self, key: impl Into<String>) -> Self {
        self.0.push(Segment::Key(key.into()));
        self
    }

    /// This path with the index `index` appended.
    pub fn index(mut self, index: usize) -> Self {
        self.0.push(Segment::Index(index));
        self
    }

    /// `prefix` followed by this path: `keys[3].time` under `clip` is `clip.keys[3].time`.
    pub fn under(mut self, prefix: &FieldPath) -> Self {
        let mut segments = prefix.0.clone();
        segments.append(&mut self.0);
        FieldPath(segments)
    }

    /// The segments, outermost first.
    pub fn segments(&self) -> &[Segment] {
        &self.0
    }

    /// Whether the path is the document itself.
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    /// Whether the path starts with `prefix`'s segments.
    pub fn starts_with(&self, prefix: &FieldPath) -> bool {
        self.0.starts_with(&prefix.0)
    }

    /// The path with its first `n` segments replaced by `with`'s (`clip.x` becomes
    /// `clip.base.x` when `n` is 1 and `with` is `clip.base`).
    pub fn replace_prefix(&self, n: usize, with: &FieldPath) -> Self {
        let mut segments = with.0.clone();
        segments.extend(self.0.iter().skip(n).cloned());
        FieldPath(segments)
    }
}

impl From<&str> for FieldPath {
    fn from(text: &str) -> Self {
        FieldPath::parse(text)
    }
}

impl From<String> for FieldPath {
    fn from(text: String) -> Self {
        FieldPath::parse(&text)
    }
}

impl From<&String> for FieldPath {
    fn from(text: &String) -> Self {
        FieldPath::parse(text)
    }
}

impl From<&serde_path_to_error::Path> for FieldPath {
    fn from(path: &serde_path_to_error::Path) -> Self {
        use serde_path_to_error::Segment as S;
        FieldPath(
            path.iter()
                .filter_map(|s| match s {
                    S::Seq { index } => Some(Segment::Index(*index)),
                    S::Map { key } => Some(Segment::Key(key.clone())),
                    S::Enum { variant } => Some(Segment::Key(variant.clone())),
                    S::Unknown => None,
                })
                .collect(),
        )
    }
}

impl fmt::Display for FieldPath {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, s) in self.0.iter().enumerate() {
            match s {
                Segment::Key(k) if i == 0 => write!(f, "{k}")?,
                Segment::Key(k) => write!(f, ".{k}")?,
                Segment::Index(n) => write!(f, "[{n}]")?,
            }
        }
        Ok(())
    }
}

impl serde::Serialize for Segment {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Segment::Key(k) => s.serialize_str(k),
            Segment::Index(i) => s.serialize_u64(*i as u64),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parse_and_display_round_trip_keys_and_indices() {
        let p = FieldPath::parse("channels[2].keys[3].time");
        assert_eq!(
            p.segments(),
            [
                Segment::Key("channels".into()),
                Segment::Index(2),
                Segment::Key("keys".into()),
                Segment::Index(3),
                Segment::Key("time".into())
            ]
        );
        assert_eq!(p.to_string(), "channels[2].keys[3].time");
        assert_eq!(FieldPath::parse("[2]").to_string(), "[2]");
        assert_eq!(FieldPath::parse("m[0][1]").segments().len(), 3);
        assert!(FieldPath::parse("").is_empty());
    }

    #[test]
    fn built_paths_nest_under_a_prefix() {
        let inner = FieldPath::root().index(2).key("joint");
        assert_eq!(inner.to_string(), "[2].joint");
        let p = inner.under(&FieldPath::parse("clip.channels"));
        assert_eq!(p.to_string(), "clip.channels[2].joint");
        assert!(p.starts_with(&"clip".into()));
        assert_eq!(p.replace_prefix(1, &"clip.base".into()).to_string(), "clip.base.channels[2].joint");
    }

    #[test]
    fn serde_paths_keep_their_structure() {
        #[derive(serde::Deserialize, Debug)]
        #[allow(dead_code)]
        struct Doc {
            items: Vec<Item>,
        }
        #[derive(serde::Deserialize, Debug)]
        #[allow(dead_code)]
        struct Item {
            w: f64,
        }
        let de = &mut serde_json::Deserializer::from_str(r#"{"items": [{"w": 1}, {"w": "x"}]}"#);
        let err = serde_path_to_error::deserialize::<_, Doc>(de).unwrap_err();
        let p = FieldPath::from(err.path());
        assert_eq!(p.segments(), [Segment::Key("items".into()), Segment::Index(1), Segment::Key("w".into())]);
    }
}
