//! The golden-image commands: `check`, `bless`, `diff` and `validate`, thin glue over
//! `golden` and `jobs::validate_job` (exit codes: 0 all passed, 3 a comparison or
//! check failed, 2 bad input, 1 any other failure).

use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};
use std::time::Instant;

use anyhow::{Context, Result};
use golden::bless::{Change, plan_bless};
use golden::case::{CompareMode, ImageTolerances, find_cases};
use golden::check::{CheckOptions, check_case};
use golden::compare::compare_frames;
use golden::image::FrameImage;
use golden::report::{CaseErrorKind, CheckReport};
use golden::{html, junit, pictures};
use jobs::{FrameSet, JobError, load_job};
use jobs::{ValidateOptions, validate_job};

fn frames_arg(frames: Option<&str>) -> Result<Option<FrameSet>> {
    Ok(frames.map(|f| FrameSet::parse(f).map_err(|e| JobError::input(format!("--frames: {e}")))).transpose()?)
}

fn write(path: &Path, bytes: &[u8]) -> Result<()> {
    jobs::write_atomic(path, bytes)?;
    Ok(())
}

/// `kinetrace check CASE_OR_DIR... [--frames] [--report DIR] [--rendered DIR]`
pub(crate) fn check(
    paths: &[PathBuf],
    frames: Option<&str>,
    report_dir: &Path,
    rendered: Option<PathBuf>,
    threads: Option<usize>,
) -> Result<ExitCode> {
    let started = Instant::now();
    let frames = frames_arg(frames)?;
    if let Some(r) = &rendered
        && !r.is_dir()
    {
        return Err(JobError::input(format!("--rendered: {}: not a folder", r.display())).into());
    }
    let dirs = find_cases(paths)?;
    std::fs::create_dir_all(report_dir).with_context(|| format!("cannot create {}", report_dir.display()))?;
    let opts = CheckOptions { frames, report_dir: report_dir.to_path_buf(), rendered, threads };
    let mut cases = Vec::new();
    for dir in &dirs {
        let c = check_case(dir, &opts);
        let failed: Vec<_> = c.frames.iter().filter(|f| !f.passed).collect();
        match (&c.error, failed.is_empty()) {
            (Some(e), _) => eprintln!("{}: ERROR: {e}", dir.display()),
            (None, true) => {
                eprintln!("{}: ok ({} frame(s), {:.1} s)", dir.display(), c.frames.len(), c.seconds);
                print_expected(&c);
            }
            (None, false) => {
                eprintln!("{}: FAILED ({} of {} frame(s))", dir.display(), failed.len(), c.frames.len());
                for change in &c.job_changes {
                    eprintln!("  the job differs from the blessed job: {change}");
                }
                for f in failed {
                    for line in f.failures() {
                        eprintln!("  frame {}: {line}", f.frame);
                    }
                }
                print_expected(&c);
            }
        }
        cases.push(c);
    }
    let report = CheckReport::new(cases, started.elapsed().as_secs_f64());
    write(&report_dir.join("report.json"), serde_json::to_string_pretty(&report)?.as_bytes())?;
    write(&report_dir.join("junit.xml"), junit::junit_xml(&report).as_bytes())?;
    write(&report_dir.join("index.html"), html::index_html(&report, report_dir).as_bytes())?;
    let s = &report.summary;
    eprintln!(
        "{} of {} case(s) passed, {} frame(s) failed; report: {}",
        s.cases - s.cases_failed.len(),
        s.cases,
        s.frames_failed,
        report_dir.join("index.html").display()
    );
    let kinds: Vec<CaseErrorKind> = report.cases.iter().filter_map(|c| c.error_kind).collect();
    Ok(ExitCode::from(if kinds.contains(&CaseErrorKind::Input) {
        2
    } else if kinds.contains(&CaseErrorKind::Other) {
        1
    } else if s.passed {
        0
    } else {
        3
    }))
}

/// The failures the case expects, as such: `expected failure: intersection on frame(s) 9-10`.
fn print_expected(c: &golden::report::CaseResult) {
    let mut by_check: std::collections::BTreeMap<&str, Vec<i64>> = Default::default();
    for f in &c.frames {
        for check in &f.expected_failures {
            by_check.entry(check).or_default().push(f.frame);
        }
    }
    for (check, frames) in by_check {
        eprintln!("  expected failure: {check} on frame(s) {} (case.json expect_failing)", FrameSet::describe(&frames));
    }
}

/// The bytes git has for `path` in HEAD, or `None` when it is not tracked there (or there
/// is no git, or no repository).
fn head_version(path: &Path) -> Option<Vec<u8>> {
    let dir = path.parent()?;
    let name = path.file_name()?.to_str()?;
    let dir = if dir.as_os_str().is_empty() { Path::new(".") } else { dir };
    let out =
        Command::new("git").arg("-C").arg(dir).args(["cat-file", "blob", &format!("HEAD:./{name}")]).output().ok()?;
    out.status.success().then_some(out.stdout)
}

/// `kinetrace bless CASE_OR_DIR... [--frames] [--yes] [--accept-failing]`
pub(crate) fn bless(
    paths: &[PathBuf],
    frames: Option<&str>,
    yes: bool,
    accept_failing: bool,
    threads: Option<usize>,
) -> Result<ExitCode> {
    let frames = frames_arg(frames)?;
    let dirs = find_cases(paths)?;
    let mut plans = Vec::new();
    for dir in &dirs {
        plans.push(plan_bless(dir, frames.as_ref(), threads, accept_failing)?);
    }
    // Nothing failing is blessed unseen: checks that fail where the case does not expect it
    // are refused (nothing is written) unless accepted into case.json.
    let unexpected: Vec<_> = plans.iter().filter(|p| !p.unexpected_failures.is_empty()).collect();
    if !unexpected.is_empty() && !accept_failing {
        for plan in &unexpected {
            for (frame, checks) in &plan.unexpected_failures {
                let names: Vec<String> = checks.iter().map(ToString::to_string).collect();
                eprintln!("{}: frame {frame}: check(s) {} failed", plan.dir.display(), names.join(", "));
            }
        }
        eprintln!(
            "error: {} case(s) have frames whose checks fail where case.json does not expect it; nothing was written. \
             Fix the job, or rerun with --accept-failing to record these checks and frames in case.json's expect_failing",
            unexpected.len()
        );
        return Ok(ExitCode::from(2));
    }
    let mut guarded = Vec::new();
    for plan in &plans {
        let changes: Vec<_> = plan.changes().collect();
        if changes.is_empty() {
            eprintln!("{}: unchanged", plan.dir.display());
        }
        for w in changes {
            let what = if w.change == Change::New { "new" } else { "changed" };
            eprintln!("{}: {what} {}", plan.dir.display(), w.path.display());
            for n in &w.notes {
                eprintln!("    {n}");
            }
            // --accept-failing asks for case.json's change: only golden files are guarded.
            let case_file = w.path.file_name().is_some_and(|n| n == golden::case::CASE_FILE);
            if w.change == Change::Changed && !case_file && head_version(&w.path).is_some_and(|head| head != w.bytes) {
                guarded.push(w.path.clone());
            }
        }
    }
    if !guarded.is_empty() && !yes {
        eprintln!(
            "error: {} golden file(s) tracked by git would change from their committed version; nothing was written. \
             Review the changes above and rerun with --yes to approve them:",
            guarded.len()
        );
        for p in &guarded {
            eprintln!("  {}", p.display());
        }
        return Ok(ExitCode::from(2));
    }
    let mut written = 0;
    for plan in &plans {
        plan.apply()?;
        written += plan.changes().count();
    }
    eprintln!("blessed {} case(s): {written} file(s) written", plans.len());
    Ok(ExitCode::SUCCESS)
}

/// Tolerances given on the `diff` command line.
#[derive(Debug, Clone, Default)]
pub(crate) struct DiffArgs {
    pub(crate) tolerant: bool,
    pub(crate) fail: Option<f64>,
    pub(crate) fail_percent: Option<f64>,
    pub(crate) hard_fail: Option<f64>,
    pub(crate) flip_mean: Option<f64>,
}

/// `kinetrace diff A.exr B.exr [--out DIR] [--tolerant ...]`: prints the comparison as JSON.
pub(crate) fn diff(a: &Path, b: &Path, out: Option<&Path>, args: &DiffArgs) -> Result<ExitCode> {
    let golden = FrameImage::read(a).map_err(JobError::from)?;
    let new = FrameImage::read(b).map_err(JobError::from)?;
    let d = ImageTolerances::default();
    let tol = ImageTolerances {
        mode: if args.tolerant { CompareMode::Tolerant } else { CompareMode::Exact },
        fail: args.fail.unwrap_or(d.fail),
        fail_percent: args.fail_percent.unwrap_or(d.fail_percent),
        hard_fail: args.hard_fail.unwrap_or(d.hard_fail),
        flip_mean: args.flip_mean.unwrap_or(d.flip_mean),
        ..d
    };
    for (name, v) in [
        ("--fail", tol.fail),
        ("--fail-percent", tol.fail_percent),
        ("--hard-fail", tol.hard_fail),
        ("--flip-mean", tol.flip_mean),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(JobError::input(format!("{name}: must be a number >= 0, got {v}")).into());
        }
    }
    let (cmp, map) = compare_frames(&golden, &new, &tol);
    let text = serde_json::to_string_pretty(&cmp)?;
    if let Some(dir) = out {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        write(&dir.join("diff.json"), text.as_bytes())?;
        let png = |p: pictures::Picture| p.png().map_err(|e| anyhow::anyhow!(e));
        write(&dir.join("a.png"), &png(pictures::beauty(&golden))?)?;
        write(&dir.join("b.png"), &png(pictures::beauty(&new))?)?;
        if (golden.width, golden.height) == (new.width, new.height) {
            write(&dir.join("diff.png"), &png(pictures::difference(&golden, &new))?)?;
            let map = map.unwrap_or_else(|| {
                golden::flip::flip_map(
                    &golden.srgb(),
                    &new.srgb(),
                    new.width,
                    new.height,
                    golden::flip::PIXELS_PER_DEGREE,
                )
            });
            write(&dir.join("flip.png"), &png(pictures::flip_heat(&map, new.width, new.height))?)?;
        }
    }
    println!("{text}");
    for f in cmp.failures() {
        eprintln!("{f}");
    }
    Ok(ExitCode::from(if cmp.passed { 0 } else { 3 }))
}

/// `kinetrace validate JOB.json [--frames] [--out DIR]`; `check` refuses a job before any
/// work (the memory limit).
pub(crate) fn validate(
    job: &Path,
    frames: Option<&str>,
    out: Option<PathBuf>,
    masks: bool,
    check: &dyn Fn(&jobs::LoadedJob) -> Result<(), JobError>,
) -> Result<ExitCode> {
    let loaded = load_job(job)?;
    check(&loaded)?;
    let frames = frames_arg(frames)?;
    let out_dir = out.unwrap_or_else(|| jobs::resolve(loaded.base_dir(), &loaded.spec().output.dir));
    let opts = ValidateOptions { frames, out_dir: Some(out_dir.clone()), mask_images: masks };
    let report = validate_job(&loaded, &opts)?;
    for w in &report.warnings {
        eprintln!("warning: {w}");
    }
    for f in report.frames.iter().filter(|f| !f.passed) {
        for c in f.checks.iter().filter(|c| !c.passed) {
            eprintln!("frame {}: check {} failed: {}", f.frame, c.check, c.message);
        }
    }
    let path = out_dir.join(jobs::layout::validate_report(&report.job));
    eprintln!(
        "validated {} frame(s) in {:.2} s, {} failed; report: {}",
        report.frames.len(),
        report.total_seconds,
        report.frames_failed.len(),
        path.display()
    );
    Ok(ExitCode::from(if report.passed { 0 } else { 3 }))
}
