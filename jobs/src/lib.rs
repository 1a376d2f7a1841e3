//! kinetrace's jobs core: the job spec, frame planning, the render pipeline, checks and
//! reports. Every channel (the CLI, the REST service, the farm exports of `kinetrace-farm`,
//! the golden cases of `kinetrace-golden`) runs jobs through [`load_job`] and [`run_job`], so
//! they all run the very same code.
//!
//! The modules are private; this page is the whole API, in five parts: the job file
//! ([`spec`], [`parse_spec`], [`json_schema`]), loading ([`load_job`], [`LoadedJob`],
//! [`InputPolicy`], the files a job reads), running ([`run_job`], [`RunOptions`],
//! [`Progress`], [`validate_job`], [`Posing`]), what a run leaves behind ([`layout`],
//! [`Report`], [`FrameRecord`], [`merge_reports`], [`Outcome`]) and errors ([`JobError`]).
//! The `anim` and `raytracer` types that appear in it are re-exported under [`anim`] and
//! [`raytracer`].

mod camera;
mod cancel;
mod checks;
mod error;
mod evaluate;
mod files;
mod frame_record;
mod frames;
mod inputs;
mod inspect;
mod job_warnings;
pub mod layout;
mod load;
mod memory;
mod merge;
mod motion_analysis;
mod motion_blur;
mod motion_plot;
mod outcome;
mod pipeline;
mod plan;
mod posing;
mod report;
mod scene;
pub mod spec;
#[cfg(test)]
mod tests;
mod threads;
mod validate_job;

/// The animation crate, for the types the API carries ([`LoadedJob::rig`], skinning methods).
pub use anim;
/// The renderer, for the types the API carries (the environment, render statistics).
pub use raytracer;

// ---- the job file
pub use spec::{JobSpec, json_schema, parse_spec};

// ---- loading: a validated job with its rig and clip
pub use inputs::{
    ReferencedFile, Sandbox, content_hash, document_uris, escape_reason, fbx_texture_files, is_fbx, is_glb,
    referenced_files, resolve, sha256_hex, spec_file_fields, usd_layer_files,
};
pub use load::{InputPolicy, LoadedJob, UNNAMED_JOB, load_job, load_job_with, load_spec};
pub use memory::{MemoryEstimate, check_memory, default_limit, human_bytes, parse_size};
pub use rayon::ThreadPool;
pub use threads::{MAX_THREADS, all_cores, check_threads, worker_pool};

// ---- running
pub use cancel::CancelToken;
pub use frames::FrameSet;
pub use job_warnings::job_warnings;
pub use pipeline::{NoProgress, Progress, RunOptions, frames_to_run, output_dir, report_path, run_job};
pub use posing::{PoseAt, PoseClip, Posed, Posing};
pub use validate_job::{ValidateOptions, ValidateReport, validate_job};

// ---- what a run leaves behind
pub use checks::details as check_details;
pub use checks::{CheckName, CheckResult, SLAB_ALLOWANCE};
pub use files::{copy_atomic, png_bytes, write_atomic};
pub use frame_record::{FileDigest, FrameRecord};
pub use inspect::{INSPECT_FORMAT, Inspection, inspect};
pub use merge::merge_reports;
pub use motion_plot::motion_html;
pub use outcome::{ChecksExit, Outcome};
pub use report::{FrameReport, IkGoalReport, Report};

// ---- errors
pub use error::{ErrorKind, FieldPath, InputError, JobError, Problem, Segment};

/// The platform a render's exact bits belong to (the golden cases record it), from the
/// renderer.
pub use raytracer::render_platform;
/// The sRGB transfer curve, the renderer's (one definition for every image kinetrace reads or
/// writes).
pub use raytracer::srgb;
