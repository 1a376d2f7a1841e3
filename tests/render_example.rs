//! End to end: the real `kinetrace` binary renders the bundled leg-walk example, and the
//! EXRs it writes are read back (by the `exr` crate and by the official OpenEXR bindings).

use crate::common;

use std::path::Path;
use std::sync::OnceLock;

use common::*;

/// The full example, rendered once into a temporary folder and shared by the tests.
fn full_run() -> &'static Path {
    static DIR: OnceLock<tempfile::TempDir> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let o = run(&["render", example_job().to_str().unwrap(), "--out", dir.path().to_str().unwrap()]);
        assert!(o.status.success(), "render failed: {}", stderr(&o));
        dir
    })
    .path()
}

fn render_subset(frames: &str, threads: &str) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let o = run(&[
        "render",
        example_job().to_str().unwrap(),
        "--frames",
        frames,
        "--threads",
        threads,
        "--out",
        dir.path().to_str().unwrap(),
    ]);
    assert!(o.status.success(), "render failed: {}", stderr(&o));
    dir
}

#[test]
fn every_frame_is_written_with_the_right_name_and_reported() {
    let dir = full_run();
    for f in 1..=24 {
        for ext in ["exr", "png"] {
            let p = dir.join(format!("leg_walk.{f:04}.{ext}"));
            assert!(p.is_file(), "missing {}", p.display());
        }
    }
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("leg_walk.report.json")).unwrap()).unwrap();
    let frames = report["frames"].as_array().unwrap();
    assert_eq!(frames.len(), 24);
    for (i, f) in frames.iter().enumerate() {
        assert_eq!(f["frame"], i as i64 + 1);
        assert_eq!(f["exr"], format!("leg_walk.{:04}.exr", i + 1));
        // The stages are parts of the frame: each one finite and inside the frame's total,
        // and together no more than it (they do not overlap).
        let t = &f["timings_ms"];
        let total = t["total"].as_f64().unwrap();
        let stages = ["sample", "fk", "skin", "bvh", "render", "checks", "write"].map(|s| t[s].as_f64().unwrap());
        assert!(total > 0.0 && stages.iter().all(|&v| (0.0..=total).contains(&v)), "{t}");
        assert!(stages.iter().sum::<f64>() <= total * 1.001 + 0.01, "stages add up to more than the frame: {t}");
        assert!(t["render"].as_f64().unwrap() > 0.0, "the frame was path-traced: {t}");
        assert!(f["triangles"].as_u64().unwrap() > 1000);
        // The leg deforms, so its BVH is never the static layer: built on the first frame,
        // then refitted or rebuilt, always over the leg's triangles.
        let bvh = &f["bvh"];
        let expected: &[&str] = if i == 0 { &["rebuild"] } else { &["refit", "rebuild"] };
        assert!(expected.contains(&bvh["update"].as_str().unwrap()), "frame {}: {bvh}", i + 1);
        assert!(bvh["dynamic_triangles"].as_u64().unwrap() > 1000, "{bvh}");
        let ms = bvh["ms"].as_f64().unwrap();
        assert!(ms > 0.0 && ms <= total, "{bvh}");
        let checks: Vec<&str> = f["checks"].as_array().unwrap().iter().map(|c| c["check"].as_str().unwrap()).collect();
        assert!(checks.contains(&"joint_limits") && checks.contains(&"volume"), "{checks:?}");
    }
    assert_eq!(report["summary"]["passed"], true);
    assert_eq!(report["summary"]["frames_rendered"], 24);
}

#[test]
fn images_have_content_and_the_silhouette_moves() {
    let dir = full_run();
    let (w, h, a) = read_exr(&dir.join("leg_walk.0001.exr"));
    assert_eq!((w, h), (192, 144));
    for name in ["R", "G", "B", "A", "Z", "N.X", "N.Y", "N.Z", "albedo.R", "id.mesh", "id.joint"] {
        assert!(a.contains_key(name), "channel {name} missing; have {:?}", a.keys().collect::<Vec<_>>());
    }
    let r = &a["R"];
    let mean = r.iter().sum::<f32>() / r.len() as f32;
    let var = r.iter().map(|x| (x - mean).powi(2)).sum::<f32>() / r.len() as f32;
    assert!(var > 1e-3, "the image is (nearly) constant: variance {var}");
    assert!(r.iter().all(|x| x.is_finite() && *x >= 0.0));

    // The leg's pixels (mesh id 0) differ between frames of the cycle.
    let (_, _, b) = read_exr(&dir.join("leg_walk.0013.exr"));
    let leg = |m: &Vec<f32>| m.iter().map(|&id| id == 0.0).collect::<Vec<bool>>();
    let (la, lb) = (leg(&a["id.mesh"]), leg(&b["id.mesh"]));
    let on_a = la.iter().filter(|x| **x).count();
    let changed = la.iter().zip(&lb).filter(|(x, y)| x != y).count();
    assert!(on_a > 200, "the leg covers only {on_a} pixels");
    assert!(changed > on_a / 10, "only {changed} silhouette pixels changed between frames 1 and 13");

    // Joint ids: joints of the leg rig (pelvis, hip, knee, ankle) on the leg, none elsewhere,
    // and the thigh, shin and foot show different joints.
    let joints = &a["id.joint"];
    let mut seen = std::collections::BTreeSet::new();
    for (&m, &j) in a["id.mesh"].iter().zip(joints) {
        if m == 0.0 {
            assert!(j < 4.0 && j.fract() == 0.0, "joint id {j} on the leg is not one of its 4 joints");
            seen.insert(j as u32);
        } else {
            assert_eq!(j, u32::MAX as f32, "a pixel off the leg has joint id {j}");
        }
    }
    assert!(seen.len() >= 2, "the leg shows only joints {seen:?}");
}

#[test]
fn a_second_run_is_bit_identical_and_threads_do_not_matter() {
    let full = full_run();
    let one = render_subset("3-5", "1");
    let two = render_subset("3-5", "2");
    for f in 3..=5 {
        let name = format!("leg_walk.{f:04}.exr");
        let a = std::fs::read(full.join(&name)).unwrap();
        let b = std::fs::read(one.path().join(&name)).unwrap();
        let c = std::fs::read(two.path().join(&name)).unwrap();
        assert!(a == b, "{name}: a run of frames 3-5 on 1 thread differs from the full run");
        assert!(b == c, "{name}: --threads 1 and --threads 2 differ");
    }
}

/// The official OpenEXR bindings read back every pixel of every channel as the `exr` crate
/// does. Both decode the same stored bits (half, float, uint), so the tolerance is zero: a
/// value differs or it does not (a uint such as the empty id `u32::MAX` is compared after the
/// same rounding to f32 that `values_as_f32` applies); non-finite values must be the same
/// non-finite value. A channel or pixel one reader lacks fails the test.
#[test]
fn an_independent_reader_agrees() {
    let Some(python) = python_with_openexr() else { return };
    let dir = full_run();
    let path = dir.join("leg_walk.0007.exr");
    let out = std::process::Command::new(python)
        .arg(repo().join("tests/peers/exr_dump.py"))
        .arg("--pixels")
        .arg(&path)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    let dump: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(dump["width"], 192);
    assert_eq!(dump["height"], 144);
    assert_eq!(dump["attributes"]["kinetrace/job"], "leg_walk");
    assert_eq!(dump["attributes"]["kinetrace/frame"], "7");
    assert_eq!(dump["attributes"]["kinetrace/spp"], "8");
    let (w, h, ours) = read_exr(&path);
    assert_eq!((w, h), (192, 144));
    let their_names: Vec<&String> = dump["channels"].as_object().unwrap().keys().collect();
    let our_names: Vec<&String> = ours.keys().collect();
    assert_eq!(their_names, our_names, "the two readers see different channels");
    for (name, values) in &ours {
        let theirs = dump["channels"][name.as_str()]["pixels"]
            .as_array()
            .unwrap_or_else(|| panic!("OpenEXR gave no pixels for {name}"));
        assert_eq!(theirs.len(), w * h, "{name}: OpenEXR read {} values", theirs.len());
        assert_eq!(values.len(), w * h, "{name}: exr read {} values", values.len());
        let mut differ = Vec::new();
        for (i, (ours, theirs)) in values.iter().zip(theirs).enumerate() {
            let same = match theirs {
                serde_json::Value::Number(n) => {
                    let t = n.as_f64().unwrap_or_else(|| panic!("{name} pixel {i}: {n} is not a number")) as f32;
                    ours.is_finite() && t == *ours
                }
                serde_json::Value::String(s) => match s.as_str() {
                    "inf" => *ours == f32::INFINITY,
                    "-inf" => *ours == f32::NEG_INFINITY,
                    "nan" => ours.is_nan(),
                    other => panic!("{name} pixel {i}: OpenEXR gave {other:?}"),
                },
                other => panic!("{name} pixel {i}: OpenEXR gave {other}"),
            };
            if !same {
                differ.push((i % w, i / w, *ours, theirs.clone()));
            }
        }
        assert!(
            differ.is_empty(),
            "{name}: {} pixels differ, first (x, y, exr, OpenEXR): {:?}",
            differ.len(),
            &differ[..differ.len().min(5)]
        );
    }
    // A test that compared nothing would pass: the frame has the leg on it and the sky.
    let mesh = &ours["id.mesh"];
    assert!(mesh.contains(&0.0) && mesh.contains(&(u32::MAX as f32)), "frame 7 should show the leg and the background");
    assert_eq!(dump["channels"]["R"]["dtype"], "float16");
    assert_eq!(dump["channels"]["Z"]["dtype"], "float32");
}

#[test]
fn a_frame_rendered_alone_matches_the_full_run() {
    // Farm chunks render subsets: framing and ground must come from the job, not the chunk.
    let full = full_run();
    let alone = render_subset("17", "2");
    let name = "leg_walk.0017.exr";
    assert!(std::fs::read(full.join(name)).unwrap() == std::fs::read(alone.path().join(name)).unwrap());
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(alone.path().join("leg_walk.report.17-17.json")).unwrap()).unwrap();
    assert_eq!(report["frames"].as_array().unwrap().len(), 1);
}

#[test]
fn a_rig_that_never_moves_renders_from_a_static_bvh_built_once() {
    // The leg in its rest pose on every frame: every mesh is static, so the first frame
    // builds the static BVH and the others reuse it, and the frames are the same image.
    let dir = tempfile::tempdir().unwrap();
    let mut job: serde_json::Value = serde_json::from_slice(&std::fs::read(example_job()).unwrap()).unwrap();
    let examples = repo().join("examples/leg_walk");
    job["rig"]["path"] = examples.join("leg.rig.json").to_str().unwrap().into();
    job["clip"] = serde_json::json!({ "kind": "rest" });
    job["frames"] = "1-3".into();
    job["render"]["width"] = 48.into();
    job["render"]["height"] = 36.into();
    job["render"]["spp"] = 2.into();
    job["output"]["png"] = false.into();
    let path = dir.path().join("still.job.json");
    std::fs::write(&path, serde_json::to_vec(&job).unwrap()).unwrap();
    let out = dir.path().join("out");
    let o = run(&["render", path.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(o.status.code().is_some_and(|c| c == 0 || c == 3), "render failed: {}", stderr(&o));
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("leg_walk.report.json")).unwrap()).unwrap();
    let frames = report["frames"].as_array().unwrap();
    assert_eq!(frames.len(), 3);
    for (i, f) in frames.iter().enumerate() {
        assert_eq!(f["bvh"]["update"], "static", "frame {}", i + 1);
        assert_eq!(f["bvh"]["static_layer"], if i == 0 { "built" } else { "reused" }, "frame {}", i + 1);
        assert_eq!(f["bvh"]["dynamic_triangles"], 0);
    }
    let (_, _, a) = read_exr(&out.join("leg_walk.0001.exr"));
    let (_, _, b) = read_exr(&out.join("leg_walk.0003.exr"));
    assert_eq!(a["id.mesh"], b["id.mesh"]);
    assert_eq!(a["Z"], b["Z"]);
}
