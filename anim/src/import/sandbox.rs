//! The folders a job may read, and the one way its files and glTF URIs become bytes.
//!
//! A [`Sandbox`] is a list of folders (the job's own, then the read-only asset roots a
//! server names), canonicalised once. A path is inside when its canonical form (every
//! symlink and `..` resolved by the operating system) starts with one of them, so a symlink
//! in the job's folder that points elsewhere is refused like a `..` or an absolute path.
//! Every byte read through it, files and decoded `data:` URIs alike, counts against one
//! budget, so a job cannot make the loader allocate more than its limit.
//!
//! Written by hand: it is a prefix check over `std::fs::canonicalize` and a counter; the
//! crates that confine paths (`cap-std`) change every file open of the crate, more than the
//! job loader needs.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use crate::error::{Error, ErrorKind, Result};
use crate::import::uri::uri_path;

/// How many bytes one job may read through its sandbox unless told otherwise: 4 GiB.
pub const DEFAULT_MAX_BYTES: u64 = 4 << 30;

/// The folders a job may read, with a budget of bytes (see the module docs).
#[derive(Debug)]
pub struct Sandbox {
    /// Canonical folders; the first is the job's own.
    folders: Vec<PathBuf>,
    /// Whether the folders after the first are asset roots (for the words of errors).
    has_roots: bool,
    /// Whether a job document may name files outside the folders by absolute path (the CLI,
    /// where the document's author runs it; see [`allowing_absolute_paths`](Self::allowing_absolute_paths)).
    absolute_anywhere: bool,
    max_bytes: u64,
    read: AtomicU64,
}

/// A copy with the same folders and budget, and the bytes read so far.
impl Clone for Sandbox {
    fn clone(&self) -> Sandbox {
        Sandbox { read: AtomicU64::new(self.bytes_read()), folders: self.folders.clone(), ..*self }
    }
}

impl Sandbox {
    /// A sandbox of `folder` (the job's) and the asset roots `roots`. Fails when one of them
    /// does not exist.
    pub fn new(folder: &Path, roots: &[PathBuf]) -> Result<Sandbox> {
        let canon = |p: &Path| {
            let p = if p.as_os_str().is_empty() { Path::new(".") } else { p };
            std::fs::canonicalize(p).map_err(|e| {
                Error::new(format!("cannot open the folder {}: {e}", p.display())).kind(ErrorKind::Io).with_source(e)
            })
        };
        let mut folders = vec![canon(folder)?];
        for r in roots {
            folders.push(canon(r)?);
        }
        Ok(Sandbox {
            folders,
            has_roots: !roots.is_empty(),
            absolute_anywhere: false,
            max_bytes: DEFAULT_MAX_BYTES,
            read: AtomicU64::new(0),
        })
    }

    /// A sandbox of the folder `file` is in (what loading a rig file on its own may read).
    pub fn of_file(file: &Path) -> Result<Sandbox> {
        Sandbox::new(file.parent().unwrap_or(Path::new(".")), &[])
    }

    /// The same folders with a budget of `max_bytes` bytes.
    pub fn with_max_bytes(mut self, max_bytes: u64) -> Sandbox {
        self.max_bytes = max_bytes;
        self
    }

    /// The same folders, and a job document may also name files elsewhere by absolute path
    /// ([`resolve_named`](Self::resolve_named)); what such a file reads in turn (a glTF's
    /// buffers and images) stays confined to its own folder ([`scope_for`](Self::scope_for)).
    /// For `kinetrace render` and `validate`, run by whoever wrote the job; never for the
    /// service.
    pub fn allowing_absolute_paths(mut self) -> Sandbox {
        self.absolute_anywhere = true;
        self
    }

    /// A sandbox with no folder: only `data:` URIs can be read (a glTF loaded from memory).
    pub fn empty() -> Sandbox {
        Sandbox {
            folders: Vec::new(),
            has_roots: false,
            absolute_anywhere: false,
            max_bytes: DEFAULT_MAX_BYTES,
            read: AtomicU64::new(0),
        }
    }

    /// The job's folder, canonical (`None` for [`empty`](Self::empty)).
    pub fn folder(&self) -> Option<&Path> {
        self.folders.first().map(PathBuf::as_path)
    }

    /// The asset roots, canonical.
    pub fn roots(&self) -> &[PathBuf] {
        self.folders.get(1..).unwrap_or(&[])
    }

    /// Bytes read through this sandbox so far.
    pub fn bytes_read(&self) -> u64 {
        self.read.load(Ordering::Relaxed)
    }

    /// Bytes the budget still allows (what an importer may let a parser allocate).
    pub fn remaining_bytes(&self) -> u64 {
        self.max_bytes.saturating_sub(self.bytes_read())
    }

    /// Whether the canonical path `canonical` is inside one of the folders.
    pub fn contains(&self, canonical: &Path) -> bool {
        self.folders.iter().any(|f| canonical.starts_with(f))
    }

    /// `path` made canonical, if it exists and is inside the sandbox. The error says which:
    /// a missing file is `NotFound`, a file outside is an invalid value naming where it leads.
    pub fn check(&self, path: &Path) -> Result<PathBuf> {
        let canonical = std::fs::canonicalize(path).map_err(|e| {
            let kind = if e.kind() == std::io::ErrorKind::NotFound { ErrorKind::NotFound } else { ErrorKind::Io };
            Error::new(format!("cannot open {}: {e}", path.display())).kind(kind).with_source(e)
        })?;
        if !self.contains(&canonical) {
            let what = match (self.folders.is_empty(), self.has_roots) {
                (true, _) => "every folder (the glTF was loaded from memory)",
                (false, true) => "the job's folder and every asset root",
                (false, false) => "the job's folder",
            };
            let via = if canonical != path { format!(" (it leads to {})", canonical.display()) } else { String::new() };
            return Err(Error::new(format!("{} is outside {what}{via}", path.display())));
        }
        Ok(canonical)
    }

    /// Where a path the job document names (`rig.path`, `clip.path`) is: `written` joined to
    /// the job's folder unless absolute. When the file exists its canonical form must be
    /// inside the sandbox (or, with [`allowing_absolute_paths`](Self::allowing_absolute_paths),
    /// `written` must be absolute); a missing file is returned as is for its loader to report.
    pub fn resolve_named(&self, written: &str) -> Result<PathBuf> {
        let p = Path::new(written);
        let joined = match self.folder() {
            Some(f) if !p.is_absolute() => f.join(p),
            _ => p.to_path_buf(),
        };
        let Ok(canonical) = std::fs::canonicalize(&joined) else { return Ok(joined) };
        if self.contains(&canonical) || (self.absolute_anywhere && p.is_absolute()) {
            return Ok(joined);
        }
        let absolute = p.is_absolute() && !self.absolute_anywhere;
        let what = if self.has_roots { "the job's folder or an asset root" } else { "the job's folder" };
        let why = if absolute {
            format!("'{written}' is an absolute path outside {what}; a job may read only files in {what}")
        } else {
            format!(
                "'{written}' leads outside {what} (to {}); a job may read only files in {what}",
                canonical.display()
            )
        };
        Err(Error::new(why))
    }

    /// The sandbox a file's own references are read through: this one when the file is
    /// inside it, else (a file named by absolute path, see
    /// [`allowing_absolute_paths`](Self::allowing_absolute_paths)) one of the file's folder.
    pub fn scope_for(&self, file: &Path) -> Result<std::borrow::Cow<'_, Sandbox>> {
        match std::fs::canonicalize(file) {
            Ok(c) if !self.contains(&c) => {
                Ok(std::borrow::Cow::Owned(Sandbox::of_file(&c)?.with_max_bytes(self.max_bytes)))
            }
            _ => Ok(std::borrow::Cow::Borrowed(self)),
        }
    }

    /// Counts `n` more bytes against the budget, or says that they would exceed it.
    pub(crate) fn spend(&self, n: u64, what: &str) -> Result<()> {
        let before = self.read.fetch_add(n, Ordering::Relaxed);
        if before.saturating_add(n) > self.max_bytes {
            return Err(Error::new(format!(
                "{what} would make the job read {} bytes, over its limit of {} bytes",
                before.saturating_add(n),
                self.max_bytes
            ))
            .kind(ErrorKind::InvalidValue));
        }
        Ok(())
    }

    /// Counts `n` bytes read on this sandbox's behalf by a copy of it (the USD importer's
    /// resolver reads through a copy it owns), or says that they exceed the budget.
    pub(crate) fn charge(&self, n: u64, what: &str) -> Result<()> {
        self.spend(n, what)
    }

    /// The bytes of `path`, which must be inside the sandbox (see [`check`](Self::check)).
    /// Its size counts against the budget before it is read.
    pub fn read(&self, path: &Path) -> Result<Vec<u8>> {
        let canonical = self.check(path)?;
        let io = |e: std::io::Error| Error::io(path, e);
        let len = std::fs::metadata(&canonical).map_err(io)?.len();
        self.spend(len, &path.display().to_string())?;
        std::fs::read(&canonical).map_err(io)
    }

    /// The bytes a glTF URI stands for: a base64 `data:` URI decoded (its decoded size
    /// counted against the budget before decoding), or a relative path below `folder` (the
    /// glTF's folder), read through [`read`](Self::read). Absolute paths, `file:` and other
    /// schemes, `..` and symlinks that leave the sandbox are refused; the error's message
    /// quotes the URI and says why (the caller names the field).
    pub fn read_uri(&self, folder: &Path, uri: &str) -> Result<Vec<u8>> {
        if let Some(rest) = uri.strip_prefix("data:") {
            let (header, payload) = rest.split_once(',').ok_or_else(|| Error::new("is a data URI without a ','"))?;
            if !header.ends_with(";base64") {
                return Err(Error::new("is a data URI that is not base64-encoded").kind(ErrorKind::Unsupported));
            }
            self.spend(payload.len() as u64 / 4 * 3, "a data URI")?;
            return base64::decode(payload).map_err(|e| {
                Error::new(format!("has invalid base64 data: {e}")).kind(ErrorKind::Syntax).with_source(e)
            });
        }
        let rel = uri_path(uri).map_err(|why| {
            Error::new(format!("'{uri}' {why}; a glTF may read only data URIs and files in its own folder"))
        })?;
        if self.folders.is_empty() {
            return Err(Error::new(format!(
                "'{uri}' is an external file, but the glTF has no folder to resolve it in"
            ))
            .kind(ErrorKind::NotFound));
        }
        self.read(&folder.join(rel)).map_err(|e| e.context(format!("'{uri}'")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn files_inside_are_read_and_everything_else_refused() {
        let job = tempfile_dir("job");
        let outside = tempfile_dir("outside");
        std::fs::create_dir_all(job.join("tex")).unwrap();
        std::fs::write(job.join("tex/a.bin"), b"abcd").unwrap();
        std::fs::write(outside.join("secret.png"), b"secret").unwrap();
        std::os::unix::fs::symlink(outside.join("secret.png"), job.join("link.png")).unwrap();
        std::os::unix::fs::symlink(&outside, job.join("dir")).unwrap();
        let s = Sandbox::new(&job, &[]).unwrap();
        assert_eq!(s.read_uri(&job, "tex/a.bin").unwrap(), b"abcd");
        assert_eq!(s.read_uri(&job.join("tex"), "a.bin").unwrap(), b"abcd");
        assert_eq!(s.read_uri(&job, "data:application/octet-stream;base64,AAEC").unwrap(), [0, 1, 2]);
        for (uri, why) in [
            ("/etc/passwd", "is an absolute path"),
            ("/proc/self/environ", "is an absolute path"),
            ("../../x", "leaves its folder"),
            ("file:///etc/passwd", "is a URL"),
            ("link.png", "is outside the job's folder (it leads to"),
            ("dir/secret.png", "is outside the job's folder"),
        ] {
            let e = s.read_uri(&job, uri).unwrap_err();
            assert!(e.message.contains(why) && e.message.contains(uri), "{uri}: {e}");
        }
        assert_eq!(s.read_uri(&job, "missing.bin").unwrap_err().kind, ErrorKind::NotFound);
        // An asset root is inside too.
        let s = Sandbox::new(&job, std::slice::from_ref(&outside)).unwrap();
        assert_eq!(s.read_uri(&job, "link.png").unwrap(), b"secret");
        assert_eq!(s.roots(), [std::fs::canonicalize(&outside).unwrap()]);
    }

    #[test]
    fn files_and_data_uris_count_against_one_budget() {
        let job = tempfile_dir("budget");
        std::fs::write(job.join("a.bin"), [0u8; 8]).unwrap();
        let s = Sandbox::new(&job, &[]).unwrap().with_max_bytes(12);
        s.read_uri(&job, "a.bin").unwrap();
        assert_eq!(s.bytes_read(), 8);
        let e = s.read_uri(&job, "data:x;base64,AAAAAAAA").unwrap_err();
        assert!(e.message.contains("over its limit of 12 bytes"), "{e}");
        let e = s.read(&job.join("a.bin")).unwrap_err();
        assert!(e.message.contains("over its limit"), "{e}");
    }

    fn tempfile_dir(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("kinetrace-sandbox-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }
}
