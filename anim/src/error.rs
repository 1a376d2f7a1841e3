//! The one error type of `anim`: bad input, located as precisely as the input allows.

use std::fmt;
use std::path::{Path, PathBuf};

/// Bad input to `anim`: a file that cannot be read or parsed, a field with an impossible
/// value, a clip that does not fit its rig. Displayed as
/// `file:line: field: message` with whichever parts are known.
#[derive(Debug, Clone, PartialEq)]
pub struct Error {
    /// The file the input came from; None for in-memory input or when not yet known.
    pub file: Option<PathBuf>,
    /// 1-based line in `file` (text formats such as BVH); None when not known.
    pub line: Option<usize>,
    /// Path of the field inside the document, e.g. `channels[2].keys[3].time`.
    pub field: Option<String>,
    /// What was wrong, as a sentence for the user.
    pub message: String,
}

/// `Result` with [`Error`] as the default error type.
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    /// An error with only a message; locate it with [`Error::in_file`], [`Error::at_line`],
    /// [`Error::under`].
    pub fn new(message: impl Into<String>) -> Self {
        Error { file: None, line: None, field: None, message: message.into() }
    }

    /// An error about the field at path `field` (e.g. `goals[1].weight`).
    pub fn field(field: impl Into<String>, message: impl Into<String>) -> Self {
        Error { field: Some(field.into()), ..Error::new(message) }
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
    pub fn under(mut self, prefix: &str) -> Self {
        self.field = Some(match self.field.take() {
            Some(f) if f.starts_with('[') => format!("{prefix}{f}"),
            Some(f) => format!("{prefix}.{f}"),
            None => prefix.to_string(),
        });
        self
    }

    /// An error from reading `file` from disk.
    pub fn io(file: &Path, err: &std::io::Error) -> Self {
        Error::new(format!("cannot read the file: {err}")).in_file(file)
    }

    /// A serde_json error with its field path (from `serde_path_to_error`).
    pub fn json(file: Option<&Path>, err: serde_path_to_error::Error<serde_json::Error>) -> Self {
        let path = err.path().to_string();
        let inner = err.into_inner();
        let mut e = Error::new(clean_serde_message(&inner.to_string()));
        if path != "." && !path.is_empty() {
            e.field = Some(path);
        }
        if inner.line() > 0 && !inner.is_data() {
            e.line = Some(inner.line());
        }
        if let Some(file) = file {
            e = e.in_file(file);
        }
        e
    }
}

/// serde_json appends " at line L column C" to its messages; we report the location ourselves.
fn clean_serde_message(msg: &str) -> String {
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
        if let Some(field) = &self.field {
            write!(f, "{field}: ")?;
        }
        write!(f, "{}", self.message)
    }
}

impl std::error::Error for Error {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn display_joins_the_known_parts() {
        let e = Error::field("keys[3].time", "must be >= 0").under("clip").in_file(Path::new("job.json"));
        assert_eq!(e.to_string(), "job.json: clip.keys[3].time: must be >= 0");
        let e = Error::new("unexpected end of file").in_file(Path::new("a.bvh")).at_line(12);
        assert_eq!(e.to_string(), "a.bvh:12: unexpected end of file");
        assert_eq!(Error::field("[2]", "bad").under("joints").to_string(), "joints[2]: bad");
    }
}
