//! The field path of a hand-deserialized variant, carried through serde.
//!
//! `ClipSpec` and `EnvironmentSpec` deserialize their variants by hand (see
//! `variant_from_value`), and serde lets such a `Deserialize` impl fail only with a message
//! (`serde::de::Error::custom`), so the path of the wrong field inside the variant cannot
//! travel as a value. It travels inside the message instead: [`mark`] writes the path's
//! segments as a JSON array between two U+001F marks in front of the message, and [`split`]
//! reads them back. These two functions are the only code that knows the encoding:
//! `variant_from_value` splits a nested variant's path to join it to its own, and the job
//! parser (`parse_spec`) splits serde's final error once, so no marked message reaches a user.

use anim::error::FieldPath;

/// U+001F (unit separator): never in a JSON-escaped array, never typed by a user.
const MARK: char = '\u{1f}';

/// `message` with `path` in front of it, for [`split`] to take apart.
pub(super) fn mark(path: &FieldPath, message: &str) -> String {
    let segments = serde_json::to_string(path.segments()).expect("strings and integers serialize");
    format!("{MARK}{segments}{MARK}{message}")
}

/// The path [`mark`] put in front of `message` (empty when there is none) and the message.
pub(super) fn split(message: &str) -> (FieldPath, &str) {
    let Some((segments, rest)) = message.strip_prefix(MARK).and_then(|m| m.split_once(MARK)) else {
        return (FieldPath::root(), message);
    };
    let Ok(segments) = serde_json::from_str::<Vec<serde_json::Value>>(segments) else {
        return (FieldPath::root(), message);
    };
    let path = segments.into_iter().fold(FieldPath::root(), |p, s| match s {
        serde_json::Value::Number(n) if n.is_u64() => p.index(n.as_u64().unwrap_or_default() as usize),
        serde_json::Value::String(k) => p.key(k),
        other => p.key(other.to_string()),
    });
    (path, rest)
}

#[cfg(test)]
mod tests {
    use super::*;
    use anim::error::Segment;

    #[test]
    fn a_marked_path_comes_back_with_its_structure() {
        let path = FieldPath::parse("channels[0].keys").key("odd.key").index(3);
        let text = mark(&path, "must be >= 0");
        let (back, message) = split(&text);
        assert_eq!(back, path);
        assert_eq!(message, "must be >= 0");
        assert_eq!(back.segments()[1], Segment::Index(0));
        assert_eq!(back.segments()[3], Segment::Key("odd.key".into()), "a key with a dot stays one key");
        assert_eq!(split("plain"), (FieldPath::root(), "plain"));
    }
}
