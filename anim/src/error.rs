//! The one error type of `anim`: bad input, located as precisely as the input allows.
//!
//! An [`Error`] keeps its parts apart (what kind of problem, the file, the line, the
//! [`FieldPath`], the sentence, the underlying error) so that each front end words them its
//! own way: the CLI prints `file:line: field: message`, the REST API sends every part as a
//! JSON member. `jobs` reuses this type for each problem of a job.

mod field_path;

use std::fmt;
use std::path::{Path, PathBuf};
use std::sync::Arc;

pub use field_path::{FieldPath, Segment};

/// What kind of problem an [`Error`] is; front ends may choose words or codes by it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum ErrorKind {
    /// A file cannot be read (missing, no permission, a folder).
    Io,
    /// The text is not well-formed in its format (JSON syntax, BVH tokens).
    Syntax,
    /// The document is well-formed but has the wrong shape: a value of the wrong type, an
    /// unknown or a missing field.
    Shape,
    /// A value of the right type that is impossible (a negative time, a zero-length axis).
    InvalidValue,
    /// A name or index that refers to nothing: no such joint, animation, camera or file.
    NotFound,
    /// Valid input that this implementation does not handle (a glTF extension, a sparse
    /// accessor kind).
    Unsupported,
    /// Two inputs that do not fit each other: a clip for another rig, a value for a joint of
    /// another type.
    Mismatch,
}

impl ErrorKind {
    /// The kind as a lowercase word (`invalid_value`), as the REST API sends it.
    pub fn as_str(self) -> &'static str {
        match self {
            ErrorKind::Io => "io",
            ErrorKind::Syntax => "syntax",
            ErrorKind::Shape => "shape",
            ErrorKind::InvalidValue => "invalid_value",
            ErrorKind::NotFound => "not_found",
            ErrorKind::Unsupported => "unsupported",
            ErrorKind::Mismatch => "mismatch",
        }
    }
}

impl fmt::Display for ErrorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// The error beneath an [`Error`] (an `io::Error`, a `serde_json::Error`), shared so that
/// the error stays `Clone`. It derefs to the error itself, so that
/// [`std::error::Error::source`] gives the `io::Error` (downcastable), not a wrapper.
#[derive(Debug, Clone)]
pub struct Source(Arc<dyn std::error::Error + Send + Sync + 'static>);

impl std::ops::Deref for Source {
    type Target = dyn std::error::Error + Send + Sync + 'static;

    fn deref(&self) -> &Self::Target {
        &*self.0
    }
}

/// Bad input to `anim`: a file that cannot be read or parsed, a field with an impossible
/// value, a clip that does not fit its rig. Displayed as `file:line: field: message` with
/// whichever parts are known; the kind and the source are not part of the sentence.
#[derive(Debug, Clone, thiserror::Error)]
#[non_exhaustive]
pub struct Error {
    /// What kind of problem this is.
    pub kind: ErrorKind,
    /// The file the input came from; None for in-memory input or when not yet known.
    pub file: Option<PathBuf>,
    /// 1-based line in `file` (text formats such as BVH); None when not known.
    pub line: Option<usize>,
    /// Path of the field inside the document, e.g. `channels[2].keys[3].time`; empty when
    /// the problem is not about one field.
    pub field: FieldPath,
    /// What was wrong, as a sentence for the user.
    pub message: String,
    /// The underlying error, when there is one (see [`std::error::Error::source`]).
    #[source]
    pub source: Option<Source>,
}

/// `Result` with [`Error`] as the default error type.
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    /// An [`ErrorKind::InvalidValue`] error with only a message; locate it with
    /// [`Error::in_file`], [`Error::at_line`], [`Error::under`], or give its kind with
    /// [`Error::kind`].
    pub fn new(message: impl Into<String>) -> Self {
        Error {
            kind: ErrorKind::InvalidValue,
            file: None,
            line: None,
            field: FieldPath::root(),
            message: message.into(),
            source: None,
        }
    }

    /// An error about the field at path `field` (e.g. `goals[1].weight`).
    pub fn field(field: impl Into<FieldPath>, message: impl Into<String>) -> Self {
        Error { field: field.into(), ..Error::new(message) }
    }

    /// An [`ErrorKind::NotFound`] error: `field` names something that does not exist.
    pub fn not_found(field: impl Into<FieldPath>, message: impl Into<String>) -> Self {
        Error::field(field, message).kind(ErrorKind::NotFound)
    }

    /// Sets the kind.
    pub fn kind(mut self, kind: ErrorKind) -> Self {
        self.kind = kind;
        self
    }

    /// Sets the underlying error.
    pub fn with_source(mut self, source: impl std::error::Error + Send + Sync + 'static) -> Self {
        self.source = Some(Source(Arc::new(source)));
        self
    }

    /// Names the file the error is in, unless it already names one (the innermost file wins).
    pub fn in_file(mut self, file: &Path) -> Self {
        if self.file.is_none() {
            self.file = Some(file.to_path_buf());
        }
        self
    }

    /// Sets the 1-based line the error is on.
    pub fn at_line(mut self, line: usize) -> Self {
        self.line = Some(line);
        self
    }

    /// Puts `prefix` in front of the field path: `keys[3].time` becomes `clip.keys[3].time`.
    pub fn under(mut self, prefix: impl Into<FieldPath>) -> Self {
        self.field = std::mem::take(&mut self.field).under(&prefix.into());
        self
    }

    /// Puts `context` in front of the message (`mesh 'arm'`: `...` ), for a caller that knows
    /// what the inner error was about but has no field path for it.
    pub fn context(mut self, context: impl fmt::Display) -> Self {
        self.message = format!("{context}: {}", self.message);
        self
    }

    /// An error from reading `file` from disk.
    pub fn io(file: &Path, err: std::io::Error) -> Self {
        Error::new(format!("cannot read the file: {err}")).kind(ErrorKind::Io).in_file(file).with_source(err)
    }

    /// A serde_json error with its field path (from `serde_path_to_error`).
    pub fn json(file: Option<&Path>, err: serde_path_to_error::Error<serde_json::Error>) -> Self {
        let field = FieldPath::from(err.path());
        let inner = err.into_inner();
        let kind = match inner.classify() {
            serde_json::error::Category::Io => ErrorKind::Io,
            serde_json::error::Category::Syntax | serde_json::error::Category::Eof => ErrorKind::Syntax,
            serde_json::error::Category::Data => ErrorKind::Shape,
        };
        let mut e = Error::field(field, clean_serde_message(&inner.to_string())).kind(kind);
        if inner.line() > 0 && !inner.is_data() {
            e.line = Some(inner.line());
        }
        if let Some(file) = file {
            e = e.in_file(file);
        }
        e.with_source(inner)
    }
}

/// Equal when every part but the source is (sources are errors of any type).
impl PartialEq for Error {
    fn eq(&self, other: &Self) -> bool {
        (self.kind, &self.file, self.line, &self.field, &self.message)
            == (other.kind, &other.file, other.line, &other.field, &other.message)
    }
}

/// serde_json appends " at line L column C" to its messages; we report the location ourselves.
pub fn clean_serde_message(msg: &str) -> String {
    match msg.rfind(" at line ") {
        Some(i) => msg[..i].to_string(),
        None => msg.to_string(),
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if let Some(file) = &self.file {
            write!(f, "{}", file.display())?;
            if let Some(line) = self.line {
                write!(f, ":{line}")?;
            }
            write!(f, ": ")?;
        } else if let Some(line) = self.line {
            write!(f, "line {line}: ")?;
        }
        if !self.field.is_empty() {
            write!(f, "{}: ", self.field)?;
        }
        write!(f, "{}", self.message)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::error::Error as _;

    #[test]
    fn display_joins_the_known_parts() {
        let e = Error::field("keys[3].time", "must be >= 0").under("clip").in_file(Path::new("job.json"));
        assert_eq!(e.to_string(), "job.json: clip.keys[3].time: must be >= 0");
        let e = Error::new("unexpected end of file").in_file(Path::new("a.bvh")).at_line(12);
        assert_eq!(e.to_string(), "a.bvh:12: unexpected end of file");
        assert_eq!(Error::field("[2]", "bad").under("joints").to_string(), "joints[2]: bad");
        assert_eq!(Error::new("bad").under("joints").to_string(), "joints: bad");
    }

    #[test]
    fn the_parts_stay_apart() {
        let e = Error::not_found("channels[0].joint", "the rig has no joint named 'elbow'").under("clip");
        assert_eq!(e.kind, ErrorKind::NotFound);
        assert_eq!(e.field.segments()[..2], [Segment::Key("clip".into()), Segment::Key("channels".into())]);
        assert_eq!(e.field.segments()[2], Segment::Index(0));
        assert_eq!(e.message, "the rig has no joint named 'elbow'");
        assert_eq!(Error::new("x").kind, ErrorKind::InvalidValue);
    }

    #[test]
    fn io_and_json_errors_keep_their_source() {
        let missing = Path::new("/nonexistent/clip.json");
        let io = std::fs::read(missing).unwrap_err();
        let e = Error::io(missing, io);
        assert_eq!(e.kind, ErrorKind::Io);
        let source = e.source().expect("the io error is the source");
        assert_eq!(source.downcast_ref::<std::io::Error>().map(|e| e.kind()), Some(std::io::ErrorKind::NotFound));
        assert!(e.to_string().starts_with("/nonexistent/clip.json: cannot read the file: "), "{e}");

        let de = &mut serde_json::Deserializer::from_str("{\n \"a\": [1,\n 2 x");
        let err = serde_path_to_error::deserialize::<_, serde_json::Value>(de).unwrap_err();
        let e = Error::json(Some(Path::new("doc.json")), err);
        assert_eq!((e.kind, e.line), (ErrorKind::Syntax, Some(3)));
        assert!(e.source().unwrap().to_string().contains("line 3"), "{:?}", e.source());
        assert!(!e.message.contains(" at line "), "{}", e.message);

        let de = &mut serde_json::Deserializer::from_str(r#"{"w": "x"}"#);
        #[derive(serde::Deserialize, Debug)]
        #[allow(dead_code)]
        struct W {
            w: f64,
        }
        let e = Error::json(None, serde_path_to_error::deserialize::<_, W>(de).unwrap_err());
        assert_eq!((e.kind, e.field.to_string(), e.line), (ErrorKind::Shape, "w".to_string(), None));
    }

    #[test]
    fn clones_share_the_source() {
        let e = Error::io(Path::new("x"), std::io::Error::other("boom"));
        let c = e.clone();
        assert_eq!(c, e);
        assert_eq!(c.source().unwrap().to_string(), "boom");
    }
}
