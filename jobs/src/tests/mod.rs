//! Tests that reach inside the core (the evaluator, the scene builder, the motion checks)
//! with real assets; the tests of the public API are in `jobs/tests/`.

mod file_skinning;
mod gltf_reference;
mod motion_calibration;
mod textured_render;
