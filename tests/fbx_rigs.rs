//! End to end: FBX rigs and clips through the real `kinetrace` binary, on the FBX Blender
//! exports from the shared Fox.glb (`test_support::blender_fbx`, made on first use):
//!
//! * `render` of Fox.fbx with its Walk stack gives the frames of Fox.glb with its Walk
//!   animation (same job otherwise), within a tolerance measured on this pair;
//! * the FBX's Walk stack as a `{"kind": "fbx"}` clip on the glTF Fox, retargeted, moves the
//!   legs where the glTF's own Walk does;
//! * `inspect` names the format, the stacks and the unit/axis conversion;
//! * broken FBX files are refused with the file and what is wrong;
//! * the service takes an FBX rig upload (recognised by content) and renders it;
//! * a farm export of an FBX job (golden/fbx_bar, our own rig) renders the local frames.

use crate::common;
use crate::server_harness::Server;

use std::path::{Path, PathBuf};

use common::*;
use serde_json::{Value, json};

/// Blender's stack of the glTF animation `Walk` on the object `root`.
const WALK: &str = "root|Walk_root";

/// A folder with Fox.glb and its Blender FBX, or `None` (see `test_support::blender_fbx`).
fn fox_folder() -> Option<tempfile::TempDir> {
    let fbx = test_support::blender_fbx("Fox.glb")?;
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(&fbx, dir.path().join("Fox.fbx")).unwrap();
    std::fs::copy(test_support::assets_dir().join("gltf/Fox.glb"), dir.path().join("Fox.glb")).unwrap();
    Some(dir)
}

fn write_job(dir: &Path, name: &str, job: &Value) -> PathBuf {
    let path = dir.join(format!("{name}.json"));
    std::fs::write(&path, serde_json::to_vec_pretty(job).unwrap()).unwrap();
    path
}

fn fox_job(name: &str, rig: &str, animation: &str) -> Value {
    json!({
        "version": 1,
        "name": name,
        "rig": {"path": rig},
        "clip": {"kind": "embedded", "animation": animation},
        "frames": "0-16:4",
        "fps": 24,
        "skinning": "lbs",
        "render": {
            "width": 160, "height": 120, "spp": 8, "max_depth": 3, "seed": 5,
            "camera": {"type": "auto", "direction": [0.8, 0.3, 1.0], "fov_y_deg": 35, "margin": 1.1},
            "lights": [{"type": "sun", "direction": [0.4, -1.0, -0.7], "irradiance": [2.4, 2.3, 2.1]}],
            "ground": {"albedo": [0.45, 0.47, 0.5]},
            "environment": [0.28, 0.31, 0.36]
        },
        "output": {"png": false}
    })
}

/// Per frame: the mean absolute difference of R, G, B and the share of pixels whose largest
/// channel difference exceeds 0.1 (linear radiance).
fn frame_differences(a: &Path, b: &Path) -> (f64, f64) {
    let ((wa, ha, ca), (wb, hb, cb)) = (read_exr(a), read_exr(b));
    assert_eq!((wa, ha), (wb, hb), "{} and {} differ in size", a.display(), b.display());
    let n = wa * ha;
    let (mut sum, mut over) = (0.0f64, 0usize);
    for p in 0..n {
        let mut worst = 0.0f32;
        for c in ["R", "G", "B"] {
            let d = (ca[c][p] - cb[c][p]).abs();
            sum += f64::from(d);
            worst = worst.max(d);
        }
        over += usize::from(worst > 0.1);
    }
    (sum / (3 * n) as f64, over as f64 / n as f64)
}

#[test]
fn fox_fbx_walk_renders_the_frames_of_fox_glb_walk() {
    let Some(dir) = fox_folder() else { return };
    let d = dir.path();
    for (name, rig, anim) in [("fox_glb", "Fox.glb", "Walk"), ("fox_fbx", "Fox.fbx", WALK)] {
        let job = write_job(d, name, &fox_job(name, rig, anim));
        let o = run(&["render", job.to_str().unwrap(), "--out", d.join(name).to_str().unwrap()]);
        assert!(o.status.success(), "render {name}: {}", stderr(&o));
    }
    let report: Value = serde_json::from_slice(&std::fs::read(d.join("fox_fbx/fox_fbx.report.json")).unwrap()).unwrap();
    let text = report.to_string();
    assert!(text.contains("converted to Y up, metres"), "the report states the unit conversion: {text}");
    for f in [0, 4, 8, 12, 16] {
        let (a, b) = (d.join(format!("fox_glb/fox_glb.{f:04}.exr")), d.join(format!("fox_fbx/fox_fbx.{f:04}.exr")));
        let (mean, share) = frame_differences(&a, &b);
        eprintln!(
            "frame {f}: mean |RGB difference| {mean:.5}, {:.3} % of pixels differ by more than 0.1",
            share * 100.0
        );
        // Measured (160x120, 8 spp): mean <= 0.00079, share <= 0.12 % (the FBX's triangles
        // and vertices come in another order, so the same samples land differently).
        assert!(mean < 0.002 && share < 0.005, "frame {f}: mean {mean}, share {share}");
    }
    // A wrong pose is told apart: frame 8 of one against frame 0 of the other.
    let (mean, share) = frame_differences(&d.join("fox_glb/fox_glb.0000.exr"), &d.join("fox_fbx/fox_fbx.0008.exr"));
    eprintln!("frame 0 against frame 8: mean {mean:.5}, {:.3} %", share * 100.0);
    assert!(mean > 0.002 && share > 0.005, "frames 0 and 8 should differ: mean {mean}, share {share}");
}

#[test]
fn an_fbx_stack_on_the_gltf_fox_walks_its_legs_like_the_gltf_walk() {
    let Some(dir) = fox_folder() else { return };
    let d = dir.path();
    let clip_job = write_job(
        d,
        "fbx_clip",
        &json!({"version": 1, "name": "fbx_clip", "rig": {"path": "Fox.glb"},
                "clip": {"kind": "fbx", "path": "Fox.fbx", "animation": WALK}, "frames": "0-16", "fps": 24}),
    );
    let times = "0,0.125,0.25,0.375,0.5,0.625";
    let o = run(&["pose", "--job", clip_job.to_str().unwrap(), "--times", times]);
    assert!(o.status.success(), "pose --job: {}", stderr(&o));
    let retargeted: Value = serde_json::from_str(&stdout(&o)).unwrap();
    let o = run(&["pose", "--rig", d.join("Fox.glb").to_str().unwrap(), "--animation", "Walk", "--times", times]);
    assert!(o.status.success(), "pose --rig: {}", stderr(&o));
    let own: Value = serde_json::from_str(&stdout(&o)).unwrap();
    let mut worst: f64 = 0.0;
    for (a, b) in retargeted["samples"].as_array().unwrap().iter().zip(own["samples"].as_array().unwrap()) {
        for (ja, jb) in a["joints"].as_array().unwrap().iter().zip(b["joints"].as_array().unwrap()) {
            assert_eq!(ja["name"], jb["name"]);
            let name = ja["name"].as_str().unwrap();
            if !(name.contains("Leg") || name.contains("Foot") || name.contains("Hip")) {
                continue;
            }
            let d: f64 = (0..3)
                .map(|k| (ja["position"][k].as_f64().unwrap() - jb["position"][k].as_f64().unwrap()).powi(2))
                .sum::<f64>()
                .sqrt();
            worst = worst.max(d);
        }
    }
    // The Fox is 175 units long; measured 0.013. A stack that is not Walk (Run, the first
    // stack) puts the feet 40 units away. (Head and tail differ by up to 6 units: the
    // retargeter keeps the head upright and aligns chains to the source's rest pose.)
    eprintln!("retargeted FBX Walk vs glTF Walk: legs within {worst:.4} units");
    assert!(worst < 0.175, "the legs of the retargeted FBX Walk are {worst} units from the glTF Walk's");
}

#[test]
fn inspect_names_the_fbx_stacks_and_the_unit_conversion() {
    let Some(dir) = fox_folder() else { return };
    let o = run(&["inspect", "--json", dir.path().join("Fox.fbx").to_str().unwrap()]);
    assert!(o.status.success(), "inspect: {}", stderr(&o));
    let v: Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(v["kind"], "fbx");
    let names: Vec<&str> = v["animations"].as_array().unwrap().iter().map(|a| a["name"].as_str().unwrap()).collect();
    assert_eq!(names, ["root|Run_root", "root|Survey_root", "root|Walk_root"]);
    let warnings = v["warnings"].to_string();
    assert!(warnings.contains("1 unit = 1 m; converted to Y up, metres"), "{warnings}");
    assert_eq!(v["rig"]["joints"].as_array().unwrap().len(), 26);
}

#[test]
fn broken_fbx_files_are_refused_naming_the_file_and_the_fault() {
    let Some(dir) = fox_folder() else { return };
    let d = dir.path();
    let whole = std::fs::read(d.join("Fox.fbx")).unwrap();
    let mut wrong_magic = whole.clone();
    wrong_magic[..7].copy_from_slice(b"Kaydarb");
    for (name, bytes, says) in [
        ("truncated.fbx", whole[..whole.len() / 3].to_vec(), "not a readable FBX file"),
        ("magic.fbx", wrong_magic, "not an FBX file"),
        ("empty.fbx", Vec::new(), "not an FBX file"),
    ] {
        std::fs::write(d.join(name), bytes).unwrap();
        let job = write_job(d, name, &fox_job("broken", name, WALK));
        let o = run(&["validate", job.to_str().unwrap()]);
        let err = format!("{}{}", stderr(&o), stdout(&o));
        assert!(!o.status.success(), "{name} was accepted: {err}");
        assert!(err.contains(name) && err.contains(says), "{name}: {err}");
    }
}

#[test]
fn the_service_renders_an_uploaded_fbx_rig() {
    let Some(dir) = fox_folder() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let server = Server::start(&tmp.path().join("data"), &[], None);
    let mut job = fox_job("fox_upload", "Fox.fbx", WALK);
    job["frames"] = json!("8");
    job["render"]["width"] = json!(32);
    job["render"]["height"] = json!(24);
    job["render"]["spp"] = json!(1);
    let fbx = std::fs::read(dir.path().join("Fox.fbx")).unwrap();
    let mut parts = vec![("job", serde_json::to_vec(&job).unwrap()), ("Fox.fbx", fbx)];
    let (s, v) = server.submit(&parts, &[]);
    assert_eq!(s, 201, "{v}");
    let id = v["id"].as_str().unwrap().to_string();
    assert!(v["warnings"].to_string().contains("converted to Y up, metres"), "{v}");
    let done = server.wait_state(&id, "completed", std::time::Duration::from_secs(120));
    assert_eq!(done["frames"]["done"], 1, "{done}");
    // A part the FBX does not name is still refused.
    parts.push(("junk.png", vec![0u8; 64]));
    let (s, v) = server.submit(&parts, &[]);
    assert_eq!(s, 422, "{v}");
    assert!(v["error"].to_string().contains("form part 'junk.png' is not a file the job uses"), "{v}");
}

#[test]
fn a_farm_export_of_an_fbx_job_renders_the_frames_of_a_local_render() {
    // golden/fbx_bar is our own FBX rig (no shared assets needed).
    let dir = tempfile::tempdir().unwrap();
    let case = repo().join("golden/fbx_bar");
    for f in ["job.json", "bar.fbx"] {
        std::fs::copy(case.join(f), dir.path().join(f)).unwrap();
    }
    let job = dir.path().join("job.json");
    let script = dir.path().join("export.slurm");
    let farm_out = dir.path().join("farm");
    let o = run(&[
        "farm",
        "export",
        "--engine",
        "slurm",
        job.to_str().unwrap(),
        "--chunk",
        "3",
        "--out",
        script.to_str().unwrap(),
        "--output-dir",
        farm_out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "export: {}", stderr(&o));
    // frames 0-24:6 are five frames: chunks of three are tasks 0 and 1.
    for task in 0..2 {
        let o = std::process::Command::new("bash")
            .arg(&script)
            .env("SLURM_ARRAY_TASK_ID", task.to_string())
            .env("SLURM_ARRAY_JOB_ID", "7")
            .output()
            .unwrap();
        assert!(o.status.success(), "task {task}: {}", String::from_utf8_lossy(&o.stderr));
    }
    let local = dir.path().join("local");
    let o = run(&["render", job.to_str().unwrap(), "--out", local.to_str().unwrap()]);
    assert!(o.status.success(), "render: {}", stderr(&o));
    for f in [0, 6, 12, 18, 24] {
        let name = format!("fbx_bar.{f:04}.exr");
        let (a, b) = (std::fs::read(farm_out.join(&name)), std::fs::read(local.join(&name)));
        assert!(
            a.is_ok() && a.as_ref().ok() == b.as_ref().ok(),
            "frame {f}: the farm's EXR differs from the local one"
        );
    }
}
