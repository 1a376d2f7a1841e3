//! End to end: `render.environment` as an equirectangular EXR map and `sphere` lights,
//! through `kinetrace render`; bad maps exit 2 with a sentence naming the field and file.

use crate::common;

use std::path::{Path, PathBuf};

use common::*;

/// Writes an RGB float EXR (`names` are the three channel names).
fn write_map(path: &Path, w: usize, h: usize, names: [&str; 3], f: impl Fn(usize, usize) -> [f32; 3]) {
    use exr::prelude::*;
    let channels: Vec<AnyChannel<FlatSamples>> = (0..3)
        .map(|c| AnyChannel::new(names[c], FlatSamples::F32((0..w * h).map(|i| f(i % w, i / w)[c]).collect())))
        .collect();
    let layer = Layer::new(
        (w, h),
        LayerAttributes::default(),
        Encoding::SMALL_LOSSLESS,
        AnyChannels::sort(channels.into_iter().collect()),
    );
    Image::from_layer(layer).write().to_file(path).unwrap();
}

/// Left half of the image red, right half blue (u < 1/2 holds the directions with x > 0).
fn red_blue(path: &Path) {
    write_map(path, 16, 8, ["R", "G", "B"], |x, _| if x < 8 { [1.0, 0.0, 0.0] } else { [0.0, 0.0, 1.0] });
}

/// A small job next to copies of the example's rig and clip: one frame, float beauty, a
/// camera on +z looking along -z, no ground (the sky fills the corners).
fn job_with(dir: &Path, edit: impl FnOnce(&mut serde_json::Value)) -> PathBuf {
    let ex = repo().join("examples/leg_walk");
    for f in ["leg.rig.json", "walk.clip.json"] {
        std::fs::copy(ex.join(f), dir.join(f)).unwrap();
    }
    let mut job: serde_json::Value =
        serde_json::from_slice(&std::fs::read(ex.join("leg_walk.job.json")).unwrap()).unwrap();
    job["output"] = serde_json::json!({"dir": "out", "pixel": "float", "png": false});
    job["frames"] = "1".into();
    job["render"]["width"] = 40.into();
    job["render"]["height"] = 30.into();
    job["render"]["spp"] = 4.into();
    job["render"]["ground"] = serde_json::Value::Null;
    job["render"]["camera"] = serde_json::json!({"type": "look_at", "from": [0, 0.5, 5], "to": [0, 0.5, 0]});
    edit(&mut job);
    let p = dir.join("job.json");
    std::fs::write(&p, serde_json::to_vec_pretty(&job).unwrap()).unwrap();
    p
}

fn render_job(job: &Path) -> (i32, String) {
    let o = run(&["render", job.to_str().unwrap()]);
    (o.status.code().unwrap_or(-1), stderr(&o))
}

/// RGB of pixel (x, y) of the job's first frame.
fn pixel(dir: &Path, x: usize, y: usize) -> [f32; 3] {
    let (w, _, ch) = read_exr(&dir.join("out/leg_walk.0001.exr"));
    let i = y * w + x;
    [ch["R"][i], ch["G"][i], ch["B"][i]]
}

#[test]
fn environment_map_is_seen_in_the_expected_directions() {
    // Looking along -z: the image's right side sees x > 0 (the map's left, red half), its
    // left side x < 0 (blue). Rotating the map by 180 degrees swaps them; intensity scales.
    for (rotation, intensity, right, left) in
        [(0.0, 1.0, [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]), (180.0, 2.0, [0.0, 0.0, 2.0], [2.0, 0.0, 0.0])]
    {
        let dir = tempfile::tempdir().unwrap();
        red_blue(&dir.path().join("sky.exr"));
        let job = job_with(dir.path(), |j| {
            j["render"]["environment"] =
                serde_json::json!({"type": "map", "path": "sky.exr", "intensity": intensity, "rotation_deg": rotation});
        });
        let (code, err) = render_job(&job);
        assert_eq!(code, 0, "{err}");
        for y in [0, 29] {
            assert_eq!(pixel(dir.path(), 39, y), right, "rotation {rotation}, right edge row {y}");
            assert_eq!(pixel(dir.path(), 0, y), left, "rotation {rotation}, left edge row {y}");
        }
    }
}

#[test]
fn constant_environment_and_sphere_lights_render() {
    // The original `[r, g, b]` form still parses; a sphere light on the right is seen
    // directly with its radiance.
    let dir = tempfile::tempdir().unwrap();
    let job = job_with(dir.path(), |j| {
        j["render"]["environment"] = serde_json::json!([0.1, 0.2, 0.3]);
        j["render"]["lights"] =
            serde_json::json!([{"type": "sphere", "center": [1.5, 0.5, 0], "radius": 0.3, "radiance": [5, 4, 3]}]);
    });
    let (code, err) = render_job(&job);
    assert_eq!(code, 0, "{err}");
    assert_eq!(pixel(dir.path(), 0, 0), [0.1, 0.2, 0.3]);
    let (_, _, ch) = read_exr(&dir.path().join("out/leg_walk.0001.exr"));
    let lit = (0..ch["R"].len()).filter(|&i| [ch["R"][i], ch["G"][i], ch["B"][i]] == [5.0, 4.0, 3.0]).count();
    assert!(lit >= 4, "{lit} pixels show the sphere light");
}

#[test]
fn bad_environment_maps_exit_2_naming_the_field_and_the_file() {
    type Setup = Box<dyn Fn(&Path)>;
    let cases: Vec<(&str, Setup, &[&str])> = vec![
        ("missing.exr", Box::new(|_| {}), &["render.environment.path: cannot read", "missing.exr", "no such file"]),
        (
            "text.exr",
            Box::new(|d| std::fs::write(d.join("text.exr"), "not an image").unwrap()),
            &["render.environment.path: cannot read", "text.exr"],
        ),
        (
            "nan.exr",
            Box::new(|d| {
                write_map(&d.join("nan.exr"), 4, 2, ["R", "G", "B"], |x, y| {
                    if (x, y) == (3, 1) { [0.0, f32::NAN, 0.0] } else { [1.0; 3] }
                })
            }),
            &["render.environment.path: cannot read", "nan.exr", "pixel (3, 1)", "G = NaN"],
        ),
        (
            "gray.exr",
            Box::new(|d| write_map(&d.join("gray.exr"), 4, 2, ["Y", "A", "Z"], |_, _| [1.0; 3])),
            &["render.environment.path: cannot read", "gray.exr", "no R, G and B channels (channels: A, Y, Z)"],
        ),
    ];
    for (file, setup, expected) in cases {
        let dir = tempfile::tempdir().unwrap();
        setup(dir.path());
        let job =
            job_with(dir.path(), |j| j["render"]["environment"] = serde_json::json!({"type": "map", "path": file}));
        let (code, err) = render_job(&job);
        assert_eq!(code, 2, "{file}: {err}");
        for e in expected {
            assert!(err.contains(e), "{file}: expected `{e}` in: {err}");
        }
        assert!(err.contains("job.json") && !err.contains("panicked"), "{err}");
        assert_eq!(err.trim().lines().count(), 1, "one sentence: {err}");
    }
    // Values and shapes are checked before any file is read.
    let cases = [
        (
            serde_json::json!({"type": "map", "path": "sky.exr", "intensity": -1}),
            "render.environment.intensity: must be >= 0",
        ),
        (
            serde_json::json!({"type": "map", "path": "sky.exr", "rotation_deg": "left"}),
            "render.environment.rotation_deg: invalid type",
        ),
        (serde_json::json!({"type": "hdri", "path": "sky.exr"}), "render.environment.type: unknown type `hdri`"),
        (serde_json::json!([1, -1, 0]), "render.environment: must be >= 0 in every channel"),
        (serde_json::json!({"type": "map", "path": ""}), "render.environment.path: must name an .exr file"),
    ];
    for (env, expected) in cases {
        let dir = tempfile::tempdir().unwrap();
        let job = job_with(dir.path(), |j| j["render"]["environment"] = env);
        let (code, err) = render_job(&job);
        assert_eq!(code, 2, "{expected}: {err}");
        assert!(err.contains(expected), "expected `{expected}` in: {err}");
    }
    let dir = tempfile::tempdir().unwrap();
    let job = job_with(dir.path(), |j| {
        j["render"]["lights"] =
            serde_json::json!([{"type": "sphere", "center": [0, 2, 0], "radius": 0, "radiance": [1, 1, 1]}]);
    });
    let (code, err) = render_job(&job);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("render.lights[0].radius: must be > 0"), "{err}");
}

#[test]
fn schema_accepts_both_environment_forms() {
    let o = run(&["schema"]);
    assert_eq!(o.status.code(), Some(0));
    let text = stdout(&o);
    let schema: serde_json::Value = serde_json::from_str(&text).unwrap();
    let defs = schema.get("$defs").or_else(|| schema.get("definitions")).expect("schema definitions");
    let env = &defs["EnvironmentSpec"];
    let variants = env["anyOf"].as_array().unwrap_or_else(|| panic!("EnvironmentSpec: {env}"));
    assert_eq!(variants.len(), 2, "{env}");
    assert!(defs["EnvironmentMapSpec"]["required"].as_array().unwrap().iter().any(|v| v == "path"));
    assert!(text.contains("\"sphere\""), "the sphere light is in the schema");
}
