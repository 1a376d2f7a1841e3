//! glTF skinning against three.js: every `reference/*.three-r187.json` is replayed through
//! `crate::pose_query::pose`, the code behind `kinetrace pose`, and each joint world position and
//! each skinned vertex world position must lie within `1e-5 x` the model's size of the
//! reference (issue 3; the size is the diagonal of the skinned mesh's bounding box at the
//! first reference time).
//!
//! A reference file names its model in `"file"` (the file name under `<assets>/gltf/`, any
//! directory prefix and trailing remark ignored), its animation in `"clip"` (three.js calls an
//! unnamed animation `animation_<index>`, and so does our loader), and has `"samples"`:
//! `{"t", "joints": {name: [x, y, z]}, "vertices": [{"index", "world"}]}`. Joint names are node
//! names, or `joint<k>` for the k-th joint of the skin when the node has no name (the three.js
//! exporter's convention). Vertex indices refer to the model's one skinned primitive, or to
//! the primitive named by optional `"mesh"` (node name) and `"primitive"` keys. To add a model,
//! drop its reference JSON into `reference/` and its glTF into `gltf/`.
//!
//! Assets: `$KINETRACE_ASSETS`, else `<CARGO_MANIFEST_DIR>/../../shared/assets`. Without them
//! the tests print where they looked and pass, unless `$CI` is set, where they fail.

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use crate::evaluate::Evaluator;
use crate::posing::{PoseAt, PoseClip, Posed, Posing};
use anim::Rig;
use anim::skinning::Skinning;
use serde_json::Value;

const RELATIVE_TOLERANCE: f64 = 1e-5;

fn assets() -> Option<PathBuf> {
    test_support::require_asset(&["gltf", "reference"])
}

/// The model file a reference's `"file"` names: its last path component, up to the first space.
fn model_path(assets: &Path, file: &str) -> PathBuf {
    let first = file.split_whitespace().next().unwrap_or(file);
    let name = Path::new(first).file_name().unwrap_or_else(|| panic!("reference names no file: '{file}'"));
    assets.join("gltf").join(name)
}

fn vec3(v: &Value, what: &str) -> [f64; 3] {
    let a = v.as_array().unwrap_or_else(|| panic!("{what}: not an array"));
    assert_eq!(a.len(), 3, "{what}: not 3 numbers");
    [0, 1, 2].map(|i| a[i].as_f64().unwrap_or_else(|| panic!("{what}: not a number")))
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// Index into `rig.meshes` of the primitive the reference's vertex indices refer to.
fn reference_mesh(rig: &Rig, reference: &Value, label: &str) -> usize {
    let skinned: Vec<usize> = (0..rig.meshes.len()).filter(|&m| mesh_is_skinned(rig, m)).collect();
    match (reference.get("mesh").and_then(Value::as_str), reference.get("primitive").and_then(Value::as_u64)) {
        (None, None) => {
            assert_eq!(
                skinned.len(),
                1,
                "{label}: the model has {} skinned primitives; say which with \"mesh\" and \"primitive\"",
                skinned.len()
            );
            skinned[0]
        }
        (node, prim) => rig
            .meshes
            .iter()
            .position(|m| node.is_none_or(|n| m.name == n) && prim.is_none_or(|p| m.primitive as u64 == p))
            .unwrap_or_else(|| panic!("{label}: no primitive matches mesh {node:?} primitive {prim:?}")),
    }
}

/// A rigid (unskinned) mesh has one slot, its own node, with an identity inverse bind matrix.
fn mesh_is_skinned(rig: &Rig, m: usize) -> bool {
    let mesh = &rig.meshes[m];
    !(mesh.joints.len() == 1 && rig.skeleton.joint(mesh.joints[0]).name == mesh.name)
}

/// three.js's `PropertyBinding.sanitizeNodeName`: whitespace becomes `_`, and the characters
/// `[ ] . : /` (reserved in its property paths) are dropped, so node `Bone.001` is `Bone001`.
fn three_js_name(name: &str) -> String {
    name.chars().filter(|c| !"[].:/".contains(*c)).map(|c| if c.is_whitespace() { '_' } else { c }).collect()
}

/// The rig joint a reference joint name means: the skin joint whose node name is `name` (as
/// three.js sanitises it), or `joint<k>`, slot k of the skin.
fn resolve_joint(rig: &Rig, mesh: usize, name: &str, label: &str) -> usize {
    let slots = &rig.meshes[mesh].joints;
    let named: Vec<usize> =
        slots.iter().copied().filter(|&j| three_js_name(&rig.skeleton.joint(j).name) == name).collect();
    match named.as_slice() {
        [j] => return *j,
        [] => {}
        _ => panic!("{label}: several skin joints are called '{name}'"),
    }
    let k: usize = name
        .strip_prefix("joint")
        .and_then(|k| k.parse().ok())
        .unwrap_or_else(|| panic!("{label}: the rig has no joint '{name}'"));
    *slots.get(k).unwrap_or_else(|| panic!("{label}: '{name}' but the skin has {} joints", slots.len()))
}

/// Diagonal of the bounding box of every skinned vertex of the first pose.
fn model_size(first: &Posed) -> f64 {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for mesh in &first.vertices {
        for v in mesh {
            for i in 0..3 {
                lo[i] = lo[i].min(f64::from(v[i]));
                hi[i] = hi[i].max(f64::from(v[i]));
            }
        }
    }
    dist(lo, hi)
}

/// The worst joint and vertex errors of one reference, relative to the model size.
struct Outcome {
    joints: f64,
    vertices: f64,
    checked: usize,
}

fn check_reference(assets: &Path, ref_path: &Path) -> Outcome {
    let label = ref_path.file_name().unwrap().to_string_lossy().into_owned();
    let text = std::fs::read_to_string(ref_path).unwrap_or_else(|e| panic!("{label}: {e}"));
    let reference: Value = serde_json::from_str(&text).unwrap_or_else(|e| panic!("{label}: {e}"));
    let file = reference["file"].as_str().unwrap_or_else(|| panic!("{label}: no \"file\""));
    let model = model_path(assets, file);
    let samples = reference["samples"].as_array().unwrap_or_else(|| panic!("{label}: no \"samples\""));
    assert!(!samples.is_empty(), "{label}: no samples");
    let times: Vec<f64> = samples.iter().map(|s| s["t"].as_f64().expect("sample t")).collect();

    let clip = match reference["clip"].as_str() {
        Some(name) => PoseClip::Animation(name.to_string()),
        None => PoseClip::Own,
    };
    let posing = Posing::of_rig(&model, &clip, Skinning::Lbs, 24.0)
        .unwrap_or_else(|e| panic!("{label}: kinetrace pose failed: {e}"));
    let posed: Vec<Posed> = times.iter().map(|&t| posing.pose(PoseAt::Time(t), true)).collect();
    let rig = anim::load_rig(&model).unwrap_or_else(|e| panic!("{label}: {e}"));
    let mesh = reference_mesh(&rig, &reference, &label);
    let size = model_size(&posed[0]);
    assert!(size.is_finite() && size > 0.0, "{label}: degenerate model size {size}");
    let tolerance = RELATIVE_TOLERANCE * size;

    let mut outcome = Outcome { joints: 0.0, vertices: 0.0, checked: 0 };
    let mut failures = Vec::new();
    for (sample, (ref_sample, &t)) in posed.iter().zip(samples.iter().zip(&times)) {
        let joints = ref_sample["joints"].as_object().unwrap_or_else(|| panic!("{label} t={t}: no joints"));
        for (name, want) in joints {
            let j = resolve_joint(&rig, mesh, name, &label);
            let got = sample.world[j].translation.to_array();
            let want = vec3(want, &format!("{label} t={t} joint {name}"));
            let err = dist(got, want);
            outcome.joints = outcome.joints.max(err / size);
            outcome.checked += 1;
            if err > tolerance {
                failures.push(format!("t={t} joint {name}: got {got:?}, three.js {want:?} (error {err:.3e})"));
            }
        }
        let vertices = &sample.vertices[mesh];
        for v in ref_sample["vertices"].as_array().unwrap_or_else(|| panic!("{label} t={t}: no vertices")) {
            let index = v["index"].as_u64().expect("vertex index") as usize;
            let got = vertices.get(index).unwrap_or_else(|| panic!("{label}: vertex {index} out of range"));
            let got = got.to_array().map(f64::from);
            let want = vec3(&v["world"], &format!("{label} t={t} vertex {index}"));
            let err = dist(got, want);
            outcome.vertices = outcome.vertices.max(err / size);
            outcome.checked += 1;
            if err > tolerance {
                failures.push(format!("t={t} vertex {index}: got {got:?}, three.js {want:?} (error {err:.3e})"));
            }
        }
    }
    assert!(
        failures.is_empty(),
        "{label}: {} of {} positions are further than {tolerance:.3e} (1e-5 x size {size:.4}) from three.js:\n  {}",
        failures.len(),
        outcome.checked,
        failures.join("\n  ")
    );
    outcome
}

#[test]
fn skinned_models_match_three_js() {
    let Some(assets) = assets() else { return };
    let mut refs: Vec<PathBuf> = std::fs::read_dir(assets.join("reference"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.to_string_lossy().ends_with(".three-r187.json"))
        .collect();
    refs.sort();
    let names: HashSet<String> = refs.iter().map(|p| p.file_name().unwrap().to_string_lossy().into_owned()).collect();
    for model in ["RiggedSimple", "SimpleSkin", "RiggedFigure", "Fox", "CesiumMan-embedded-pre2020"] {
        assert!(names.contains(&format!("{model}.three-r187.json")), "reference for {model} is missing");
    }
    for r in &refs {
        let o = check_reference(&assets, r);
        eprintln!(
            "{}: {} positions, worst joint error {:.2e}, worst vertex error {:.2e} (relative to model size)",
            r.file_name().unwrap().to_string_lossy(),
            o.checked,
            o.joints,
            o.vertices
        );
    }
}

/// CesiumMan-pre2020's weights do not sum to 1: the loader renormalises them, as three.js does,
/// and says so, naming the primitive and how many vertices were off.
#[test]
fn cesium_man_weights_are_renormalised_with_a_warning() {
    let Some(assets) = assets() else { return };
    let rig = anim::load_rig(&assets.join("gltf/CesiumMan-embedded-pre2020.gltf")).unwrap();
    let warning = rig.warnings.iter().find(|w| w.contains("renormalised")).expect("a renormalisation warning");
    assert!(warning.contains("primitive 0"), "{warning}");
    let off: usize = warning.split(':').nth(1).and_then(|s| s.split_whitespace().next()?.parse().ok()).unwrap();
    assert!(off > 0 && off < rig.meshes[0].positions.len(), "{warning}");
    for v in 0..rig.meshes[0].positions.len() {
        let sum: f32 = rig.meshes[0].influences.of(v).map(|(_, w)| w).sum();
        assert!((sum - 1.0).abs() < 1e-5, "vertex {v} weights sum to {sum}");
    }
}

/// RecursiveSkeletons: one mesh is used by 84 nodes, each with its own skin, so there are 84
/// skinned instances, each bound to its own ten joints and moving with them.
#[test]
fn recursive_skeletons_pose_every_instance_on_its_own_skin() {
    let Some(assets) = assets() else { return };
    let path = assets.join("gltf/RecursiveSkeletons.glb");
    let rig = anim::load_rig(&path).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(rig.meshes.len(), 84, "one skinned instance per skinned node");
    let mut all_joints = HashSet::new();
    for mesh in &rig.meshes {
        assert_eq!(mesh.joints.len(), 10);
        assert_eq!(mesh.positions.len(), 40);
        assert_eq!(mesh.positions, rig.meshes[0].positions, "all instances share the mesh");
        all_joints.extend(mesh.joints.iter().copied());
    }
    assert_eq!(all_joints.len(), 840, "no two instances share a joint");
    let clip = rig.animation("Track0").unwrap().clip.clone();
    let (start, end) = clip.time_range();
    assert!(end > start);

    // Each instance's skinned vertices must equal the spec formula (glTF 2.0 §3.7.3.3)
    // sum_i w_i (world[joint_i] * IBM_i) v evaluated with that instance's own joints.
    let mut eval = Evaluator::new(&rig, &clip, Skinning::Lbs);
    let mut moved = vec![false; rig.meshes.len()];
    let mut first = Vec::new();
    for (step, t) in [start, 0.5 * (start + end), end].into_iter().enumerate() {
        eval.evaluate(t, true);
        for (m, mesh) in rig.meshes.iter().enumerate() {
            for (v, p) in mesh.positions.iter().enumerate() {
                let mut expected = glam::DVec3::ZERO;
                for (slot, w) in mesh.influences.of(v) {
                    let joint_matrix = eval.world[mesh.joints[slot]] * mesh.inverse_bind[slot];
                    expected += joint_matrix.transform_point3(p.as_dvec3()) * f64::from(w);
                }
                let got = eval.skinned[m].positions[v];
                assert!(got.is_finite(), "instance {m} vertex {v} is not finite at t={t}");
                assert!((got.as_dvec3() - expected).length() < 1e-4, "instance {m} vertex {v} at t={t}");
            }
            if step == 0 {
                first.push(eval.skinned[m].positions.clone());
            } else if eval.skinned[m].positions != first[m] {
                moved[m] = true;
            }
        }
    }
    // Every instance is animated by its own joints, so every one moves.
    let still: Vec<usize> = (0..moved.len()).filter(|&m| !moved[m]).collect();
    assert!(still.is_empty(), "instances that never move: {still:?}");
    // And they are not all in one place: per-instance joint state, not one shared skeleton.
    let distinct: HashSet<[u32; 3]> =
        eval.skinned.iter().map(|s| s.positions[0].to_array().map(f32::to_bits)).collect();
    assert!(distinct.len() > 42, "only {} distinct positions of vertex 0 over 84 instances", distinct.len());
}
