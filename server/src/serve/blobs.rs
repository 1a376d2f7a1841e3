//! The content-addressed file store: every upload and every output file is kept once, under
//! `DATA/blobs/<aa>/<sha256>`, whatever job or name it came with. A blob never changes once
//! written (temporary name, fsync, rename), so jobs link their inputs to it instead of copying.

use std::fs::File;
use std::io::Read;
use std::path::{Path, PathBuf};

use sha2::{Digest, Sha256};

pub(crate) struct Blobs {
    root: PathBuf,
    tmp: PathBuf,
}

/// Hex of a sha256 digest.
pub(crate) fn hex(digest: &[u8]) -> String {
    digest.iter().map(|b| format!("{b:02x}")).collect()
}

/// Whether `s` looks like a blob name (64 lowercase hex digits).
pub(crate) fn is_sha256(s: &str) -> bool {
    s.len() == 64 && s.bytes().all(|b| b.is_ascii_digit() || (b'a'..=b'f').contains(&b))
}

/// The sha256 of a file's bytes, streamed.
pub(crate) fn sha256_file(path: &Path) -> std::io::Result<String> {
    let mut f = File::open(path)?;
    let mut h = Sha256::new();
    let mut buf = vec![0u8; 1 << 16];
    loop {
        let n = f.read(&mut buf)?;
        if n == 0 {
            break;
        }
        h.update(&buf[..n]);
    }
    Ok(hex(&h.finalize()))
}

/// A file being written into the store: bytes go to a temporary file and into the hash.
/// Written through tokio's file (its writes run on the blocking pool), so an upload does not
/// hold up the async threads.
pub(crate) struct BlobWriter {
    file: tokio::fs::File,
    path: PathBuf,
    hash: Sha256,
    pub(crate) bytes: u64,
}

impl BlobWriter {
    pub(crate) async fn write(&mut self, chunk: &[u8]) -> std::io::Result<()> {
        use tokio::io::AsyncWriteExt;
        self.hash.update(chunk);
        self.bytes += chunk.len() as u64;
        self.file.write_all(chunk).await
    }
}

impl Drop for BlobWriter {
    fn drop(&mut self) {
        // Dropped before it was staged: the upload broke off; keep nothing of it.
        if !self.path.as_os_str().is_empty() {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

/// A staged file: hashed and on disk, not yet in the store.
pub(crate) struct Staged {
    pub(crate) path: PathBuf,
    pub(crate) sha256: String,
}

impl Drop for Staged {
    fn drop(&mut self) {
        // Still staged when dropped: the upload was refused; the store keeps nothing of it.
        let _ = std::fs::remove_file(&self.path);
    }
}

impl Blobs {
    pub(crate) fn open(data: &Path) -> std::io::Result<Blobs> {
        let root = data.join("blobs");
        let tmp = data.join("tmp");
        std::fs::create_dir_all(&root)?;
        // Uploads cut off by a crash leave temporary files and nothing else.
        let _ = std::fs::remove_dir_all(&tmp);
        std::fs::create_dir_all(&tmp)?;
        Ok(Blobs { root, tmp })
    }

    /// The store of a data folder another process may be using: its temporary files are
    /// left alone (they may be uploads in progress).
    pub(crate) fn open_existing(data: &Path) -> std::io::Result<Blobs> {
        let root = data.join("blobs");
        std::fs::create_dir_all(&root)?;
        Ok(Blobs { root, tmp: data.join("tmp") })
    }

    pub(crate) fn path_of(&self, sha256: &str) -> PathBuf {
        self.root.join(&sha256[..2]).join(sha256)
    }

    pub(crate) fn contains(&self, sha256: &str) -> bool {
        is_sha256(sha256) && self.path_of(sha256).is_file()
    }

    pub(crate) async fn writer(&self) -> std::io::Result<BlobWriter> {
        let path = self.tmp.join(format!("upload-{}", uuid::Uuid::new_v4()));
        Ok(BlobWriter { file: tokio::fs::File::create(&path).await?, path, hash: Sha256::new(), bytes: 0 })
    }

    /// Flushes a written file to disk and hands it back hashed, still outside the store.
    pub(crate) async fn stage(&self, mut w: BlobWriter) -> std::io::Result<Staged> {
        use tokio::io::AsyncWriteExt;
        w.file.flush().await?;
        w.file.sync_all().await?;
        let path = std::mem::take(&mut w.path);
        Ok(Staged { path, sha256: hex(&std::mem::take(&mut w.hash).finalize()) })
    }

    /// Moves a staged file into the store (or drops it when that content is there already).
    pub(crate) fn commit(&self, staged: Staged) -> std::io::Result<String> {
        let dest = self.path_of(&staged.sha256);
        if dest.is_file() {
            // Kept, not written again: touch it so the collector's sweep, which spares young
            // blobs, cannot take it before the job that now uses it is recorded.
            let _ = File::options().append(true).open(&dest).and_then(|f| f.set_modified(std::time::SystemTime::now()));
        } else {
            std::fs::create_dir_all(dest.parent().expect("blob paths have a folder"))?;
            std::fs::rename(&staged.path, &dest)?;
            sync_dir(dest.parent().expect("blob paths have a folder"));
        }
        Ok(staged.sha256.clone())
    }

    /// Adds an existing file (a rendered frame) to the store by linking it, and returns its
    /// hash. The file must not change afterwards: outputs are written once, by rename.
    pub(crate) fn adopt(&self, file: &Path) -> std::io::Result<String> {
        let sha = sha256_file(file)?;
        let dest = self.path_of(&sha);
        if !dest.is_file() {
            std::fs::create_dir_all(dest.parent().expect("blob paths have a folder"))?;
            let tmp = self.tmp.join(format!("adopt-{}", uuid::Uuid::new_v4()));
            if std::fs::hard_link(file, &tmp).is_err() {
                std::fs::copy(file, &tmp)?;
                File::open(&tmp)?.sync_all()?;
            }
            std::fs::rename(&tmp, &dest)?;
            sync_dir(dest.parent().expect("blob paths have a folder"));
        }
        Ok(sha)
    }

    /// Puts blob `sha256` at `dest` (a hard link; a copy across file systems).
    /// A file already at `dest` is kept only when it is the blob itself (the same inode), so a
    /// file changed or left half-copied there is replaced; a copy is written to a temporary
    /// name, synced and renamed, like every other file of the store.
    pub(crate) fn materialize(&self, sha256: &str, dest: &Path) -> std::io::Result<()> {
        use std::os::unix::fs::MetadataExt;
        let dir = dest.parent().expect("materialized files have a folder");
        std::fs::create_dir_all(dir)?;
        let src = self.path_of(sha256);
        if let (Ok(a), Ok(b)) = (std::fs::metadata(&src), std::fs::symlink_metadata(dest))
            && (a.dev(), a.ino()) == (b.dev(), b.ino())
        {
            return Ok(());
        }
        let _ = std::fs::remove_file(dest);
        if std::fs::hard_link(&src, dest).is_err() {
            let tmp = dir.join(format!(".copy-{}", uuid::Uuid::new_v4()));
            std::fs::copy(&src, &tmp)?;
            File::open(&tmp)?.sync_all()?;
            std::fs::rename(&tmp, dest)?;
            sync_dir(dir);
        }
        Ok(())
    }

    /// Removes blob `sha256`; returns the bytes it held, `None` when it was not there.
    pub(crate) fn remove(&self, sha256: &str) -> Option<u64> {
        use std::os::unix::fs::MetadataExt;
        if !is_sha256(sha256) {
            return None;
        }
        let path = self.path_of(sha256);
        let m = std::fs::metadata(&path).ok()?;
        std::fs::remove_file(&path).ok()?;
        // A hard link elsewhere (a job's output folder) keeps the bytes until it goes too.
        Some(if m.nlink() <= 1 { m.blocks() * 512 } else { 0 })
    }

    /// Every blob with its modification time.
    pub(crate) fn list(&self) -> Vec<(String, std::time::SystemTime)> {
        let mut out = Vec::new();
        for d in std::fs::read_dir(&self.root).into_iter().flatten().flatten() {
            for f in std::fs::read_dir(d.path()).into_iter().flatten().flatten() {
                let name = f.file_name().to_string_lossy().into_owned();
                if is_sha256(&name)
                    && let Ok(t) = f.metadata().and_then(|m| m.modified())
                {
                    out.push((name, t));
                }
            }
        }
        out
    }

    /// How many blobs the store holds.
    #[cfg(test)]
    pub(crate) fn count(&self) -> usize {
        let Ok(dirs) = std::fs::read_dir(&self.root) else { return 0 };
        dirs.flatten().filter_map(|d| std::fs::read_dir(d.path()).ok()).map(|files| files.count()).sum()
    }
}

/// Makes a rename durable (POSIX needs the folder itself synced).
pub(crate) fn sync_dir(dir: &Path) {
    if let Ok(d) = File::open(dir) {
        let _ = d.sync_all();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn identical_content_is_stored_once_and_refused_uploads_leave_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let blobs = Blobs::open(dir.path()).unwrap();
        let mut shas = Vec::new();
        for _ in 0..2 {
            let mut w = blobs.writer().await.unwrap();
            w.write(b"hello ").await.unwrap();
            w.write(b"world").await.unwrap();
            shas.push(blobs.commit(blobs.stage(w).await.unwrap()).unwrap());
        }
        assert_eq!(shas[0], shas[1]);
        // sha256("hello world")
        assert_eq!(shas[0], "b94d27b9934d3e08a52e52d7da7dabfac484efe37a5380ee9088f7ace2efcde9");
        assert_eq!(blobs.count(), 1);
        let mut w = blobs.writer().await.unwrap();
        w.write(b"refused").await.unwrap();
        drop(blobs.stage(w).await.unwrap());
        assert_eq!(std::fs::read_dir(dir.path().join("tmp")).unwrap().count(), 0);
        assert_eq!(blobs.count(), 1);
        let out = dir.path().join("x/y.txt");
        blobs.materialize(&shas[0], &out).unwrap();
        assert_eq!(std::fs::read(&out).unwrap(), b"hello world");
    }
}
