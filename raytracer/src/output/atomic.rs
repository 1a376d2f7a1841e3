//! Crash-safe file replacement: write a temporary file in the destination folder, flush it
//! to disk, then rename it over the destination. Renames within one file system are atomic
//! on POSIX (`rename(2)`) and replace the target on Windows (`MoveFileExW` with
//! `MOVEFILE_REPLACE_EXISTING`, what `std::fs::rename` uses), so readers see either the old
//! frame or the complete new one, never a half-written file.

use std::{
    fs::{self, OpenOptions},
    io::Write,
    path::{Path, PathBuf},
    sync::atomic::{AtomicU64, Ordering},
};

use crate::RenderError;

/// Distinguishes temporary files of concurrent writes within one process.
static COUNTER: AtomicU64 = AtomicU64::new(0);

/// Writes `bytes` to `path` atomically (see the module docs).
pub fn write_atomically(path: &Path, bytes: &[u8]) -> Result<(), RenderError> {
    copy_atomically(path, &mut &bytes[..])
}

/// Writes everything `reader` gives to `path` atomically, streaming (a download of any size
/// in constant memory).
pub fn copy_atomically(path: &Path, reader: &mut dyn std::io::Read) -> Result<(), RenderError> {
    let tmp = temp_path(path)?;
    let result = (|| {
        let mut file = OpenOptions::new().write(true).create_new(true).open(&tmp)?;
        std::io::copy(reader, &mut file)?;
        file.flush()?;
        file.sync_all()
    })();
    if let Err(e) = result {
        let _ = fs::remove_file(&tmp);
        return Err(RenderError::io(&tmp, e));
    }
    if let Err(e) = fs::rename(&tmp, path) {
        let _ = fs::remove_file(&tmp);
        return Err(RenderError::io(path, e));
    }
    sync_parent(path);
    Ok(())
}

/// Flushes the folder entry of the rename too, so a power cut after we return cannot bring
/// back the old file (POSIX leaves directory updates in the cache until the folder is
/// synced). Best effort: some file systems refuse to open or sync a folder.
fn sync_parent(path: &Path) {
    #[cfg(unix)]
    if let Some(dir) = path.parent() {
        let dir = if dir.as_os_str().is_empty() { Path::new(".") } else { dir };
        if let Ok(d) = fs::File::open(dir) {
            let _ = d.sync_all();
        }
    }
    #[cfg(not(unix))]
    let _ = path;
}

/// `<dir>/.<name>.<pid>.<n>.tmp` next to `path`.
fn temp_path(path: &Path) -> Result<PathBuf, RenderError> {
    let Some(name) = path.file_name() else {
        return Err(RenderError::io(
            path,
            std::io::Error::new(std::io::ErrorKind::InvalidInput, "path has no file name"),
        ));
    };
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let mut tmp_name = std::ffi::OsString::from(".");
    tmp_name.push(name);
    tmp_name.push(format!(".{}.{n}.tmp", std::process::id()));
    Ok(path.with_file_name(tmp_name))
}

#[cfg(test)]
mod tests;
