//! `GET /v1/config`: what a client needs to know of this server before it submits: the
//! asset roots it reads in place (so `kinetrace submit` uploads only files outside them) and
//! the per-job limits it checks.

use std::sync::Arc;

use axum::Json;
use axum::extract::State;
use serde::Serialize;
use utoipa::ToSchema;

use super::App;

/// This server's settings that decide what a submission may be.
#[derive(Debug, Serialize, ToSchema)]
pub(crate) struct ServerConfig {
    /// Read-only folders (canonical absolute paths) a job may name files in by absolute
    /// path; those files are read in place and need not be uploaded.
    pub(crate) asset_roots: Vec<String>,
    /// Largest memory estimate of one job, in bytes (`null`: no limit).
    pub(crate) max_job_memory: Option<u64>,
    /// Largest `width x height x spp x frames (x motion_blur.steps)` of one job.
    pub(crate) max_job_samples: u64,
    /// Largest upload (a whole submission), in bytes.
    pub(crate) max_upload_bytes: usize,
}

/// The server's asset roots and per-job limits.
#[utoipa::path(get, path = "/v1/config", tag = "service",
    responses((status = 200, description = "the server's asset roots and limits", body = ServerConfig)),
    security(("bearer" = [])))]
pub(crate) async fn show(State(app): State<Arc<App>>) -> Json<ServerConfig> {
    let limits = &app.config.limits;
    Json(ServerConfig {
        asset_roots: super::input_policy::asset_roots().iter().map(|r| r.display().to_string()).collect(),
        max_job_memory: super::input_policy::max_job_memory(),
        max_job_samples: limits.max_job_samples,
        max_upload_bytes: limits.max_body_bytes,
    })
}
