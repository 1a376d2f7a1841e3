//! Bad input never panics or hangs: every file in `gltf/invalid/` and `bvh/edge/` is loaded
//! or refused with a clear error, and so are corruptions generated here from the good assets
//! (truncated GLBs, bad accessor offsets and counts, wrong component types, out-of-range
//! joints, NaN in inverse bind matrices, keys and positions, broken BVH text, ...).
//!
//! Each case runs under `catch_unwind`, so a panic is reported as a failure naming the case.
//! A refusal must name what was wrong: each case lists words its message must contain.
//!
//! Assets: `$KINETRACE_ASSETS`, else `<CARGO_MANIFEST_DIR>/../../shared/assets`. Without them
//! the tests print where they looked and pass, unless `$CI` is set, where they fail.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};

use kinetrace_anim as anim;

use anim::mocap::{BvhOptions, RootPosition, load_bvh, parse_bvh};
use anim::{Error, Rig};
use serde_json::{Value, json};

fn assets() -> Option<PathBuf> {
    test_support::require_asset(&["gltf", "bvh"])
}

/// Runs `f`, turning a panic into a test failure that names `case`.
fn no_panic<T>(case: &str, f: impl FnOnce() -> T) -> T {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(v) => v,
        Err(p) => {
            let msg = p.downcast_ref::<String>().cloned().or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()));
            panic!("{case}: panicked: {}", msg.unwrap_or_default())
        }
    }
}

fn load_glb(case: &str, bytes: &[u8]) -> Result<Rig, Error> {
    no_panic(case, || anim::import::gltf::load_gltf_bytes(bytes, None, Path::new("case.glb")))
}

/// The load must fail, and the message must contain every one of `needles` (any case).
fn refused(case: &str, result: Result<Rig, Error>, needles: &[&str]) {
    match result {
        Ok(_) => panic!("{case}: loaded, but should have been refused"),
        Err(e) => {
            let msg = e.to_string();
            let lower = msg.to_lowercase();
            for n in needles {
                assert!(lower.contains(&n.to_lowercase()), "{case}: the error should mention '{n}': {msg}");
            }
        }
    }
}

/// A binary glTF split into its JSON and BIN chunks (glTF 2.0 §4.4 "Binary glTF Layout").
#[derive(Clone)]
struct Glb {
    json: Value,
    bin: Vec<u8>,
}

impl Glb {
    fn parse(bytes: &[u8]) -> Glb {
        let u32_at = |i: usize| u32::from_le_bytes(bytes[i..i + 4].try_into().unwrap()) as usize;
        assert_eq!(&bytes[0..4], b"glTF");
        let json_len = u32_at(12);
        let json = serde_json::from_slice(&bytes[20..20 + json_len]).unwrap();
        let bin_at = 20 + json_len;
        let bin_len = u32_at(bin_at);
        Glb { json, bin: bytes[bin_at + 8..bin_at + 8 + bin_len].to_vec() }
    }

    fn to_bytes(&self) -> Vec<u8> {
        let mut json = serde_json::to_vec(&self.json).unwrap();
        while !json.len().is_multiple_of(4) {
            json.push(b' ');
        }
        let mut bin = self.bin.clone();
        while !bin.len().is_multiple_of(4) {
            bin.push(0);
        }
        let total = 12 + 8 + json.len() + 8 + bin.len();
        let mut out = Vec::with_capacity(total);
        out.extend_from_slice(b"glTF");
        out.extend_from_slice(&2u32.to_le_bytes());
        out.extend_from_slice(&(total as u32).to_le_bytes());
        out.extend_from_slice(&(json.len() as u32).to_le_bytes());
        out.extend_from_slice(b"JSON");
        out.extend_from_slice(&json);
        out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
        out.extend_from_slice(b"BIN\0");
        out.extend_from_slice(&bin);
        out
    }

    /// Byte offset in BIN of component `comp` (of `comp_size` bytes) of element `elem` of
    /// accessor `acc`.
    fn at(&self, acc: usize, elem: usize, comp: usize, comp_size: usize) -> usize {
        let a = &self.json["accessors"][acc];
        let view = &self.json["bufferViews"][a["bufferView"].as_u64().unwrap() as usize];
        let n = match a["type"].as_str().unwrap() {
            "SCALAR" => 1,
            "VEC2" => 2,
            "VEC3" => 3,
            "VEC4" => 4,
            "MAT4" => 16,
            t => panic!("type {t}"),
        };
        let stride = view.get("byteStride").and_then(Value::as_u64).unwrap_or((n * comp_size) as u64) as usize;
        view["byteOffset"].as_u64().unwrap_or(0) as usize
            + a["byteOffset"].as_u64().unwrap_or(0) as usize
            + elem * stride
            + comp * comp_size
    }

    fn set_f32(&mut self, acc: usize, elem: usize, comp: usize, v: f32) {
        let i = self.at(acc, elem, comp, 4);
        self.bin[i..i + 4].copy_from_slice(&v.to_le_bytes());
    }

    fn set_u16(&mut self, acc: usize, elem: usize, comp: usize, v: u16) {
        let i = self.at(acc, elem, comp, 2);
        self.bin[i..i + 2].copy_from_slice(&v.to_le_bytes());
    }

    fn with(&self, edit: impl FnOnce(&mut Glb)) -> Vec<u8> {
        let mut g = self.clone();
        edit(&mut g);
        g.to_bytes()
    }
}

// RiggedSimple.glb's layout (checked in `rigged_simple_layout_is_as_expected`).
const R_INDICES: usize = 0;
const R_JOINTS: usize = 1;
const R_POSITION: usize = 3;
const R_WEIGHTS: usize = 4;
const R_TIMES: usize = 5;
const R_ROTATIONS: usize = 7;
const R_IBM: usize = 9;

fn rigged_simple(assets: &Path) -> (Vec<u8>, Glb) {
    let bytes = std::fs::read(assets.join("gltf/RiggedSimple.glb")).unwrap();
    let glb = Glb::parse(&bytes);
    (bytes, glb)
}

#[test]
fn rigged_simple_layout_is_as_expected() {
    let Some(assets) = assets() else { return };
    let (bytes, glb) = rigged_simple(&assets);
    assert_eq!(Glb::parse(&glb.to_bytes()).json, glb.json, "GLB round trip");
    load_glb("round trip", &glb.to_bytes()).unwrap();
    load_glb("original", &bytes).unwrap();
    let attrs = &glb.json["meshes"][0]["primitives"][0]["attributes"];
    assert_eq!(attrs["JOINTS_0"], R_JOINTS);
    assert_eq!(attrs["POSITION"], R_POSITION);
    assert_eq!(attrs["WEIGHTS_0"], R_WEIGHTS);
    assert_eq!(glb.json["meshes"][0]["primitives"][0]["indices"], R_INDICES);
    assert_eq!(glb.json["skins"][0]["inverseBindMatrices"], R_IBM);
    let samplers = &glb.json["animations"][0]["samplers"];
    let channels = glb.json["animations"][0]["channels"].as_array().unwrap();
    let rot = channels.iter().find(|c| c["target"]["path"] == "rotation").unwrap();
    let s = &samplers[rot["sampler"].as_u64().unwrap() as usize];
    assert_eq!((s["input"].clone(), s["output"].clone()), (json!(R_TIMES), json!(R_ROTATIONS)));
}

#[test]
fn every_file_in_gltf_invalid_is_refused_clearly() {
    let Some(assets) = assets() else { return };
    // What each known file's error must say; a file added later must at least not panic and,
    // if refused, name the file.
    let expected: &[(&str, &[&str])] = &[("SimpleSkin_joints_u32.gltf", &["accessor 2", "JOINTS_n", "U32"])];
    let mut files: Vec<PathBuf> =
        std::fs::read_dir(assets.join("gltf/invalid")).unwrap().map(|e| e.unwrap().path()).collect();
    files.sort();
    assert!(!files.is_empty());
    for path in files {
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        let result = no_panic(&name, || kinetrace_anim::load_rig(&path));
        match expected.iter().find(|(f, _)| *f == name) {
            Some((_, needles)) => {
                let mut needles = needles.to_vec();
                needles.push(&name);
                refused(&name, result, &needles);
            }
            None => match result {
                Ok(rig) => eprintln!("{name}: loads ({} joints, {} meshes)", rig.skeleton.len(), rig.meshes.len()),
                Err(e) => assert!(e.to_string().contains(&name), "{name}: the error should name the file: {e}"),
            },
        }
    }
}

#[test]
fn every_file_in_bvh_edge_loads_or_is_refused_with_a_line() {
    let Some(assets) = assets() else { return };
    // frames_mismatch.bvh is the one invalid edge file; the others load (their semantics are
    // checked in tests/bvh_reference.rs).
    let mut files: Vec<PathBuf> =
        std::fs::read_dir(assets.join("bvh/edge")).unwrap().map(|e| e.unwrap().path()).collect();
    files.sort();
    assert!(files.len() >= 5);
    for path in files {
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        for mode in [RootPosition::Replace, RootPosition::AddToOffset] {
            let options = BvhOptions { root_position: mode, ..Default::default() };
            let result = no_panic(&name, || load_bvh(&path, &options));
            match (name.as_str(), result) {
                ("frames_mismatch.bvh", Ok(_)) => panic!("{name}: should be refused"),
                (_, Err(e)) => {
                    let msg = e.to_string();
                    assert_eq!(name, "frames_mismatch.bvh", "{name} should load: {msg}");
                    assert!(e.line.is_some() && msg.contains(&name), "{name}: {msg}");
                }
                (_, Ok(bvh)) => assert!(bvh.clip.frame_count() >= 1 && !bvh.skeleton.is_empty()),
            }
        }
    }
}

#[test]
fn truncated_glb_is_refused_at_every_length() {
    let Some(assets) = assets() else { return };
    let (bytes, _) = rigged_simple(&assets);
    // Every length through the header and JSON chunk, then every 7th byte of the BIN chunk.
    let json_end = 20 + u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
    let lengths = (0..json_end + 16).chain((json_end + 16..bytes.len()).step_by(7));
    for len in lengths {
        let case = format!("RiggedSimple.glb truncated to {len} of {} bytes", bytes.len());
        let result = load_glb(&case, &bytes[..len]);
        assert!(result.is_err(), "{case}: loaded");
    }
}

#[test]
fn corrupted_accessors_are_refused_naming_the_accessor() {
    let Some(assets) = assets() else { return };
    let (_, glb) = rigged_simple(&assets);
    let acc = |g: &mut Glb, i: usize, key: &str, v: Value| g.json["accessors"][i][key] = v;
    let cases: Vec<(&str, Vec<u8>, &[&str])> = vec![
        (
            "POSITION byteOffset past the buffer view",
            glb.with(|g| acc(g, R_POSITION, "byteOffset", json!(1u64 << 40))),
            &["accessor"],
        ),
        ("POSITION count 0", glb.with(|g| acc(g, R_POSITION, "count", json!(0))), &["accessor"]),
        ("POSITION count huge", glb.with(|g| acc(g, R_POSITION, "count", json!(u32::MAX))), &["accessor 3"]),
        ("JOINTS_0 count too small", glb.with(|g| acc(g, R_JOINTS, "count", json!(10))), &["JOINTS_0", "10"]),
        (
            "POSITION as UNSIGNED_SHORT",
            glb.with(|g| acc(g, R_POSITION, "componentType", json!(5123))),
            &["accessor 3", "POSITION"],
        ),
        ("JOINTS_0 as FLOAT", glb.with(|g| acc(g, R_JOINTS, "componentType", json!(5126))), &["accessor 1", "JOINTS"]),
        (
            "JOINTS_0 as UNSIGNED_INT",
            glb.with(|g| acc(g, R_JOINTS, "componentType", json!(5125))),
            &["accessor 1", "JOINTS"],
        ),
        (
            "WEIGHTS_0 as UNSIGNED_INT",
            glb.with(|g| acc(g, R_WEIGHTS, "componentType", json!(5125))),
            &["accessor 4", "WEIGHTS"],
        ),
        ("WEIGHTS_0 as VEC3", glb.with(|g| acc(g, R_WEIGHTS, "type", json!("VEC3"))), &["accessor 4", "WEIGHTS"]),
        ("IBM as VEC4", glb.with(|g| acc(g, R_IBM, "type", json!("VEC4"))), &["accessor 9", "inverseBindMatrices"]),
        ("IBM count below the joint count", glb.with(|g| acc(g, R_IBM, "count", json!(1))), &["inverse bind"]),
        (
            "animation input as VEC3",
            glb.with(|g| acc(g, R_TIMES, "type", json!("VEC3"))),
            &["animation 0", "accessor 5"],
        ),
        (
            "rotation output as VEC3",
            glb.with(|g| acc(g, R_ROTATIONS, "type", json!("VEC3"))),
            &["animation 0", "accessor 7", "rotation"],
        ),
        (
            "rotation output count 49",
            glb.with(|g| acc(g, R_ROTATIONS, "count", json!(49))),
            &["animation 0", "49 output values"],
        ),
        ("indices as FLOAT", glb.with(|g| acc(g, R_INDICES, "componentType", json!(5126))), &["indices"]),
        (
            "buffer view longer than the buffer",
            glb.with(|g| g.json["bufferViews"][2]["byteLength"] = json!(1 << 30)),
            &["buffer"],
        ),
        (
            "byteStride below the element size",
            glb.with(|g| g.json["bufferViews"][1]["byteStride"] = json!(4)),
            &["stride"],
        ),
        (
            "JOINTS_0 without WEIGHTS_0",
            glb.with(|g| {
                g.json["meshes"][0]["primitives"][0]["attributes"].as_object_mut().unwrap().remove("WEIGHTS_0");
            }),
            &["JOINTS_0 without WEIGHTS_0"],
        ),
        (
            "CUBICSPLINE with one value per key",
            glb.with(|g| g.json["animations"][0]["samplers"][0]["interpolation"] = json!("CUBICSPLINE")),
            &["animation 0", "output values"],
        ),
        (
            "morph weights on a node without targets",
            glb.with(|g| {
                // A scalar float output (the key times), so only the missing targets are wrong.
                let ch = &mut g.json["animations"][0]["channels"][0];
                ch["target"]["path"] = json!("weights");
                let s = ch["sampler"].as_u64().unwrap() as usize;
                g.json["animations"][0]["samplers"][s]["output"] = json!(R_TIMES);
            }),
            &["morph"],
        ),
        (
            "skin joint that is no node",
            glb.with(|g| g.json["skins"][0]["joints"] = json!([3, 99])),
            &["skins[0].joints[1]"],
        ),
        (
            // Regression: gltf-json 1.4.1 panicked here (found by fuzz/fuzz_targets/gltf.rs).
            "POSITION accessor index out of range",
            glb.with(|g| g.json["meshes"][0]["primitives"][0]["attributes"]["POSITION"] = json!(99)),
            &["POSITION", "accessor 99"],
        ),
        (
            // Regression: the gltf crate unwrapped this unknown path (found by fuzzing).
            "unknown animation target path",
            glb.with(|g| g.json["animations"][0]["channels"][0]["target"]["path"] = json!("rotapion")),
            &["animation 0 channel 0", "rotapion"],
        ),
        (
            "unknown interpolation",
            glb.with(|g| g.json["animations"][0]["samplers"][0]["interpolation"] = json!("SMOOTH")),
            &["animation 0 sampler 0", "SMOOTH"],
        ),
        ("node cycle", glb.with(|g| g.json["nodes"][4]["children"] = json!([3])), &["node"]),
        (
            "unsupported required extension",
            glb.with(|g| g.json["extensionsRequired"] = json!(["KHR_draco_x"])),
            &["KHR_draco_x"],
        ),
    ];
    for (case, bytes, needles) in cases {
        refused(case, load_glb(case, &bytes), needles);
    }
}

#[test]
fn corrupted_buffer_data_is_refused() {
    let Some(assets) = assets() else { return };
    let (_, glb) = rigged_simple(&assets);
    let cases: Vec<(&str, Vec<u8>, &[&str])> = vec![
        (
            "joint index 7 of a 2-joint skin",
            glb.with(|g| g.set_u16(R_JOINTS, 5, 0, 7)),
            &["vertex 5", "joint 7", "skin 0 has 2 joints"],
        ),
        (
            "NaN in an inverse bind matrix",
            glb.with(|g| g.set_f32(R_IBM, 1, 12, f32::NAN)),
            &["skin 0", "non-finite inverse bind matrix"],
        ),
        ("infinite inverse bind matrix", glb.with(|g| g.set_f32(R_IBM, 0, 0, f32::INFINITY)), &["non-finite"]),
        ("NaN in a position", glb.with(|g| g.set_f32(R_POSITION, 17, 1, f32::NAN)), &["vertex 17", "non-finite"]),
        ("negative weight", glb.with(|g| g.set_f32(R_WEIGHTS, 3, 0, -0.5)), &["vertex 3", "weight"]),
        ("NaN weight", glb.with(|g| g.set_f32(R_WEIGHTS, 3, 1, f32::NAN)), &["vertex 3", "weight"]),
        (
            "NaN in a rotation key",
            glb.with(|g| g.set_f32(R_ROTATIONS, 12, 2, f32::NAN)),
            &["animation 0", "key 12", "non-finite"],
        ),
        (
            "zero rotation key",
            glb.with(|g| (0..4).for_each(|c| g.set_f32(R_ROTATIONS, 3, c, 0.0))),
            &["rotation key 3", "length 0"],
        ),
        ("NaN key time", glb.with(|g| g.set_f32(R_TIMES, 4, 0, f32::NAN)), &["animation 0"]),
        ("key times out of order", glb.with(|g| g.set_f32(R_TIMES, 4, 0, 100.0)), &["animation 0", "increase"]),
        (
            "triangle index past the vertices",
            glb.with(|g| {
                let i = g.at(R_INDICES, 6, 0, 2);
                g.bin[i..i + 2].copy_from_slice(&500u16.to_le_bytes());
            }),
            &["triangle 2", "500"],
        ),
    ];
    for (case, bytes, needles) in cases {
        refused(case, load_glb(case, &bytes), needles);
    }
    // A rotation key that is far from unit length is normalised with a warning.
    let bytes = glb.with(|g| (0..4).for_each(|c| g.set_f32(R_ROTATIONS, 3, c, 0.25)));
    let rig = load_glb("non-unit rotation key", &bytes).unwrap();
    assert!(rig.warnings.iter().any(|w| w.contains("1 rotation keys were not unit")), "{:?}", rig.warnings);
}

#[test]
fn not_gltf_at_all() {
    let cases: &[(&str, &[u8])] = &[
        ("empty", b""),
        ("a glb header only", b"glTF\x02\0\0\0\x0c\0\0\0"),
        ("a glb claiming 4 GB", b"glTF\x02\0\0\0\xff\xff\xff\xff\xf0\xff\xff\xffJSON{}"),
        ("empty JSON object", b"{}"),
        ("JSON array", b"[1, 2]"),
        ("text", b"HIERARCHY\nROOT a {"),
        ("invalid UTF-8", b"\xff\xfe\xfd"),
        ("buffer URI to a missing file", br#"{"asset":{"version":"2.0"},"buffers":[{"uri":"nope.bin","byteLength":4}]}"#),
        (
            "bad base64 data URI",
            br#"{"asset":{"version":"2.0"},"buffers":[{"uri":"data:application/octet-stream;base64,@@@@","byteLength":4}]}"#,
        ),
    ];
    for (case, bytes) in cases {
        assert!(load_glb(case, bytes).is_err(), "{case}: loaded");
    }
    // The smallest valid document is an empty rig, not an error.
    let rig = load_glb("minimal", br#"{"asset":{"version":"2.0"}}"#).unwrap();
    assert!(rig.skeleton.is_empty() && rig.meshes.is_empty());
}

/// Deterministic random byte changes all over a GLB: each result loads or is refused.
#[test]
fn random_byte_flips_never_panic() {
    let Some(assets) = assets() else { return };
    let (bytes, _) = rigged_simple(&assets);
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut next = move || {
        // xorshift64* (Vigna 2016).
        state ^= state >> 12;
        state ^= state << 25;
        state ^= state >> 27;
        state.wrapping_mul(0x2545_f491_4f6c_dd1d)
    };
    let (mut loaded, mut refused) = (0, 0);
    for case in 0..400 {
        let mut b = bytes.clone();
        for _ in 0..1 + next() % 4 {
            let i = (next() % b.len() as u64) as usize;
            b[i] = next() as u8;
        }
        match load_glb(&format!("flip case {case}"), &b) {
            Ok(rig) => {
                loaded += 1;
                // What loads must evaluate without panicking too.
                no_panic(&format!("evaluating flip case {case}"), || evaluate_everything(&rig));
            }
            Err(e) => {
                assert!(!e.to_string().is_empty());
                refused += 1;
            }
        }
    }
    eprintln!("random flips: {loaded} loaded, {refused} refused");
}

fn evaluate_everything(rig: &Rig) {
    let mut pose = anim::Pose::rest(&rig.skeleton);
    let mut world = Vec::new();
    let mut out = anim::SkinnedVertices::default();
    for named in &rig.animations {
        let (s, e) = named.clip.time_range();
        for t in [s - 1.0, s, 0.5 * (s + e), e, e + 1.0] {
            named.clip.sample(&rig.skeleton, t, &mut pose);
            anim::forward_kinematics(&rig.skeleton, &pose.local, glam::DAffine3::IDENTITY, &mut world);
            for (i, mesh) in rig.meshes.iter().enumerate() {
                let w = pose.morph_weights.get(i).filter(|w| !w.is_empty()).unwrap_or(&mesh.default_morph_weights);
                anim::skinning::skin(mesh, &world, anim::Skinning::Lbs, w, &mut out);
            }
        }
    }
}

const SIMPLE_BVH: &str = "HIERARCHY
ROOT Hips
{
\tOFFSET 0 0 0
\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
\tJOINT Spine
\t{
\t\tOFFSET 0 10 0
\t\tCHANNELS 3 Zrotation Xrotation Yrotation
\t\tEnd Site
\t\t{
\t\t\tOFFSET 0 5 0
\t\t}
\t}
}
MOTION
Frames: 2
Frame Time: 0.0333333
1 2 3 0 0 0 0 0 0
1 2 3 10 20 30 40 50 60
";

fn bvh_refused(case: &str, text: &str, line: Option<usize>, needles: &[&str]) {
    let result = no_panic(case, || parse_bvh(text, &BvhOptions::default()));
    let e = match result {
        Ok(_) => panic!("{case}: parsed, but should have been refused"),
        Err(e) => e,
    };
    let msg = e.to_string();
    if line.is_some() {
        assert_eq!(e.line, line, "{case}: wrong line: {msg}");
    }
    assert!(e.line.is_some(), "{case}: the error should give a line: {msg}");
    for n in needles {
        assert!(msg.to_lowercase().contains(&n.to_lowercase()), "{case}: should mention '{n}': {msg}");
    }
}

#[test]
fn broken_bvh_text_is_refused_with_its_line() {
    parse_bvh(SIMPLE_BVH, &BvhOptions::default()).unwrap();
    let replace = |from: &str, to: &str| {
        assert!(SIMPLE_BVH.contains(from), "{from}");
        SIMPLE_BVH.replacen(from, to, 1)
    };
    let cases: Vec<(&str, String, Option<usize>, &[&str])> = vec![
        ("NaN in motion", replace("40 50 60", "40 nan 60"), Some(20), &["nan"]),
        ("infinity in motion", replace("40 50 60", "40 inf 60"), Some(20), &["inf"]),
        ("text in motion", replace("40 50 60", "40 abc 60"), Some(20), &["abc"]),
        ("text in OFFSET", replace("OFFSET 0 10 0", "OFFSET 0 ten 0"), Some(8), &["ten"]),
        ("motion line too short", replace("40 50 60", "40 50"), Some(20), &[]),
        ("motion line too long", replace("40 50 60", "40 50 60 70"), Some(20), &[]),
        ("Frames larger than the file", replace("Frames: 2", "Frames: 99999999999999"), None, &["Frames"]),
        ("Frames overflowing", replace("Frames: 2", "Frames: 999999999999999999999999"), Some(17), &["Frames"]),
        ("Frames negative", replace("Frames: 2", "Frames: -1"), Some(17), &["Frames"]),
        ("Frames 0", replace("Frames: 2", "Frames: 0"), Some(17), &["Frames"]),
        ("Frame Time 0", replace("Frame Time: 0.0333333", "Frame Time: 0"), Some(18), &["Frame Time"]),
        ("Frame Time negative", replace("Frame Time: 0.0333333", "Frame Time: -1"), Some(18), &["Frame Time"]),
        ("Frame Time NaN", replace("Frame Time: 0.0333333", "Frame Time: NaN"), Some(18), &["Frame Time"]),
        ("7 channels", replace("CHANNELS 3", "CHANNELS 7"), Some(9), &["7"]),
        ("channel count larger than the list", replace("CHANNELS 3", "CHANNELS 4"), Some(10), &["End"]),
        (
            "unknown channel",
            replace("Zrotation Xrotation Yrotation\n\t\tEnd", "Wrotation Xrotation Yrotation\n\t\tEnd"),
            Some(9),
            &["Wrotation"],
        ),
        ("missing closing brace", SIMPLE_BVH.replacen("}\nMOTION", "MOTION", 1), None, &["Hips"]),
        ("extra closing brace", SIMPLE_BVH.replacen("}\nMOTION", "}\n}\nMOTION", 1), Some(16), &["}"]),
        ("no MOTION", SIMPLE_BVH[..SIMPLE_BVH.find("MOTION").unwrap()].to_string(), None, &["end of file"]),
        ("End Site with CHANNELS", replace("OFFSET 0 5 0", "OFFSET 0 5 0 CHANNELS 1 Xrotation"), None, &["End Site"]),
        ("no HIERARCHY", SIMPLE_BVH.replacen("HIERARCHY", "", 1), Some(2), &["HIERARCHY"]),
        ("empty", String::new(), Some(1), &["empty"]),
    ];
    for (case, text, line, needles) in cases {
        bvh_refused(case, &text, line, needles);
    }
}

#[test]
fn truncated_bvh_never_panics() {
    // Every prefix of the file: parsed (only when the cut falls in the last number, which
    // then reads as a shorter number, or in the trailing newline) or refused with a line
    // number inside the text.
    let lines = SIMPLE_BVH.lines().count();
    let last_number = SIMPLE_BVH.trim_end().rfind(' ').unwrap() + 1;
    for (cut, _) in SIMPLE_BVH.char_indices() {
        let text = &SIMPLE_BVH[..cut];
        let case = format!("BVH cut at byte {cut}");
        match no_panic(&case, || parse_bvh(text, &BvhOptions::default())) {
            Ok(_) => assert!(cut > last_number, "{case}: parsed"),
            Err(e) => {
                let line = e.line.unwrap_or_else(|| panic!("{case}: no line: {e}"));
                assert!((1..=lines).contains(&line), "{case}: line {line}: {e}");
            }
        }
    }
}

#[test]
fn pathological_bvh_is_fast_and_bounded() {
    // 20000 nested joints: the parser is iterative, so no stack overflow; the skeleton loads.
    let depth = 20_000;
    let mut text = String::from("HIERARCHY\nROOT j0\n{\nOFFSET 0 0 0\nCHANNELS 3 Zrotation Xrotation Yrotation\n");
    for i in 1..depth {
        text.push_str(&format!("JOINT j{i}\n{{\nOFFSET 0 1 0\nCHANNELS 1 Xrotation\n"));
    }
    text.push_str(&"}\n".repeat(depth));
    text.push_str("MOTION\nFrames: 1\nFrame Time: 0.1\n");
    text.push_str(&"0 ".repeat(3 + depth - 1));
    text.push('\n');
    let bvh = no_panic("deep nesting", || parse_bvh(&text, &BvhOptions::default())).unwrap();
    assert_eq!(bvh.skeleton.len(), depth);

    // One enormous motion line claimed by Frames: 1e9 is refused by counting, not by allocating.
    let huge = SIMPLE_BVH.replacen("Frames: 2", "Frames: 1000000000", 1);
    bvh_refused("Frames: 1e9 with two lines", &huge, None, &["Frames"]);

    // Non-UTF-8 bytes in a file: a clear error naming the file.
    let path = std::env::temp_dir().join(format!("kinetrace-invalid-{}.bvh", std::process::id()));
    std::fs::write(&path, b"HIERARCHY\nROOT \xff\xfe {\n").unwrap();
    let e = no_panic("non-UTF-8 file", || load_bvh(&path, &BvhOptions::default())).unwrap_err();
    let _ = std::fs::remove_file(&path);
    assert!(e.to_string().contains(&*path.to_string_lossy()), "{e}");
}
