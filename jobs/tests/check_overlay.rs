//! The preview `<name>.<frame>.png` is the clean beauty image; the check overlay is its own
//! image `<name>.<frame>.checks.png`, written where a check failed or when the job asks.

use std::path::{Path, PathBuf};

use kinetrace_jobs::load_spec;
use kinetrace_jobs::spec::parse_spec;
use kinetrace_jobs::{NoProgress, RunOptions, run_job};

fn example() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/leg_walk")
}

/// Runs frames 1-2 of the leg-walk example with `checks` and `overlay`; returns the output
/// folder and whether each frame passed.
fn run(dir: &Path, checks: serde_json::Value, overlay: &str) -> Vec<bool> {
    let mut job: serde_json::Value =
        serde_json::from_slice(&std::fs::read(example().join("leg_walk.job.json")).unwrap()).unwrap();
    job["frames"] = "1-2".into();
    job["render"]["width"] = 32.into();
    job["render"]["height"] = 24.into();
    job["render"]["spp"] = 1.into();
    job["checks"] = checks;
    job["output"] = serde_json::json!({"dir": dir.to_string_lossy(), "png": true, "check_overlay": overlay});
    let (spec, _) = parse_spec(&job.to_string(), "job").unwrap();
    let job = load_spec(spec, None, example()).unwrap();
    let report = run_job(&job, &RunOptions { threads: Some(2), ..Default::default() }, &NoProgress).unwrap();
    report.frames.iter().map(|f| f.checks.iter().all(|c| c.passed)).collect()
}

fn pixels(p: &Path) -> Vec<u8> {
    image::open(p).unwrap_or_else(|e| panic!("{}: {e}", p.display())).to_rgb8().into_raw()
}

#[test]
fn overlays_are_written_beside_clean_previews_only_when_asked_or_failed() {
    let tmp = tempfile::tempdir().unwrap();
    // Passing frames, default setting: clean previews, no overlay.
    let pass = tmp.path().join("pass");
    assert_eq!(run(&pass, serde_json::json!({}), "failed"), vec![true, true]);
    for f in 1..=2 {
        assert!(pass.join(format!("leg_walk.{f:04}.png")).is_file());
        assert!(!pass.join(format!("leg_walk.{f:04}.checks.png")).exists());
    }
    // Asked for: the overlay is written although nothing failed; the preview is unchanged.
    let always = tmp.path().join("always");
    run(&always, serde_json::json!({}), "always");
    assert!(always.join("leg_walk.0001.checks.png").is_file());
    assert_eq!(pixels(&always.join("leg_walk.0001.png")), pixels(&pass.join("leg_walk.0001.png")));
    // A failing local volume check (a zero tolerance): overlays appear, tinted where the
    // preview is not, and the preview stays the same clean image.
    let fail = tmp.path().join("fail");
    let passed = run(&fail, serde_json::json!({"max_local_volume_change": 0.0}), "failed");
    assert!(passed.iter().any(|p| !p), "a zero tolerance must fail");
    for (f, ok) in (1..=2).zip(&passed) {
        let overlay = fail.join(format!("leg_walk.{f:04}.checks.png"));
        assert_eq!(overlay.is_file(), !ok, "frame {f}");
        let clean = pixels(&fail.join(format!("leg_walk.{f:04}.png")));
        assert_eq!(clean, pixels(&pass.join(format!("leg_walk.{f:04}.png"))), "frame {f}: preview not clean");
        if !ok {
            assert_ne!(pixels(&overlay), clean, "frame {f}: the overlay tints nothing");
        }
    }
    // Never: no overlay even where a check failed.
    let never = tmp.path().join("never");
    run(&never, serde_json::json!({"max_local_volume_change": 0.0}), "never");
    assert!(!never.join("leg_walk.0001.checks.png").exists() && never.join("leg_walk.0001.png").is_file());
}
