//! USD rigs against the glTF files they were made from, and against usd-core's own UsdSkel
//! skinning of the same USD files.
//!
//! `tests/peers/usd/make_assets.py` converts the shared glTF samples (Fox with Survey, Walk
//! and Run; RiggedFigure; RiggedSimple; CesiumMan) to UsdSkel with usd-core's authoring API,
//! as usda, usdc and usdz, plus a Z-up centimetre CesiumMan and a Fox reached through a
//! payload, a reference, a sublayer and a variant set; the files are made once into
//! `$CARGO_TARGET_TMPDIR/usd-peer-assets`. `tests/peers/usd/skin.py` skins them with usd-core
//! (`UsdSkel.SkinningQuery.ComputeSkinnedPoints`).
//!
//! The converter keeps the glTF's vertices in order, one Mesh per primitive, and every
//! primvar is per vertex, so kinetrace's USD vertex order is the glTF's and usd-core's
//! `points` order (see `anim::import::usd::mesh`): vertices are compared one to one.
//!
//! Needs the shared assets and the peer venv (installed on first use); see `test_support`.

use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::Command;

use glam::{DAffine3, Vec3};
use kinetrace_anim as anim;

use anim::skinning::{SkinnedVertices, Skinning, skin};
use anim::{Pose, Rig};

const MODELS: [(&str, &str); 4] = [
    ("Fox", "Fox.glb"),
    ("RiggedFigure", "RiggedFigure.glb"),
    ("RiggedSimple", "RiggedSimple.glb"),
    ("CesiumMan", "CesiumMan-embedded-pre2020.gltf"),
];

/// The converted files, made on first use; `None` when the assets or peers are missing.
fn usd_assets() -> Option<(PathBuf, PathBuf, PathBuf)> {
    let gltf =
        test_support::require_asset(&["gltf/Fox.glb", "gltf/RiggedFigure.glb", "gltf/RiggedSimple.glb"])?.join("gltf");
    let python = test_support::peer_python("pxr, pygltflib")?;
    let out = Path::new(env!("CARGO_TARGET_TMPDIR")).join("usd-peer-assets");
    let lock_path = Path::new(env!("CARGO_TARGET_TMPDIR")).join("usd-peer-assets.lock");
    let lock = File::create(&lock_path).unwrap();
    lock.lock().unwrap();
    if !out.join(".done").exists() {
        let script = test_support::repo_root().join("tests/peers/usd/make_assets.py");
        let o = Command::new(&python).arg(&script).arg(&gltf).arg(&out).output().unwrap();
        assert!(o.status.success(), "make_assets.py failed: {}", String::from_utf8_lossy(&o.stderr));
    }
    drop(lock);
    Some((gltf, out, python))
}

fn load(path: &Path) -> Rig {
    anim::load_rig(path).unwrap_or_else(|e| panic!("{e}"))
}

/// World-space skinned positions of every mesh at `t` of the clip `clip` (rest when `None`).
fn skinned(rig: &Rig, clip: Option<&str>, t: f64) -> Vec<Vec<Vec3>> {
    let mut pose = Pose::rest(&rig.skeleton);
    if let Some(name) = clip {
        rig.animation(name).unwrap_or_else(|e| panic!("{e}")).clip.sample(&rig.skeleton, t, &mut pose);
    }
    let mut world = Vec::new();
    anim::forward_kinematics(&rig.skeleton, &pose.local, DAffine3::IDENTITY, &mut world);
    rig.meshes
        .iter()
        .enumerate()
        .map(|(m, mesh)| {
            let mut out = SkinnedVertices::default();
            let weights = pose.morph_weights.get(m).map_or(&[][..], Vec::as_slice);
            skin(mesh, &world, Skinning::Lbs, weights, &mut out);
            out.positions
        })
        .collect()
}

/// The bounding-box diagonal of the rig's rest-pose meshes.
fn size(rig: &Rig) -> f32 {
    let all: Vec<Vec3> = skinned(rig, None, 0.0).concat();
    let (lo, hi) = all.iter().fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(l, h), p| (l.min(*p), h.max(*p)));
    (hi - lo).length()
}

fn max_error(a: &[Vec<Vec3>], b: &[Vec<Vec3>], what: &str) -> f32 {
    assert_eq!(a.len(), b.len(), "{what}: mesh count");
    let mut worst = 0.0f32;
    for (m, (pa, pb)) in a.iter().zip(b).enumerate() {
        assert_eq!(pa.len(), pb.len(), "{what}: mesh {m} vertex count");
        for (x, y) in pa.iter().zip(pb) {
            worst = worst.max((*x - *y).length());
        }
    }
    worst
}

/// Eleven times over the clip, ends included.
fn times(rig: &Rig, clip: &str) -> Vec<f64> {
    let (s, e) = rig.animation(clip).unwrap().clip.time_range();
    (0..=10).map(|i| s + (e - s) * f64::from(i) / 10.0).collect()
}

#[test]
fn usd_rigs_skin_like_the_gltf_they_were_made_from() {
    let Some((gltf, usd, _)) = usd_assets() else { return };
    for (model, file) in MODELS {
        let reference = load(&gltf.join(file));
        let scale = size(&reference);
        for ext in ["usda", "usdc", "usdz"] {
            let rig = load(&usd.join(format!("{model}.{ext}")));
            assert_eq!(rig.animations.len(), reference.animations.len(), "{model}.{ext}: animations");
            let mut worst = max_error(&skinned(&rig, None, 0.0), &skinned(&reference, None, 0.0), "rest");
            for a in &reference.animations {
                for t in times(&reference, &a.name) {
                    let what = format!("{model}.{ext} '{}' t={t}", a.name);
                    let e = max_error(&skinned(&rig, Some(&a.name), t), &skinned(&reference, Some(&a.name), t), &what);
                    worst = worst.max(e);
                }
            }
            eprintln!("{model}.{ext}: max vertex error vs glTF {worst:.3e} (model size {scale:.3})");
            assert!(
                worst <= 1e-4 * scale,
                "{model}.{ext}: max vertex error {worst} > 1e-4 of the model's size {scale}"
            );
        }
    }
}

#[test]
fn a_z_up_centimetre_stage_becomes_y_up_metres() {
    let Some((gltf, usd, _)) = usd_assets() else { return };
    let reference = load(&gltf.join("CesiumMan-embedded-pre2020.gltf"));
    let rig = load(&usd.join("CesiumMan_zup_cm.usda"));
    let info = anim::import::usd::stage_info(&usd.join("CesiumMan_zup_cm.usda")).unwrap();
    assert_eq!((info.up_axis, info.meters_per_unit, info.encoding), ("Z", 0.01, "usda"));
    assert!(info.conversion.contains("-90 degrees about X"), "{}", info.conversion);
    let scale = size(&reference);
    let clip = &reference.animations[0].name;
    let mut worst = 0.0f32;
    for t in times(&reference, clip) {
        worst = worst.max(max_error(&skinned(&rig, Some(clip), t), &skinned(&reference, Some(clip), t), "zup"));
    }
    eprintln!("CesiumMan_zup_cm.usda: max vertex error vs glTF {worst:.3e}");
    assert!(worst <= 1e-4 * scale, "{worst}");
}

#[test]
fn composition_arcs_give_the_same_fox_with_the_variants_animation_first() {
    let Some((_, usd, _)) = usd_assets() else { return };
    let direct = load(&usd.join("Fox.usdc"));
    let composed = load(&usd.join("Fox_composed.usda"));
    // The variant selection binds Walk: it is the rig's default clip.
    assert_eq!(composed.animations[0].name, "Walk");
    assert_eq!(direct.animations[0].name, "Survey");
    for t in times(&direct, "Walk") {
        let e = max_error(&skinned(&composed, Some("Walk"), t), &skinned(&direct, Some("Walk"), t), "composed");
        assert!(e == 0.0, "t={t}: {e}");
    }
}

#[test]
fn usd_skinning_equals_usd_cores() {
    let Some((gltf, usd, python)) = usd_assets() else { return };
    let mut files: Vec<(String, &str)> = Vec::new();
    for (model, file) in MODELS {
        for ext in ["usda", "usdc", "usdz"] {
            files.push((format!("{model}.{ext}"), file));
        }
    }
    files.push(("CesiumMan_zup_cm.usda".into(), "CesiumMan-embedded-pre2020.gltf"));
    for (name, gltf_file) in files {
        let rig = load(&usd.join(&name));
        let scale = size(&load(&gltf.join(gltf_file)));
        let clip = rig.animations[0].name.clone();
        let ts = times(&rig, &clip);
        let frames = usd_core_skinned(&python, &usd.join(&name), &ts);
        let mut worst = 0.0f32;
        for (t, frame) in ts.iter().zip(&frames) {
            worst = worst.max(max_error(&skinned(&rig, Some(&clip), *t), frame, &format!("{name} t={t}")));
        }
        eprintln!("{name}: max vertex error vs usd-core {worst:.3e} (model size {scale:.3})");
        assert!(worst <= 1e-4 * scale, "{name}: {worst} vs usd-core");
    }
}

/// usd-core's blend-shaped and skinned points of every skinned mesh of `file` at each time
/// (`tests/peers/usd/skin.py`), frame by frame.
fn usd_core_skinned(python: &Path, file: &Path, ts: &[f64]) -> Vec<Vec<Vec<Vec3>>> {
    let script = test_support::repo_root().join("tests/peers/usd/skin.py");
    let name = file.file_name().unwrap().to_string_lossy();
    let out = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("usd-core-{name}.json"));
    let o =
        Command::new(python).arg(&script).arg(file).arg(&out).args(ts.iter().map(|t| t.to_string())).output().unwrap();
    assert!(o.status.success(), "skin.py {name}: {}", String::from_utf8_lossy(&o.stderr));
    let json: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    let point = |p: &serde_json::Value| {
        Vec3::new(p[0].as_f64().unwrap() as f32, p[1].as_f64().unwrap() as f32, p[2].as_f64().unwrap() as f32)
    };
    json["frames"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f.as_array().unwrap().iter().map(|m| m.as_array().unwrap().iter().map(point).collect()).collect())
        .collect()
}

/// Blend shapes with in-between shapes (one below and one past full weight), driven below 0,
/// between every pair and past the last, with a second shape listed in another order by the
/// mesh than by the animation: every point where usd-core's UsdSkel puts it.
#[test]
fn blend_shape_inbetweens_equal_usd_cores() {
    let Some(python) = test_support::peer_python("pxr") else { return };
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/inbetweens.usda");
    let rig = load(&file);
    assert!(rig.warnings.iter().all(|w| !w.contains("inbetween")), "{:?}", rig.warnings);
    assert_eq!(rig.meshes[0].morph_targets[1].inbetweens.len(), 2);
    let ts: Vec<f64> = (0..=20).map(|k| f64::from(k) * 0.05).collect();
    let frames = usd_core_skinned(&python, &file, &ts);
    let clip = rig.animations[0].name.clone();
    for (t, frame) in ts.iter().zip(&frames) {
        let worst = max_error(&skinned(&rig, Some(&clip), *t), frame, &format!("t={t}"));
        assert!(worst < 1e-5, "t={t}: {worst} from usd-core");
    }
}

/// Truncations and byte corruptions of real usda, usdc and usdz files: every one loads or
/// fails with an error naming the file, and none panics through, aborts or hangs (a cheap
/// stand-in for `fuzz/fuzz_targets/usd.rs` that runs in `cargo test`).
///
/// Crate files get most of the cases: 1000 corruptions of `RiggedSimple.usdc` and 400 of
/// the usdc inside `RiggedSimple.usdz` (repackaged, so the zip's checksums hold and the
/// corrupt layer reaches openusd), 1 to 8 random bytes each. openusd 0.6.0 allocates the
/// counts a crate file declares before it reads what they count, and trusts its path names:
/// before `crate_values` and `crate_paths` (see `anim::import::usd::crate_check`), 77 of these
/// cases aborted the process (the first, usdc case 55: an int array's compressed block
/// declaring 1970324836975018 bytes), and the same loop run to usdc case 17607 made a token
/// `RiggedSi}ple`, a prim that is its own parent to openusd, a stack overflow in composition.
/// Now every case loads, is refused by those checks, or fails in openusd with an error.
#[test]
fn mutated_usd_files_load_or_fail_cleanly() {
    let Some((_, usd, _)) = usd_assets() else { return };
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("usd-mutations");
    std::fs::create_dir_all(&dir).unwrap();
    let mut rng = test_support::Rng(0x5eed);
    let (mut ok, mut failed) = (0, 0);
    for (ext, cases) in [("usda", 120), ("usdc", 1040), ("usdz", 440)] {
        let original = std::fs::read(usd.join(format!("RiggedSimple.{ext}"))).unwrap();
        // A usdz's layer (its first entry) is corrupted, then packaged again.
        let entries = (ext == "usdz").then(|| usdz_entries(&original));
        for case in 0..cases {
            let bytes = if case < 40 {
                original[..(original.len() as f64 * rng.uniform()) as usize].to_vec()
            } else {
                let mut bytes = entries.as_ref().map_or(&original, |e| &e[0].1).clone();
                for _ in 0..1 + case % 8 {
                    let i = (bytes.len() as f64 * rng.uniform()) as usize;
                    bytes[i] = (256.0 * rng.uniform()) as u8;
                }
                match &entries {
                    Some(e) => usdz_of(&e[0].0, &bytes, &e[1..]),
                    None => bytes,
                }
            };
            let path = dir.join(format!("m{case}.{ext}"));
            std::fs::write(&path, &bytes).unwrap();
            match anim::load_rig(&path) {
                Ok(_) => ok += 1,
                Err(e) => {
                    failed += 1;
                    assert!(e.to_string().contains(&format!("m{case}.{ext}")), "{e}");
                }
            }
        }
    }
    eprintln!("mutated USD files: {ok} loaded, {failed} failed with an error");
    assert!(failed > 0);
}

/// The entries of a usdz package, in order: name and bytes.
fn usdz_entries(package: &[u8]) -> Vec<(String, Vec<u8>)> {
    let mut archive = zip::ZipArchive::new(std::io::Cursor::new(package)).unwrap();
    (0..archive.len())
        .map(|i| {
            let mut entry = archive.by_index(i).unwrap();
            let mut data = Vec::new();
            std::io::Read::read_to_end(&mut entry, &mut data).unwrap();
            (entry.name().to_string(), data)
        })
        .collect()
}

/// A usdz package (stored entries) of `layer` named `name`, then `rest`.
fn usdz_of(name: &str, layer: &[u8], rest: &[(String, Vec<u8>)]) -> Vec<u8> {
    let mut w = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
    let stored = zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Stored);
    for (n, data) in std::iter::once((name, layer)).chain(rest.iter().map(|(n, d)| (n.as_str(), d.as_slice()))) {
        w.start_file(n, stored).unwrap();
        std::io::Write::write_all(&mut w, data).unwrap();
    }
    w.finish().unwrap().into_inner()
}
