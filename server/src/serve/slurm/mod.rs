//! `kinetrace serve --executor slurm`: accepted jobs render on a Slurm cluster instead of the
//! local worker pool. Clients see the same API (states, frame events, cancel, report,
//! downloads); only where the frames are rendered changes.
//!
//! Per job, the executor writes the job's `farm` Slurm export (the same sbatch array
//! script `kinetrace farm export --engine slurm` writes: array task i renders chunk i with
//! `kinetrace render --frames`) into the job's folder and submits it with `sbatch` (the
//! array only; the service merges the reports itself). It records the array's id in the
//! database, with a `farm_submitted` event, then follows the job from what comes back in
//! the job's output folder, as any farm job is followed: each verified frame record
//! (`<name>.<frame>.frame.json`, written after the frame's EXR and PNG) becomes a
//! `frame_done` event, and `squeue` says which tasks still run. When no task is left,
//! `jobs::merge_reports` joins the chunk reports into the job's report and the job ends:
//! completed (exit code 0, or 3 when a check failed) when every frame is there; otherwise
//! canceled (after a cancel) or failed, with the failed task's state, exit code and the
//! last line of its log.
//!
//! Cancel runs `scancel` on the array (the tasks stop at a tile boundary and keep their
//! finished frames). Crash safety: the array id is in the database, so a restarted server
//! re-attaches to it; a job claimed but not recorded as submitted is looked up in the queue
//! by its `--comment kinetrace:<job id>` before it is submitted again, and a resubmission
//! renders only the missing frames anyway (the renderer skips verified ones). A stopping
//! server leaves its Slurm jobs running.

pub(crate) mod commands;

use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::Duration;

use jobs::FrameRecord;
use jobs::Outcome;
use jobs::layout::FrameFiles;

use super::blobs::Blobs;
use super::job_end::JobEnd;
use super::job_files::{job_dir, materialize, strip_dir};
use super::metrics::Metrics;
use super::store::{JobRow, Store};
use super::worker::record_frame;
use commands::{Phase, TaskState};

/// Settings of the Slurm executor (`kinetrace serve --executor slurm ...`).
#[derive(Debug, Clone)]
pub(crate) struct SlurmSettings {
    /// Frames per array task (`--slurm-chunk`).
    pub(crate) chunk: usize,
    /// `--slurm-partition`; default: the cluster's default partition.
    pub(crate) partition: Option<String>,
    /// Render threads per task (`--threads`; also the tasks' `--cpus-per-task`).
    pub(crate) threads: Option<usize>,
    /// How often the queue and the output folders are looked at.
    pub(crate) poll: Duration,
}

struct Shared {
    store: Arc<Store>,
    blobs: Arc<Blobs>,
    metrics: Arc<Metrics>,
    data: PathBuf,
    settings: SlurmSettings,
    stopping: AtomicBool,
    wake: (Mutex<u64>, Condvar),
}

pub(crate) struct SlurmExecutor {
    shared: Arc<Shared>,
    thread: Mutex<Option<std::thread::JoinHandle<()>>>,
}

impl SlurmExecutor {
    pub(crate) fn start(
        store: Arc<Store>,
        blobs: Arc<Blobs>,
        metrics: Arc<Metrics>,
        data: PathBuf,
        settings: SlurmSettings,
    ) -> SlurmExecutor {
        let shared = Arc::new(Shared {
            store,
            blobs,
            metrics,
            data,
            settings,
            stopping: AtomicBool::new(false),
            wake: (Mutex::new(0), Condvar::new()),
        });
        let s = shared.clone();
        let thread = std::thread::Builder::new()
            .name("kinetrace-slurm".into())
            .spawn(move || executor_loop(&s))
            .expect("the OS starts the Slurm executor's thread");
        SlurmExecutor { shared, thread: Mutex::new(Some(thread)) }
    }

    /// A job was queued, or a cancel requested: look now rather than at the next poll.
    pub(crate) fn notify(&self) {
        let (m, cv) = &self.shared.wake;
        *m.lock().unwrap_or_else(|e| e.into_inner()) += 1;
        cv.notify_all();
    }

    /// The executor reads the cancel request from the database (so one made before a
    /// restart is honoured too) and runs `scancel`; this only wakes it.
    pub(crate) fn cancel(&self, _job_id: &str) -> bool {
        self.notify();
        true
    }

    /// Stops following the cluster. The Slurm jobs keep running; a restarted server
    /// re-attaches to them.
    pub(crate) fn shutdown(&self) {
        self.shared.stopping.store(true, Ordering::SeqCst);
        self.notify();
        if let Some(t) = self.thread.lock().unwrap_or_else(|e| e.into_inner()).take() {
            let _ = t.join();
        }
    }
}

/// A job on the cluster, as the executor follows it.
struct Tracked {
    job_id: String,
    name: String,
    out_dir: PathBuf,
    job_hash: String,
    /// The job's frames in order, split into the array's chunks (task i renders chunks[i]).
    chunks: Vec<Vec<i64>>,
    total: i64,
    array: String,
    /// Frames recorded done in the database.
    done: HashSet<i64>,
    /// Frames marked running (the first unfinished frame of each running task).
    marked_running: HashSet<i64>,
    scancel_sent: bool,
}

impl Tracked {
    fn missing(&self) -> Vec<i64> {
        self.chunks.iter().flatten().copied().filter(|f| !self.done.contains(f)).collect()
    }
}

fn executor_loop(s: &Arc<Shared>) {
    let mut tracked: HashMap<String, Tracked> = HashMap::new();
    match s.store.running_farm_runs() {
        Ok(runs) => {
            for run in runs {
                let Some(job) = s.store.job(&run.job_id).ok().flatten() else { continue };
                match prepare(s, &job) {
                    Ok(mut t) => {
                        tracing::info!("job {}: re-attached to Slurm array {}", job.id, run.farm_id);
                        t.array = run.farm_id;
                        tracked.insert(job.id.clone(), t);
                    }
                    Err(end) => finish(s, &job.id, end),
                }
            }
        }
        Err(e) => tracing::error!("cannot read the jobs on Slurm: {e}"),
    }
    loop {
        if s.stopping.load(Ordering::SeqCst) {
            return;
        }
        let seen = *s.wake.0.lock().unwrap_or_else(|e| e.into_inner());
        loop {
            match s.store.claim_next() {
                Ok(Some(job)) => match submit(s, &job) {
                    Ok(t) => {
                        tracked.insert(job.id.clone(), t);
                    }
                    Err(end) => finish(s, &job.id, end),
                },
                Ok(None) => break,
                Err(e) => {
                    tracing::error!("cannot take a job from the queue: {e}");
                    break;
                }
            }
        }
        let ids: Vec<String> = tracked.keys().cloned().collect();
        for id in ids {
            let t = tracked.get_mut(&id).expect("listed just now");
            let polled = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| poll(s, t)))
                .unwrap_or_else(|_| Some(JobEnd::failed("internal error: following the job on Slurm panicked", None)));
            if let Some(end) = polled {
                finish(s, &id, end);
                tracked.remove(&id);
            }
        }
        let (m, cv) = &s.wake;
        let guard = m.lock().unwrap_or_else(|e| e.into_inner());
        if *guard == seen && !s.stopping.load(Ordering::SeqCst) {
            let _ = cv.wait_timeout(guard, s.settings.poll);
        }
    }
}

fn finish(s: &Shared, job_id: &str, end: JobEnd) {
    tracing::info!("job {job_id}: {}{}", end.state(), end.error().map_or(String::new(), |e| format!(": {e}")));
    if let Err(e) = end.record(&s.store, job_id) {
        tracing::error!("job {job_id}: cannot record its end: {e}");
    }
    if let Err(e) = s.store.drop_farm_run(job_id) {
        tracing::error!("job {job_id}: cannot forget its Slurm array: {e}");
    }
}

/// [`prepare_job`], with a panic turned into the job's failure: one bad job must not stop the
/// executor's loop (and with it every other job's dispatch).
fn prepare(s: &Shared, job: &JobRow) -> Result<Tracked, JobEnd> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| prepare_job(s, job)))
        .unwrap_or_else(|_| Err(JobEnd::failed("internal error: preparing the job for Slurm panicked", None)))
}

/// Lays out the job's files, loads it (to validate it and learn its frames and content
/// hash), writes its sbatch script, and records the frames already finished on disk.
fn prepare_job(s: &Shared, job: &JobRow) -> Result<Tracked, JobEnd> {
    let failed = |msg: String| JobEnd::failed(msg, None);
    let spec_path = materialize(&s.blobs, &s.data, job)
        .and_then(std::path::absolute)
        .map_err(|e| failed(format!("cannot lay out the job's files: {e}")))?;
    let loaded = super::input_policy::load_checked(&spec_path)
        .map_err(|e| JobEnd::bad_input(strip_dir(&e.to_string(), &spec_path)))?;
    let dir = std::path::absolute(job_dir(&s.data, &job.id)).map_err(|e| failed(e.to_string()))?;
    let out_dir = dir.join("out");
    std::fs::create_dir_all(out_dir.join("logs"))
        .map_err(|e| failed(format!("cannot create the job's output folder: {e}")))?;
    let kinetrace = std::env::current_exe()
        .ok()
        .and_then(|p| p.to_str().map(String::from))
        .ok_or_else(|| failed("cannot find the kinetrace executable for the Slurm tasks".into()))?;
    let farm_job = farm::FarmJob {
        name: loaded.spec().name.clone(),
        job_file: spec_path.clone(),
        out_dir: out_dir.clone(),
        kinetrace,
        frames: loaded.frames().clone(),
        chunk_size: s.settings.chunk,
        threads: s.settings.threads,
        // Tasks succeed when their frames rendered; the verdict comes from the merge below.
        checks: farm::ChecksPolicy::Merge,
    };
    let target = farm::FarmTarget::Slurm(farm::slurm::SlurmOptions { partition: s.settings.partition.clone() });
    let script = farm::export(&target, &farm_job).map_err(|e| JobEnd::bad_input(e.to_string()))?;
    jobs::write_atomic(&dir.join("job.sbatch"), script.as_bytes()).map_err(|e| failed(e.to_string()))?;
    let chunks: Vec<Vec<i64>> = farm_job.chunks().into_iter().map(|c| c.frames).collect();
    let total = chunks.iter().map(|c| c.len() as i64).sum();
    let done: HashSet<i64> = s.store.done_frames(&job.id).map_err(|e| failed(e.to_string()))?.into_iter().collect();
    let mut t = Tracked {
        job_id: job.id.clone(),
        name: loaded.spec().name.clone(),
        out_dir,
        job_hash: loaded.content_hash().to_string(),
        chunks,
        total,
        array: String::new(),
        done,
        marked_running: HashSet::new(),
        scancel_sent: false,
    };
    // Frames finished before (a retry, a restart): found on disk, as `render` skips them.
    collect_frames(s, &mut t, true);
    Ok(t)
}

fn submit(s: &Shared, job: &JobRow) -> Result<Tracked, JobEnd> {
    let mut t = prepare(s, job)?;
    let comment = format!("kinetrace:{}", job.id);
    let dir = t.out_dir.parent().expect("out is inside the job's folder").to_path_buf();
    // A crash between sbatch and recording its id: the array is in the queue already.
    let existing = commands::find_by_comment(&comment).unwrap_or(None);
    let array = match existing {
        Some(a) => a,
        None => {
            let log = format!("{}/logs/{}.render.%A_%a.log", t.out_dir.display(), t.name);
            commands::sbatch(&dir.join("job.sbatch"), &log, &comment, None)
                .map_err(|e| JobEnd::failed(format!("cannot submit to Slurm: {e}"), None))?
        }
    };
    tracing::info!("job {} ({}): Slurm array {array}, {} task(s)", job.id, job.name, t.chunks.len());
    if let Err(e) = s.store.set_farm_run(&job.id, "slurm", &array, t.chunks.len() as i64) {
        // Not recorded: cancel it rather than leave an array nobody follows.
        let _ = commands::scancel(&array);
        return Err(JobEnd::failed(format!("cannot record the Slurm array {array}: {e}"), None));
    }
    t.array = array;
    Ok(t)
}

/// Records the frames whose verified records have appeared in the output folder.
fn collect_frames(s: &Shared, t: &mut Tracked, skipped: bool) {
    let pending: Vec<i64> = t.missing();
    for f in pending {
        if !t.out_dir.join(FrameFiles::new(&t.name, f).record()).is_file() {
            continue;
        }
        if let Some(rec) = FrameRecord::verified(&t.out_dir, &t.name, &t.job_hash, f) {
            t.done.insert(f);
            let progress = (t.done.len() as i64, t.total);
            record_frame(&s.store, &s.blobs, &s.metrics, &t.job_id, &t.out_dir, &rec.report, skipped, progress);
        }
    }
}

/// One look at a job: new frames, a cancel to pass on, the tasks' states. Returns how the
/// job ended once no task is left.
fn poll(s: &Shared, t: &mut Tracked) -> Option<JobEnd> {
    collect_frames(s, t, false);
    let cancel = s.store.cancel_requested(&t.job_id).unwrap_or(false);
    if cancel && !t.scancel_sent {
        match commands::scancel(&t.array) {
            Ok(()) => tracing::info!("job {}: scancel {}", t.job_id, t.array),
            Err(e) => tracing::error!("job {}: {e}", t.job_id),
        }
        t.scancel_sent = true;
    }
    let queue = match commands::squeue(&t.array) {
        Ok(q) => q,
        Err(e) => {
            // The controller may be restarting: look again at the next poll.
            tracing::warn!("job {}: {e}", t.job_id);
            return None;
        }
    };
    if !queue.is_empty() {
        for task in queue.iter().filter(|q| q.phase == Phase::Running) {
            let Some(chunk) = task.task.and_then(|i| t.chunks.get(i)) else { continue };
            if let Some(&f) = chunk.iter().find(|f| !t.done.contains(f))
                && t.marked_running.insert(f)
            {
                let _ = s.store.frame_running(&t.job_id, f);
            }
        }
        return None;
    }
    // Every task has ended: the last frames, the merged report, the outcome.
    collect_frames(s, t, false);
    let ends = commands::scontrol(&t.array);
    let checks_failed = match jobs::merge_reports(&t.out_dir, Some(&t.name), None) {
        Ok(report) => report.summary.frames_failed,
        Err(e) => {
            tracing::warn!("job {}: no merged report: {e}", t.job_id);
            Vec::new()
        }
    };
    let missing = t.missing();
    let log_tail = |task: usize| last_log_line(&t.out_dir.join("logs"), &t.name, &t.array, task);
    Some(outcome(&t.array, &missing, &checks_failed, cancel, &ends, &t.chunks, log_tail))
}

/// The last non-empty line of a task's log (`<name>.render.<array>_<task>.log`), which
/// holds kinetrace's error when the task failed.
fn last_log_line(logs: &Path, name: &str, array: &str, task: usize) -> Option<String> {
    let text = std::fs::read_to_string(logs.join(format!("{name}.render.{array}_{task}.log"))).ok()?;
    text.lines().map(str::trim).rfind(|l| !l.is_empty()).map(String::from)
}

/// How a job ends once none of its Slurm tasks is left, from the frames that came back,
/// the checks, whether a cancel was asked, and how the tasks ended.
pub(crate) fn outcome(
    array: &str,
    missing: &[i64],
    checks_failed: &[i64],
    cancel_requested: bool,
    ends: &[TaskState],
    chunks: &[Vec<i64>],
    log_tail: impl Fn(usize) -> Option<String>,
) -> JobEnd {
    if missing.is_empty() {
        return JobEnd::rendered(checks_failed);
    }
    let first_missing = missing.first().copied();
    if cancel_requested {
        return JobEnd::canceled();
    }
    let missing_text = farm::compact_spec(missing);
    // The task that holds the first missing frame, else any that did not complete.
    let owner = first_missing.and_then(|f| chunks.iter().position(|c| c.contains(&f)));
    let end = ends
        .iter()
        .find(|e| e.task.is_some() && e.task == owner && e.phase != Phase::Completed)
        .or_else(|| ends.iter().find(|e| matches!(e.phase, Phase::Failed | Phase::Cancelled)));
    let Some(e) = end else {
        let message = format!(
            "Slurm array {array} ended with frames missing: {missing_text} (Slurm no longer says how its tasks ended)"
        );
        return JobEnd::failed(message, first_missing);
    };
    let task = e.task.map_or(array.to_string(), |i| format!("{array}_{i}"));
    let how = match (e.signal, e.exit_code) {
        (Some(sig), _) => format!("ended {} (signal {sig})", e.state),
        (None, Some(c)) => format!("ended {} (exit code {c})", e.state),
        (None, None) => format!("ended {}", e.state),
    };
    let log = e.task.and_then(&log_tail).map(|l| format!(": {l}")).unwrap_or_default();
    let message = format!("Slurm task {task} {how}{log}; frames missing: {missing_text}");
    // The task's exit code is `render`'s (`jobs::outcome`): 2 is bad input, the rest failures.
    match e.exit_code {
        Some(2) => JobEnd::Ran { outcome: Outcome::BadInput, error: Some(message), frame: first_missing },
        _ => JobEnd::failed(message, first_missing),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn task(i: usize, state: &str, code: i32, signal: Option<i32>) -> TaskState {
        TaskState { task: Some(i), phase: commands::phase(state), state: state.into(), exit_code: Some(code), signal }
    }

    #[test]
    fn every_frame_back_completes_the_job_with_the_checks_exit_code() {
        let chunks = [vec![1, 2], vec![3]];
        let ends = [task(0, "COMPLETED", 0, None), task(1, "COMPLETED", 3, None)];
        assert_eq!(outcome("7", &[], &[], false, &ends, &chunks, |_| None), JobEnd::rendered(&[]));
        let end = outcome("7", &[], &[1, 3], false, &ends, &chunks, |_| None);
        assert_eq!((end.state(), end.exit_code()), ("completed", Some(3)));
        assert!(end.error().unwrap().contains("2 frame(s) failed"));
        // A cancel that came after the last frame does not undo the job.
        assert_eq!(outcome("7", &[], &[], true, &ends, &chunks, |_| None).state(), "completed");
    }

    #[test]
    fn a_cancel_with_frames_missing_is_canceled() {
        let chunks = [vec![1, 2], vec![3, 4]];
        let ends = [task(0, "COMPLETED", 0, None), task(1, "CANCELLED", 0, Some(15))];
        let end = outcome("7", &[4], &[], true, &ends, &chunks, |_| None);
        assert_eq!((end.state(), end.exit_code()), ("canceled", Some(143)));
    }

    #[test]
    fn a_failed_task_fails_the_job_naming_it_its_log_and_the_missing_frames() {
        let chunks = [vec![1, 2], vec![3, 4], vec![5]];
        let ends = [task(0, "COMPLETED", 0, None), task(1, "FAILED", 2, None), task(2, "COMPLETED", 0, None)];
        let log = |i: usize| (i == 1).then(|| "error: job: rig.path: no such file".to_string());
        let end = outcome("7", &[3, 4], &[], false, &ends, &chunks, log);
        assert_eq!((end.state(), end.exit_code()), ("failed", Some(2)));
        let JobEnd::Ran { frame, .. } = &end else { panic!("{end:?}") };
        assert_eq!(*frame, Some(3));
        let e = end.error().unwrap();
        assert!(e.contains("Slurm task 7_1 ended FAILED (exit code 2): error: job: rig.path"), "{e}");
        assert!(e.contains("frames missing: 3-4"), "{e}");

        // Exit code 1 (worth retrying) and a node failure are failures with exit code 1.
        let ends = [task(0, "NODE_FAIL", 0, None)];
        let end = outcome("7", &[1], &[], false, &ends, &chunks, |_| None);
        assert_eq!((end.state(), end.exit_code()), ("failed", Some(1)));
        assert!(end.error().unwrap().contains("ended NODE_FAIL"));
        // Slurm forgot the array (a server down longer than MinJobAge).
        let end = outcome("7", &[5], &[], false, &[], &chunks, |_| None);
        assert_eq!(end.state(), "failed");
        assert!(end.error().unwrap().contains("no longer says"));
    }
}
