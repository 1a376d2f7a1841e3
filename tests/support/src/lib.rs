//! What the tests of every crate share: where the shared test assets are, and a Python with
//! the peer tools (the independent implementations the tests compare against).
//!
//! One rule for all of them: a test that needs something it cannot find **fails under CI**
//! (`CI` set, as `.ci/run` does), so a green CI run means every test ran. Outside CI:
//!
//! * the peer venv (`tests/peers/.venv`) is installed on first use by `tests/peers/setup.sh`,
//!   once, under a file lock so that parallel tests (and test binaries) do not race; a failed
//!   install fails the test, so a green `cargo test --workspace` means what CI's means;
//! * the shared assets (`$KINETRACE_ASSETS`, else `../shared/assets` beside the repository)
//!   cannot be installed: a test without them says `SKIPPED: ...` on stderr and returns.

use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The repository root.
pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").canonicalize().expect("the repository root exists")
}

fn under_ci() -> bool {
    std::env::var_os("CI").is_some_and(|v| !v.is_empty())
}

/// Fails the test under CI; otherwise says why it is skipped.
fn missing(msg: &str) {
    if under_ci() {
        panic!("{msg} (CI is set: a missing test input fails the test)");
    }
    eprintln!("SKIPPED: {msg}");
}

/// The shared assets folder: `$KINETRACE_ASSETS`, else `<repo>/../shared/assets`.
pub fn assets_dir() -> PathBuf {
    std::env::var_os("KINETRACE_ASSETS").map(PathBuf::from).unwrap_or_else(|| repo_root().join("../shared/assets"))
}

/// The shared assets folder when it holds every path of `needed` (files or folders, relative
/// to it); otherwise `None` after saying what is missing (a failure under CI).
pub fn assets_with(needed: &[&str]) -> Option<PathBuf> {
    let dir = assets_dir();
    let absent: Vec<&str> = needed.iter().copied().filter(|p| !dir.join(p).exists()).collect();
    if dir.is_dir() && absent.is_empty() {
        return Some(dir);
    }
    let what = if dir.is_dir() { absent.join(", ") } else { "the folder itself".to_string() };
    missing(&format!(
        "test assets not found in {}: missing {what} (set KINETRACE_ASSETS to the shared assets folder)",
        dir.display()
    ));
    None
}

/// The shared assets folder, whatever it holds (see [`assets_with`]).
pub fn assets() -> Option<PathBuf> {
    assets_with(&[])
}

/// Whether `python` runs and imports every module of `modules`.
fn imports(python: &Path, modules: &str) -> bool {
    Command::new(python).args(["-c", &format!("import {modules}")]).output().is_ok_and(|o| o.status.success())
}

/// A Python that imports `modules` (comma-separated, e.g. `"OpenEXR, numpy"`):
/// `$KINETRACE_PYTHON`, else the peer venv `tests/peers/.venv`, installed by
/// `tests/peers/setup.sh` on first use (once, under a lock). `None` only outside CI when
/// `KINETRACE_NO_PEERS` is set (for offline work); a failed install fails the test.
pub fn peer_python(modules: &str) -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("KINETRACE_PYTHON") {
        let p = PathBuf::from(p);
        assert!(imports(&p, modules), "KINETRACE_PYTHON={} cannot import {modules}", p.display());
        return Some(p);
    }
    let root = repo_root();
    let python = root.join("tests/peers/.venv/bin/python");
    if imports(&python, modules) {
        return Some(python);
    }
    if !under_ci() && std::env::var_os("KINETRACE_NO_PEERS").is_some() {
        missing(&format!("KINETRACE_NO_PEERS is set and the peer venv cannot import {modules}"));
        return None;
    }
    // One installer at a time, across test threads and test binaries: the first takes the
    // lock and installs, the others wait on it and then find the venv ready.
    let lock_path = root.join("tests/peers/.venv.lock");
    let lock = File::create(&lock_path).unwrap_or_else(|e| panic!("cannot create {}: {e}", lock_path.display()));
    lock.lock().unwrap_or_else(|e| panic!("cannot lock {}: {e}", lock_path.display()));
    if !imports(&python, modules) {
        eprintln!("installing the peer venv: bash tests/peers/setup.sh (once; later runs reuse it)");
        let out = Command::new("bash")
            .arg(root.join("tests/peers/setup.sh"))
            .current_dir(&root)
            .output()
            .unwrap_or_else(|e| panic!("cannot run bash tests/peers/setup.sh: {e}"));
        assert!(
            out.status.success(),
            "bash tests/peers/setup.sh failed ({}): {}{}",
            out.status,
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
    }
    drop(lock);
    assert!(imports(&python, modules), "{} cannot import {modules} after tests/peers/setup.sh", python.display());
    Some(python)
}

/// SplitMix64 (Steele, Lea and Flood, "Fast splittable pseudorandom number generators",
/// OOPSLA 2014): a small deterministic generator, so randomised tests need no extra crates
/// and replay the same cases on every machine.
pub struct Rng(pub u64);

impl Rng {
    /// Uniform in `[0, 1)`, 53 bits.
    pub fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in `[lo, hi)`.
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_the_repository_and_names_what_is_missing() {
        assert!(repo_root().join("Cargo.toml").is_file());
        assert!(repo_root().join("tests/peers/setup.sh").is_file());
        // A path that cannot exist: missing. Under CI that panics, which is the point.
        let got = std::panic::catch_unwind(|| assets_with(&["no/such/asset.glb"]));
        match got {
            Ok(v) => assert!(v.is_none() && !under_ci()),
            Err(_) => assert!(under_ci()),
        }
    }
}
