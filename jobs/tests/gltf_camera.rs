//! Cameras through `run_job`: a glTF camera by name (fixed and animated), depth of field on
//! every kind of camera, motion blur, and the errors for bad camera specs.
//!
//! The glTF is written by the test: a unit quad facing +z, a camera `Main` on node `CamNode`
//! at (0, 0.5, 4), a camera `Track` on node `Dolly` whose translation is animated from
//! (0, 0.5, 4) at t = 0 to (1, 0.5, 4) at t = 1, and an orthographic camera `Top`.

use std::path::Path;

use kinetrace_jobs::load_spec;
use kinetrace_jobs::spec::parse_spec;
use kinetrace_jobs::{NoProgress, Report, RunOptions, run_job};

fn base64(bytes: &[u8]) -> String {
    const T: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::new();
    for c in bytes.chunks(3) {
        let n =
            (u32::from(c[0]) << 16) | (u32::from(*c.get(1).unwrap_or(&0)) << 8) | u32::from(*c.get(2).unwrap_or(&0));
        for i in 0..4 {
            if i <= c.len() {
                out.push(T[(n >> (18 - 6 * i) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

fn gltf() -> String {
    let mut buf = Vec::new();
    // 0..48: quad positions; 48..60: indices (u16); 60..68: times; 68..92: translations.
    for p in [[-0.5f32, 0.0, 0.0], [0.5, 0.0, 0.0], [0.5, 1.0, 0.0], [-0.5, 1.0, 0.0]] {
        p.iter().for_each(|v| buf.extend(v.to_le_bytes()));
    }
    for i in [0u16, 1, 2, 0, 2, 3] {
        buf.extend(i.to_le_bytes());
    }
    for t in [0.0f32, 1.0] {
        buf.extend(t.to_le_bytes());
    }
    for p in [[0.0f32, 0.5, 4.0], [1.0, 0.5, 4.0]] {
        p.iter().for_each(|v| buf.extend(v.to_le_bytes()));
    }
    // 92..112: times of the quad's shuttle; 112..172: its translations (x = 0 at t = 0, 0.5,
    // 1: the frames of an fps-2 job see it still, and it moves in between).
    for t in [0.0f32, 0.25, 0.5, 0.75, 1.0] {
        buf.extend(t.to_le_bytes());
    }
    for x in [0.0f32, 1.0, 0.0, -1.0, 0.0] {
        [x, 0.0, 0.0].iter().for_each(|v| buf.extend(v.to_le_bytes()));
    }
    let json = serde_json::json!({
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0, 1, 2, 3]}],
        "nodes": [
            {"name": "Quad", "mesh": 0},
            {"name": "CamNode", "camera": 0, "translation": [0.0, 0.5, 4.0]},
            {"name": "Dolly", "camera": 1, "translation": [0.0, 0.5, 4.0]},
            {"name": "Ortho", "camera": 2, "translation": [0.0, 5.0, 0.0]}
        ],
        "cameras": [
            {"name": "Main", "type": "perspective", "perspective": {"yfov": 0.7, "aspectRatio": 2.0, "znear": 0.1}},
            {"name": "Track", "type": "perspective", "perspective": {"yfov": 0.7, "znear": 0.1}},
            {"name": "Top", "type": "orthographic", "orthographic": {"xmag": 1, "ymag": 1, "znear": 0.1, "zfar": 10}}
        ],
        "meshes": [{"name": "quad", "primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
        "animations": [{"name": "dolly",
                        "channels": [{"sampler": 0, "target": {"node": 2, "path": "translation"}},
                                     {"sampler": 1, "target": {"node": 0, "path": "translation"}}],
                        "samplers": [{"input": 2, "output": 3, "interpolation": "LINEAR"},
                                     {"input": 4, "output": 5, "interpolation": "LINEAR"}]}],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3",
             "min": [-0.5, 0.0, 0.0], "max": [0.5, 1.0, 0.0]},
            {"bufferView": 1, "componentType": 5123, "count": 6, "type": "SCALAR"},
            {"bufferView": 2, "componentType": 5126, "count": 2, "type": "SCALAR", "min": [0.0], "max": [1.0]},
            {"bufferView": 3, "componentType": 5126, "count": 2, "type": "VEC3"},
            {"bufferView": 4, "componentType": 5126, "count": 5, "type": "SCALAR", "min": [0.0], "max": [1.0]},
            {"bufferView": 5, "componentType": 5126, "count": 5, "type": "VEC3"}
        ],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": 48},
            {"buffer": 0, "byteOffset": 48, "byteLength": 12},
            {"buffer": 0, "byteOffset": 60, "byteLength": 8},
            {"buffer": 0, "byteOffset": 68, "byteLength": 24},
            {"buffer": 0, "byteOffset": 92, "byteLength": 20},
            {"buffer": 0, "byteOffset": 112, "byteLength": 60}
        ],
        "buffers": [{"byteLength": buf.len(),
                     "uri": format!("data:application/octet-stream;base64,{}", base64(&buf))}]
    });
    json.to_string()
}

/// Runs a job on the test glTF with `render` merged into a small render section.
fn run(dir: &Path, rig: &str, frames: &str, render: serde_json::Value) -> Result<Report, String> {
    run_to(dir, rig, frames, render).map(|(r, _)| r)
}

/// [`run`], also returning the EXR bytes of every frame.
fn run_to(dir: &Path, rig: &str, frames: &str, render: serde_json::Value) -> Result<(Report, Vec<Vec<u8>>), String> {
    run_subset(dir, rig, frames, None, render)
}

/// [`run_to`] rendering only `subset` of the spec's `frames` when given.
fn run_subset(
    dir: &Path,
    rig: &str,
    frames: &str,
    subset: Option<&str>,
    render: serde_json::Value,
) -> Result<(Report, Vec<Vec<u8>>), String> {
    let mut r = serde_json::json!({"width": 32, "height": 24, "spp": 4, "max_depth": 2});
    r.as_object_mut().unwrap().extend(render.as_object().unwrap().clone());
    let out = dir.join(format!("out-{}", dir.read_dir().unwrap().count()));
    let mut job = serde_json::json!({
        "version": 1, "name": "cam", "rig": {"path": rig}, "frames": frames, "fps": 2,
        "render": r, "output": {"dir": out.to_string_lossy(), "png": false}, "checks": {}
    });
    if rig.ends_with(".json") {
        job["clip"] = serde_json::json!({"kind": "rest"});
    }
    let text = job.to_string();
    let (spec, _) = parse_spec(&text, "job").map_err(|e| e.to_string())?;
    let job = load_spec(spec, None, dir.to_path_buf()).map_err(|e| e.to_string())?;
    let subset = subset.map(|f| kinetrace_jobs::FrameSet::parse(f).unwrap());
    let opts = RunOptions { threads: Some(2), frames: subset, ..Default::default() };
    let report = run_job(&job, &opts, &NoProgress).map_err(|e| e.to_string())?;
    let exrs = report.frames.iter().map(|f| std::fs::read(out.join(&f.exr)).unwrap()).collect();
    Ok((report, exrs))
}

fn setup() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("cams.gltf"), gltf()).unwrap();
    dir
}

fn close(a: [f32; 3], b: [f32; 3]) -> bool {
    a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-5)
}

#[test]
fn a_gltf_camera_is_placed_by_its_node() {
    let dir = setup();
    let report = run(dir.path(), "cams.gltf", "0-1", serde_json::json!({"camera": {"type": "gltf", "name": "Main"}}))
        .unwrap_or_else(|e| panic!("{e}"));
    let c = &report.camera;
    assert_eq!(c.gltf_camera.as_deref(), Some("Main"));
    assert!(close(c.from, [0.0, 0.5, 4.0]), "{c:?}");
    // glTF cameras look down the node's -Z with +Y up.
    assert!(close(c.to, [0.0, 0.5, 3.0]) && close(c.up, [0.0, 1.0, 0.0]), "{c:?}");
    assert!((c.fov_y_deg - 0.7f32.to_degrees()).abs() < 1e-4);
    // aspectRatio 2 against a 32x24 image: a warning, the image keeps its size.
    assert!(report.warnings.iter().any(|w| w.contains("aspectRatio") && w.contains("32x24")), "{:?}", report.warnings);
    // The node is not animated, but a glTF camera reports its frames' cameras.
    assert_eq!(report.frames.len(), 2);
    assert!(
        report.frames.iter().all(|f| f.camera.as_ref().is_some_and(|fc| close(fc.from, c.from) && close(fc.to, c.to)))
    );
    // By node name too.
    let by_node =
        run(dir.path(), "cams.gltf", "0", serde_json::json!({"camera": {"type": "gltf", "name": "CamNode"}})).unwrap();
    assert!(close(by_node.camera.from, c.from));
}

#[test]
fn an_animated_gltf_camera_follows_its_node() {
    let dir = setup();
    let (report, exrs) =
        run_to(dir.path(), "cams.gltf", "0-2", serde_json::json!({"camera": {"type": "gltf", "name": "Track"}}))
            .unwrap_or_else(|e| panic!("{e}"));
    // fps 2: frames 0, 1, 2 are t = 0, 0.5, 1; x goes 0 -> 1 linearly.
    for (f, x) in report.frames.iter().zip([0.0, 0.5, 1.0]) {
        let cam = f.camera.as_ref().unwrap();
        assert!(close(cam.from, [x, 0.5, 4.0]), "frame {}: {cam:?}", f.frame);
        assert!(close(cam.to, [x, 0.5, 3.0]), "frame {}: {cam:?}", f.frame);
    }
    assert!(close(report.camera.from, [0.0, 0.5, 4.0]));
    // The frames see the quad from different places.
    assert_ne!(exrs[0], exrs[2]);
}

#[test]
fn depth_of_field_defaults_its_focus_and_changes_the_image() {
    let dir = setup();
    let look = serde_json::json!({"type": "look_at", "from": [0.0, 0.5, 4.0], "to": [0.0, 0.5, 0.0], "fov_y_deg": 30});
    let mut with_dof = look.clone();
    with_dof["depth_of_field"] = serde_json::json!({"aperture_radius": 0.0});
    let mut blurry = look.clone();
    blurry["depth_of_field"] = serde_json::json!({"aperture_radius": 0.3, "focus_distance": 1.0});
    let exr = |camera: &serde_json::Value| {
        run_to(dir.path(), "cams.gltf", "0", serde_json::json!({ "camera": camera })).unwrap()
    };
    let (pin, pin_exr) = exr(&look);
    let (zero, zero_exr) = exr(&with_dof);
    // Aperture 0 is the pinhole, bit for bit.
    assert_eq!(pin_exr, zero_exr);
    let dof = zero.camera.depth_of_field.unwrap();
    // The focus defaults to the distance to `to`.
    assert_eq!((dof.aperture_radius, dof.focus_distance), (0.0, 4.0));
    assert!(pin.camera.depth_of_field.is_none());
    let (b, b_exr) = exr(&blurry);
    assert_eq!(b.camera.depth_of_field.unwrap().focus_distance, 1.0);
    assert_ne!(b_exr, pin_exr);
    // A glTF camera focuses on the clip's centre: the quad's centre (0, 0.5, 0) is 4 ahead.
    let g = run(
        dir.path(),
        "cams.gltf",
        "0",
        serde_json::json!({"camera": {"type": "gltf", "name": "Main", "depth_of_field": {"aperture_radius": 0.1}}}),
    )
    .unwrap();
    assert!((g.camera.depth_of_field.unwrap().focus_distance - 4.0).abs() < 1e-4);
}

#[test]
fn bad_camera_specs_are_refused_naming_the_field() {
    let dir = setup();
    let leg = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/leg_walk/leg.rig.json");
    let leg = leg.to_string_lossy();
    let gltf = |name: &str| serde_json::json!({"camera": {"type": "gltf", "name": name}});
    let cases = [
        ("cams.gltf", gltf("Nope"), vec!["render.camera.name", "no camera 'Nope'", "'Main' (node 'CamNode')", "'Top'"]),
        ("cams.gltf", gltf("Top"), vec!["camera 'Top' is orthographic; only perspective cameras are supported"]),
        (&*leg, gltf("Main"), vec!["render.camera.name", "gltf"]),
        ("cams.gltf", gltf(""), vec!["render.camera.name"]),
        (
            "cams.gltf",
            serde_json::json!({"camera": {"type": "auto", "depth_of_field": {"aperture_radius": -1.0}}}),
            vec!["render.camera.depth_of_field.aperture_radius"],
        ),
        (
            "cams.gltf",
            serde_json::json!({"camera": {"type": "auto", "depth_of_field": {"aperture_radius": 0.1, "focus_distance": 0}}}),
            vec!["render.camera.depth_of_field.focus_distance"],
        ),
        ("cams.gltf", serde_json::json!({"motion_blur": {"shutter": 1.5}}), vec!["render.motion_blur.shutter"]),
        ("cams.gltf", serde_json::json!({"motion_blur": {"steps": 0}}), vec!["render.motion_blur.steps"]),
        ("cams.gltf", serde_json::json!({"motion_blur": {"steps": 65}}), vec!["render.motion_blur.steps"]),
        ("cams.gltf", serde_json::json!({"motion_blur": {"shuter": 0.5}}), vec!["render.motion_blur", "shuter"]),
    ];
    for (rig, render, needles) in cases {
        let err = run(dir.path(), rig, "0", render.clone()).map(|_| ()).unwrap_err();
        for n in needles {
            assert!(err.contains(n), "{render}: {err} (expected '{n}')");
        }
    }
}

#[test]
fn motion_blur_runs_per_slice_and_degenerate_blur_is_no_blur() {
    let dir = setup();
    let cam = serde_json::json!({"type": "gltf", "name": "Track"});
    let (_, still) = run_to(dir.path(), "cams.gltf", "1", serde_json::json!({"camera": cam})).unwrap();
    let render = serde_json::json!({"camera": cam, "motion_blur": {"shutter": 1.0, "steps": 4}});
    let (blur, blurred) = run_to(dir.path(), "cams.gltf", "1", render).unwrap();
    assert_eq!(blur.settings.motion_blur.unwrap().steps, 4);
    assert_ne!(still, blurred, "a moving camera with a shutter must blur");
    for mb in [serde_json::json!({"shutter": 0.8, "steps": 1}), serde_json::json!({"shutter": 0.0, "steps": 8})] {
        let (_, exrs) =
            run_to(dir.path(), "cams.gltf", "1", serde_json::json!({"camera": cam, "motion_blur": mb})).unwrap();
        assert_eq!(exrs, still, "{mb}");
    }
    // The frame's camera is the one at its own time, not a slice's.
    assert!(close(blur.frames[0].camera.as_ref().unwrap().from, [0.5, 0.5, 4.0]));
}

#[test]
fn a_mesh_still_on_every_frame_but_moving_between_them_blurs_the_same_in_any_chunk() {
    // The quad is at x = 0 on frames 0, 1, 2 (t = 0, 0.5, 1) and shuttles in between, the
    // other way after t = 0.5, so it is flagged static (it is on every frame) but each slice
    // sees it elsewhere on each frame: the slices' BVHs must follow it, and frame 1 renders
    // the same bits alone as after frame 0 (slice BVHs carried over from frame 0).
    let dir = setup();
    let cam = serde_json::json!({"type": "look_at", "from": [0.0, 0.5, 4.0], "to": [0.0, 0.5, 0.0]});
    let render = serde_json::json!({"camera": cam, "motion_blur": {"shutter": 0.5, "steps": 4}});
    let (_, both) = run_subset(dir.path(), "cams.gltf", "0-2", Some("0-1"), render.clone()).unwrap();
    let (_, alone) = run_subset(dir.path(), "cams.gltf", "0-2", Some("1"), render).unwrap();
    assert_eq!(both[1], alone[0]);
    let (_, still) = run_subset(dir.path(), "cams.gltf", "0-2", Some("1"), serde_json::json!({"camera": cam})).unwrap();
    assert_ne!(still[0], alone[0], "the quad moves within the shutter");
}
