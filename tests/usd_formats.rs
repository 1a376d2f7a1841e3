//! End to end: USD rigs and clips through the real binary, on UsdSkel files made from the
//! shared glTF samples by usd-core (`tests/peers/usd/make_assets.py`, run once into
//! `$CARGO_TARGET_TMPDIR/usd-e2e-assets`).
//!
//! * `render` of the Fox as `.usdz` with its Walk animation gives the frames of `Fox.glb`'s
//!   Walk: measured at 320x240, 16 spp, frames 1-3, the largest channel difference was 6/255
//!   and at most 2 of 76,800 pixels differed by more than 2/255 (the vertices differ by
//!   at most 2.3e-5 on a model 175 units across, `anim/tests/usd_reference.rs`); the test
//!   allows 12/255 and 0.2 % of the pixels over 2/255;
//! * `inspect` says what the stage is and how it was converted; `pose` and `validate` take
//!   USD rigs and a USD clip retargeted onto a glTF rig;
//! * bad files (truncated, wrong content, a zip bomb, a reference cycle, a reference out of
//!   the folder) fail with an error naming the file and what is wrong, never a crash.

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;

use crate::common::*;

/// The converted files; `None` when the shared assets are missing (outside CI).
fn usd_assets() -> Option<(PathBuf, PathBuf)> {
    let gltf = test_support::require_asset(&["gltf/Fox.glb", "gltf/RiggedFigure.glb"])?.join("gltf");
    let python = test_support::peer_python("pxr, pygltflib")?;
    let out = Path::new(env!("CARGO_TARGET_TMPDIR")).join("usd-e2e-assets");
    let lock = File::create(Path::new(env!("CARGO_TARGET_TMPDIR")).join("usd-e2e-assets.lock")).unwrap();
    lock.lock().unwrap();
    if !out.join(".done").exists() {
        let o = Command::new(&python)
            .arg(repo().join("tests/peers/usd/make_assets.py"))
            .arg(&gltf)
            .arg(&out)
            .output()
            .unwrap();
        assert!(o.status.success(), "make_assets.py failed: {}", String::from_utf8_lossy(&o.stderr));
    }
    drop(lock);
    Some((gltf, out))
}

fn job(dir: &Path, name: &str, rig: &Path, clip: serde_json::Value) -> PathBuf {
    let job = serde_json::json!({
        "version": 1,
        "name": name,
        "rig": { "path": rig },
        "clip": clip,
        "frames": "1-2",
        "fps": 24,
        "skinning": "lbs",
        "render": {
            "width": 96, "height": 72, "spp": 4, "max_depth": 3, "seed": 7,
            "camera": { "type": "auto", "direction": [0.6, 0.2, 1.0], "fov_y_deg": 35, "margin": 1.05 },
            "lights": [{ "type": "sun", "direction": [0.5, -1.0, -0.6], "irradiance": [2.4, 2.3, 2.1], "angular_diameter_deg": 2.0 }],
            "ground": { "albedo": [0.45, 0.47, 0.5] },
            "environment": [0.28, 0.31, 0.36]
        },
        "output": { "dir": dir.join(name), "png": true }
    });
    let path = dir.join(format!("{name}.job.json"));
    std::fs::write(&path, serde_json::to_vec_pretty(&job).unwrap()).unwrap();
    path
}

fn png(path: &Path) -> image::RgbImage {
    image::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display())).to_rgb8()
}

#[test]
fn the_usd_fox_walk_renders_like_the_glb() {
    let Some((gltf, usd)) = usd_assets() else { return };
    let dir = tempfile::tempdir().unwrap();
    let walk = serde_json::json!({ "kind": "embedded", "animation": "Walk" });
    for (name, rig) in [("glb", gltf.join("Fox.glb")), ("usdz", usd.join("Fox.usdz"))] {
        let o = run(&["render", job(dir.path(), name, &rig, walk.clone()).to_str().unwrap()]);
        assert!(o.status.success(), "render {name}: {}", stderr(&o));
    }
    for frame in [1, 2] {
        let a = png(&dir.path().join(format!("glb/glb.{frame:04}.png")));
        let b = png(&dir.path().join(format!("usdz/usdz.{frame:04}.png")));
        assert_eq!(a.dimensions(), b.dimensions());
        let (mut worst, mut off) = (0u8, 0usize);
        for (p, q) in a.pixels().zip(b.pixels()) {
            let d = (0..3).map(|c| p[c].abs_diff(q[c])).max().unwrap();
            worst = worst.max(d);
            off += usize::from(d > 2);
        }
        let n = (a.width() * a.height()) as usize;
        eprintln!("frame {frame}: max channel difference {worst}/255, {off} of {n} pixels over 2/255");
        assert!(worst <= 12 && off * 500 <= n, "frame {frame}: max difference {worst}, {off} pixels over 2/255");
    }
}

#[test]
fn inspect_pose_and_validate_take_usd_rigs_and_clips() {
    let Some((gltf, usd)) = usd_assets() else { return };
    let o = run(&["inspect", "--json", usd.join("CesiumMan_zup_cm.usda").to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["kind"], "usd");
    assert_eq!(v["usd"]["up_axis"], "Z");
    assert_eq!(v["usd"]["meters_per_unit"], 0.01);
    assert!(v["usd"]["conversion"].as_str().unwrap().contains("-90 degrees about X"));
    assert_eq!(v["animations"][0]["name"], "animation_0");
    // The composed Fox: the variant's animation first.
    let o = run(&["inspect", "--json", usd.join("Fox_composed.usda").to_str().unwrap()]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["animations"][0]["name"], "Walk", "{}", stderr(&o));

    // pose: a USD rig with its own clip, and a USD clip retargeted onto the glTF CesiumMan.
    let pose = |args: &[&str]| -> serde_json::Value {
        let mut all = vec!["pose"];
        all.extend_from_slice(args);
        let o = run(&all);
        assert!(o.status.success(), "kinetrace {all:?}: {}", stderr(&o));
        serde_json::from_slice(&o.stdout).unwrap()
    };
    let own = pose(&["--rig", usd.join("RiggedFigure.usdc").to_str().unwrap(), "--frames", "0-24:12", "--fps", "24"]);
    assert_eq!(own["samples"].as_array().unwrap().len(), 3);
    let moved = pose(&[
        "--rig",
        gltf.join("CesiumMan-embedded-pre2020.gltf").to_str().unwrap(),
        "--clip",
        usd.join("CesiumMan.usdc").to_str().unwrap(),
        "--frames",
        "0-24:12",
        "--fps",
        "24",
    ]);
    let joint = |s: usize| moved["samples"][s]["joints"][3]["rotation"].clone();
    assert_ne!(joint(0), joint(1), "the retargeted USD clip moves the rig");

    // validate: a job with a USD clip kind loads, binds and is judged on every frame (the
    // deformation checks' verdict on the retargeted motion is theirs, not this test's).
    let dir = tempfile::tempdir().unwrap();
    let clip = serde_json::json!({ "kind": "usd", "path": usd.join("CesiumMan.usdc"), "animation": "animation_0" });
    let job = job(dir.path(), "retarget", &gltf.join("CesiumMan-embedded-pre2020.gltf"), clip);
    let o = run(&["validate", job.to_str().unwrap()]);
    let err = stderr(&o);
    assert!(err.contains("validated 2 frame(s)"), "validate: {}{err}", stdout(&o));
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("retarget/retarget.validate.json")).unwrap()).unwrap();
    assert_eq!(report["frames"].as_array().unwrap().len(), 2);
    let warnings = report["warnings"].to_string();
    assert!(warnings.contains("retarget:"), "the USD clip went through retargeting: {warnings}");
}

#[test]
fn bad_usd_files_fail_with_the_file_and_the_reason() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let write = |name: &str, bytes: &[u8]| {
        let p = d.join(name);
        std::fs::write(&p, bytes).unwrap();
        p
    };
    let mut cases: Vec<(PathBuf, &str)> = vec![
        (write("truncated.usdc", b"PXR-USDC\x00\x08\x00\x00\x00\x00\x00\x00"), "truncated usdc"),
        (write("wrong.usda", b"#usdb 1.0\n"), "is not a USD file"),
        (
            write(
                "cycle.usda",
                b"#usda 1.0\n(\n defaultPrim = \"A\"\n)\ndef Xform \"A\" (\n references = @./cycle.usda@</A>\n) {}\n",
            ),
            "cycle",
        ),
        (
            write("outside.usda", b"#usda 1.0\ndef Xform \"A\" (\n references = @../../../../etc/hostname@\n) {}\n"),
            "outside",
        ),
    ];
    // A usdz whose one entry is deflated: 64 MiB of text packed into a few kilobytes.
    let mut w = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
    let options = zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Deflated);
    w.start_file("root.usda", options).unwrap();
    w.write_all(b"#usda 1.0\n").unwrap();
    w.write_all(&vec![b' '; 64 << 20]).unwrap();
    cases.push((write("bomb.usdz", &w.finish().unwrap().into_inner()), "is compressed"));
    for (path, why) in cases {
        let o = run(&["inspect", path.to_str().unwrap()]);
        let err = stderr(&o);
        assert!(!o.status.success(), "{}: accepted", path.display());
        assert!(
            err.contains(path.file_name().unwrap().to_str().unwrap()) && err.contains(why),
            "{}: {err}",
            path.display()
        );
        assert!(!err.contains("panicked"), "{}: {err}", path.display());
    }
}

/// The service takes a composed USD rig in its several files (the root layer, its sublayer
/// and payload, the crate file the payload references, its texture: each allowed because a
/// layer uploaded with it names it) and renders it; a part no layer names is still refused,
/// and a submission without the payload's layer is refused naming the layer.
#[test]
fn the_service_renders_a_composed_usd_rig_uploaded_in_its_files() {
    let Some((_, usd)) = usd_assets() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let server = crate::server_harness::Server::start(&tmp.path().join("data"), &[], None);
    let job = serde_json::json!({
        "version": 1, "name": "fox_usd_upload", "rig": {"path": "Fox_composed.usda"},
        "clip": {"kind": "embedded", "animation": "Walk"}, "frames": "8",
        "render": {"width": 32, "height": 24, "spp": 1},
    });
    let mut parts = vec![("job", serde_json::to_vec(&job).unwrap())];
    for file in ["Fox_composed.usda", "Fox_units.usda", "Fox_asset.usda", "Fox.usdc", "Fox_texture0.png"] {
        parts.push((file, std::fs::read(usd.join(file)).unwrap()));
    }
    let (s, v) = server.submit(&parts, &[]);
    assert_eq!(s, 201, "{v}");
    let id = v["id"].as_str().unwrap().to_string();
    let done = server.wait_state(&id, "completed", std::time::Duration::from_secs(120));
    assert_eq!(done["frames"]["done"], 1, "{done}");

    let mut junk = parts.clone();
    junk.push(("notes.usda", b"#usda 1.0\n".to_vec()));
    let (s, v) = server.submit(&junk, &[]);
    assert_eq!(s, 422, "{v}");
    assert!(v["error"].to_string().contains("form part 'notes.usda' is not a file the job uses"), "{v}");

    // A layer that reaches out of the upload (a sublayer by absolute path, a payload that
    // climbs out of the folder) is refused at submission, naming the layer and the path.
    let mut escaping = parts.clone();
    let root = escaping.iter_mut().find(|(n, _)| *n == "Fox_composed.usda").unwrap();
    let text = String::from_utf8(root.1.clone()).unwrap();
    let text = text
        .replace("@./Fox_units.usda@", "@/etc/passwd.usda@")
        .replace("@./Fox_asset.usda@", "@../../Fox_asset.usda@");
    root.1 = text.into_bytes();
    let (s, v) = server.submit(&escaping, &[]);
    assert_eq!(s, 422, "{v}");
    let e = v["errors"].to_string();
    assert!(e.contains("Fox_composed.usda: asset path: '/etc/passwd.usda' is an absolute path"), "{v}");
    assert!(e.contains("'../../Fox_asset.usda'"), "{v}");

    let without: Vec<(&str, Vec<u8>)> = parts.iter().filter(|(n, _)| *n != "Fox_asset.usda").cloned().collect();
    let (s, v) = server.submit(&without, &[]);
    assert_eq!(s, 422, "{v}");
    let e = v["errors"].to_string();
    assert!(e.contains("Fox_composed.usda: asset path: 'Fox_asset.usda' was not uploaded"), "{v}");
}

/// `kinetrace submit` of a job whose rig is a composed USD stage uploads the layers the stage
/// names (sublayer, payload, the crate file the payload references) and its texture, and the
/// job renders on the server.
#[test]
fn submit_uploads_the_layers_a_usd_rig_names() {
    let Some((_, usd)) = usd_assets() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let folder = tmp.path().join("job");
    std::fs::create_dir_all(&folder).unwrap();
    for file in ["Fox_composed.usda", "Fox_units.usda", "Fox_asset.usda", "Fox.usdc", "Fox_texture0.png"] {
        std::fs::copy(usd.join(file), folder.join(file)).unwrap();
    }
    let job = serde_json::json!({
        "version": 1, "name": "fox_usd_submit", "rig": {"path": "Fox_composed.usda"},
        "clip": {"kind": "embedded", "animation": "Walk"}, "frames": "8",
        "render": {"width": 32, "height": 24, "spp": 1},
    });
    let job_file = folder.join("fox.job.json");
    std::fs::write(&job_file, serde_json::to_vec(&job).unwrap()).unwrap();
    let server = crate::server_harness::Server::start(&tmp.path().join("data"), &[], None);
    let o = run(&["submit", job_file.to_str().unwrap(), "--server", &server.url, "--wait"]);
    assert!(o.status.success(), "submit: {}", stderr(&o));
    // Without the payload's layer on disk, submit names the layer that names it.
    std::fs::remove_file(folder.join("Fox_asset.usda")).unwrap();
    let o = run(&["submit", job_file.to_str().unwrap(), "--server", &server.url]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("Fox_composed.usda") && stderr(&o).contains("Fox_asset.usda"), "{}", stderr(&o));
}
