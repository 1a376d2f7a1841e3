//! kinetrace's jobs layer: the job spec, frame planning, the render pipeline, checks and
//! reports. Every front end (the CLI today, the REST server and farm integrations later)
//! runs jobs through [`load_job`] and [`run_job`], so they all run the very same code.

pub mod camera;
pub mod checks;
pub mod error;
pub mod evaluate;
pub mod farm;
pub mod frames;
pub mod load;
pub mod motion;
pub mod pipeline;
pub mod pose;
pub mod report;
pub mod scene;
pub mod spec;

pub use error::JobError;
pub use frames::FrameSet;
pub use load::{LoadedJob, load_job};
pub use pipeline::{NoProgress, Progress, RunOptions, run_job};
pub use report::Report;
pub use spec::{JobSpec, json_schema};
