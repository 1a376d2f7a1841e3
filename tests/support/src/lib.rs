//! What the tests of every crate share: where the shared test assets are, and a Python with
//! the peer tools (the independent implementations the tests compare against).
//!
//! One rule for all of them: a test that needs something it cannot find **fails under CI**
//! (`CI` set and non-empty, as `.ci/run` and `tests/run` do), so a green CI run means every
//! test ran. Every test that needs an input asks for it here, never by hand:
//!
//! * [`require_asset`]: the shared assets (`$KINETRACE_ASSETS`, else `../shared/assets` beside
//!   the repository); they cannot be installed, so outside CI a test without them says
//!   `SKIPPED: ...` on stderr and returns;
//! * [`require_tool`]: an external program (chromium, node, the openjd CLI); `tests/run`
//!   installs all of them, outside CI a missing one skips the same way;
//! * [`peer_python`]: the peer venv (`tests/peers/.venv`), installed on first use by
//!   `tests/peers/setup.sh`, once, under a file lock so that parallel tests (and test
//!   binaries) do not race; a failed install fails the test;
//! * [`missing`]: anything else a test cannot run without (root for a tmpfs), same rule.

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

/// Says that a test cannot run for want of `msg`: a panic under CI, otherwise `SKIPPED: msg`
/// on stderr (the caller then returns).
pub fn missing(msg: &str) {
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
pub fn require_asset(needed: &[&str]) -> Option<PathBuf> {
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

/// The shared assets folder, whatever it holds (see [`require_asset`]).
pub fn assets() -> Option<PathBuf> {
    require_asset(&[])
}

/// The first of `candidates` (a path relative to the repository or absolute, or a bare name
/// looked up on `PATH`) that runs with `probe` (e.g. `--version`) and exits 0, as an absolute
/// path; otherwise `None` after saying that `what` is missing (a failure under CI). `what`
/// names the tool and what installs it, e.g. "node (tests/farm/setup.sh)".
pub fn require_tool(candidates: &[&str], probe: &str, what: &str) -> Option<PathBuf> {
    let root = repo_root();
    let on_path = |name: &str| {
        let dirs = std::env::var_os("PATH").unwrap_or_default();
        std::env::split_paths(&dirs).map(|d| d.join(name)).find(|p| p.is_file())
    };
    for c in candidates {
        let path = if c.contains('/') { Some(root.join(c)) } else { on_path(c) };
        let Some(path) = path else { continue };
        if Command::new(&path).arg(probe).output().is_ok_and(|o| o.status.success()) {
            return Some(path);
        }
    }
    missing(&format!("{what} not found (tried {}; `tests/run` installs it)", candidates.join(", ")));
    None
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
    if !under_ci() && std::env::var_os("KINETRACE_NO_PEERS").is_some_and(|v| !v.is_empty()) {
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

/// The FBX that Blender exports from the shared glTF sample `model` (e.g. `"Fox.glb"`), made
/// on first use by `tests/peers/blender/export_fbx.py` with PyPI `bpy` (installed into
/// `tests/peers/blender/.venv` by `tests/peers/blender/setup.sh`, once) and cached in
/// `tests/peers/blender/.cache/` (rebuilt when the script is newer). Both happen under one
/// lock, so parallel tests wait for each other. `None` when the sample is missing or, outside
/// CI, `KINETRACE_NO_PEERS` is set; a failed install or export fails the test.
pub fn blender_fbx(model: &str) -> Option<PathBuf> {
    let src = require_asset(&[&format!("gltf/{model}")])?.join("gltf").join(model);
    let root = repo_root();
    let dir = root.join("tests/peers/blender");
    let script = dir.join("export_fbx.py");
    let cache = dir.join(".cache");
    let stem = Path::new(model).file_stem().expect("a file name").to_string_lossy().into_owned();
    let out = cache.join(format!("{stem}.fbx"));
    let fresh = |out: &Path| {
        let modified = |p: &Path| std::fs::metadata(p).and_then(|m| m.modified()).ok();
        matches!((modified(out), modified(&script)), (Some(o), Some(s)) if o >= s)
    };
    if fresh(&out) {
        return Some(out);
    }
    let python = dir.join(".venv/bin/python");
    if !under_ci() && std::env::var_os("KINETRACE_NO_PEERS").is_some() && !imports(&python, "bpy") {
        missing("KINETRACE_NO_PEERS is set and the Blender venv cannot import bpy");
        return None;
    }
    std::fs::create_dir_all(&cache).unwrap_or_else(|e| panic!("cannot create {}: {e}", cache.display()));
    let lock_path = dir.join(".venv.lock");
    let lock = File::create(&lock_path).unwrap_or_else(|e| panic!("cannot create {}: {e}", lock_path.display()));
    lock.lock().unwrap_or_else(|e| panic!("cannot lock {}: {e}", lock_path.display()));
    if !imports(&python, "bpy") {
        eprintln!("installing Blender (PyPI bpy): bash tests/peers/blender/setup.sh (once; later runs reuse it)");
        run_ok(Command::new("bash").arg(dir.join("setup.sh")).current_dir(&root), "bash tests/peers/blender/setup.sh");
    }
    if !fresh(&out) {
        // Exported into a folder of its own, then moved: a reader never sees half a file, and
        // the file's embedded texture names are the final file's (`<stem>.fbm/...`).
        let partial = cache.join("partial");
        std::fs::create_dir_all(&partial).unwrap_or_else(|e| panic!("cannot create {}: {e}", partial.display()));
        let tmp = partial.join(format!("{stem}.fbx"));
        run_ok(Command::new(&python).arg(&script).arg(&src).arg(&tmp), &format!("export_fbx.py {model}"));
        std::fs::rename(&tmp, &out).unwrap_or_else(|e| panic!("cannot move the export to {}: {e}", out.display()));
    }
    drop(lock);
    Some(out)
}

fn run_ok(cmd: &mut Command, what: &str) {
    let out = cmd.output().unwrap_or_else(|e| panic!("cannot run {what}: {e}"));
    assert!(
        out.status.success(),
        "{what} failed ({}): {}{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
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

    /// Whether `f` reported its input missing as the rule says: `None` outside CI, a panic
    /// under it.
    fn reports_missing(f: impl FnOnce() -> Option<PathBuf> + std::panic::UnwindSafe) -> bool {
        match std::panic::catch_unwind(f) {
            Ok(v) => v.is_none() && !under_ci(),
            Err(_) => under_ci(),
        }
    }

    #[test]
    fn finds_the_repository_and_names_what_is_missing() {
        assert!(repo_root().join("Cargo.toml").is_file());
        assert!(repo_root().join("tests/peers/setup.sh").is_file());
        assert!(reports_missing(|| require_asset(&["no/such/asset.glb"])));
        assert!(reports_missing(|| require_tool(&["no-such-tool-kinetrace"], "--version", "a tool")));
        // A path relative to the repository that is not there is passed over too.
        assert!(reports_missing(|| require_tool(&["tests/no/such/tool"], "--version", "a tool")));
    }

    #[test]
    fn finds_the_first_tool_that_runs() {
        // `true` (coreutils) is on every machine the tests run on and exits 0 whatever it is given.
        let got = require_tool(&["no-such-tool-kinetrace", "true"], "--version", "true").expect("true is installed");
        assert!(got.is_absolute() && got.ends_with("true"), "{}", got.display());
    }
}
