//! Helpers shared by the end-to-end tests: run the real `kinetrace` binary, find the
//! bundled examples and the shared test assets, read EXR files back.
#![allow(dead_code)]

pub(crate) mod golden;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The repository root.
pub(crate) fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("server/ has a parent").to_path_buf()
}

/// The bundled leg-walk example job.
pub(crate) fn example_job() -> PathBuf {
    repo().join("examples/leg_walk/leg_walk.job.json")
}

/// A `kinetrace` command (the binary Cargo built for these tests).
pub(crate) fn kinetrace() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_kinetrace"));
    c.env("KINETRACE_LOG", "warn");
    c
}

/// Runs `kinetrace` with `args`, returning its output.
pub(crate) fn run(args: &[&str]) -> Output {
    kinetrace().args(args).output().expect("kinetrace runs")
}

pub(crate) fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

pub(crate) fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// The shared assets folder (`KINETRACE_ASSETS`, else `../shared/assets`), or `None` with
/// a clear message when it is absent; under CI a missing folder fails the test.
pub(crate) fn assets() -> Option<PathBuf> {
    test_support::assets()
}

/// Every channel of an EXR's first layer as f32 samples, by name, plus its size.
pub(crate) fn read_exr(path: &Path) -> (usize, usize, BTreeMap<String, Vec<f32>>) {
    use exr::prelude::*;
    let image = read_all_flat_layers_from_file(path).unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    let layer = &image.layer_data[0];
    let size = layer.size;
    let mut map = BTreeMap::new();
    for ch in &layer.channel_data.list {
        let values: Vec<f32> = ch.sample_data.values_as_f32().collect();
        map.insert(ch.name.to_string(), values);
    }
    (size.0, size.1, map)
}

/// A Python interpreter that has the official OpenEXR bindings (the independent reader):
/// `KINETRACE_PYTHON`, else `tests/peers/.venv`, installed on first use (see
/// `kinetrace_test_support::peer_python`).
pub(crate) fn python_with_openexr() -> Option<PathBuf> {
    test_support::peer_python("OpenEXR, numpy")
}
