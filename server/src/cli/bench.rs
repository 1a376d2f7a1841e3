//! `kinetrace bench rays`: raw rays against a mesh's triangles, one JSON line with the rate.

use std::path::Path;
use std::process::ExitCode;

use anyhow::Result;

/// Runs `kinetrace bench rays`.
pub(crate) fn rays(mesh: &Path, rays: &Path, threads: Option<usize>) -> Result<ExitCode> {
    let threads = threads.unwrap_or_else(jobs::all_cores);
    let result = super::ray_bench::bench_rays(mesh, rays, threads)?;
    println!("{}", result.json_line());
    Ok(ExitCode::SUCCESS)
}
