//! kinetrace's end-to-end tests, one module per area, in one test binary: they drive the
//! real `kinetrace` binary and the real HTTP server (on loopback), read EXRs back with an
//! independent reader, and compare against other tools. One binary links the workspace
//! once, where sixteen did it sixteen times (most of the test build). Run one area with
//! `cargo test --workspace --test e2e render_example::`.

mod common;
mod server_harness;

mod architecture;
mod bad_input;
mod environment_map;
mod farm_export;
mod fbx_rigs;
mod golden_check;
mod golden_html;
mod golden_tools;
mod ik_render;
mod input_memory;
mod inspect;
mod pose_assets;
mod pose_job;
mod render_example;
mod run_contract;
mod serve_api;
mod serve_crash;
mod serve_errors;
mod serve_hardening;
mod serve_outputs;
mod serve_sandbox;
mod serve_session;
mod serve_web;
mod usd_formats;
