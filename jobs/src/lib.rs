//! kinetrace's jobs core: the job spec, frame planning, the render pipeline, checks and
//! reports. Every channel (the CLI, the REST service, the farm exports of `kinetrace-farm`,
//! the golden cases of `kinetrace-golden`) runs jobs through [`load_job`] and [`run_job`], so
//! they all run the very same code.

pub mod camera;
pub mod cancel;
pub mod checks;
pub mod error;
pub mod evaluate;
pub mod frame_record;
pub mod frames;
pub mod inputs;
pub mod inspect;
pub mod job_warnings;
pub mod layout;
pub mod load;
pub mod memory;
pub mod merge;
pub mod motion_analysis;
pub mod motion_blur;
pub mod motion_plot;
pub mod outcome;
pub mod pipeline;
pub mod plan;
pub mod pose_query;
pub mod ray_bench;
pub mod report;
pub mod scene;
pub mod spec;
pub mod threads;
pub mod validate_job;

pub use cancel::CancelToken;
pub use error::{InputError, JobError, Problem};
pub use frames::FrameSet;
pub use inputs::{ReferencedFile, content_hash, referenced_files};
pub use load::{LoadedJob, load_job};
pub use merge::merge_reports;
pub use pipeline::{NoProgress, Progress, RunOptions, run_job};
/// The platform a render's exact bits belong to (the golden cases record it), from the
/// renderer.
pub use raytracer::render_platform;
/// The sRGB transfer curve, the renderer's (one definition for every image kinetrace reads or
/// writes).
pub use raytracer::srgb;
pub use report::Report;
pub use spec::{JobSpec, json_schema};
