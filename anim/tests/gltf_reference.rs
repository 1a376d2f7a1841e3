//! glTF skinning rules that the sample assets do not exercise, checked on variants of
//! SimpleSkin.gltf made here (the three.js comparison itself is `jobs/tests/gltf_reference.rs`,
//! which runs the references through `kinetrace pose`):
//!
//! * the skinned mesh node's own transform, and its parents', are ignored (Specification
//!   §3.7.3.3: "only the joint transforms are applied to the skinned mesh");
//! * influences split over JOINTS_0/WEIGHTS_0 and JOINTS_1/WEIGHTS_1 (u8 and u16 joints) skin
//!   exactly like the same influences in one set;
//! * a skin without inverseBindMatrices uses identities.
//!
//! Assets: `$KINETRACE_ASSETS`, else `<CARGO_MANIFEST_DIR>/../../shared/assets`. Without them
//! the tests print where they looked and pass, unless `$CI` is set, where they fail.

use std::path::{Path, PathBuf};

use kinetrace_anim as anim;

use anim::skinning::{SkinnedVertices, Skinning, skin};
use anim::{Clip, Pose, Rig};
use glam::{DAffine3, Vec3};
use serde_json::{Value, json};

fn simple_skin() -> Option<(Vec<u8>, PathBuf)> {
    let path = test_support::require_asset(&["gltf/SimpleSkin.gltf"])?.join("gltf/SimpleSkin.gltf");
    let bytes = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    Some((bytes, path))
}

fn load(json: &Value) -> Rig {
    let bytes = serde_json::to_vec(json).unwrap();
    anim::import::gltf::load_gltf_bytes(&bytes, None, Path::new("variant.gltf")).unwrap_or_else(|e| panic!("{e}"))
}

/// Skinned positions of every mesh at `t` of the rig's first animation (rest when `None`).
fn skinned(rig: &Rig, t: Option<f64>) -> Vec<Vec<Vec3>> {
    let clip = match t {
        Some(_) => rig.default_clip(),
        None => Clip::Rest,
    };
    let mut pose = Pose::rest(&rig.skeleton);
    clip.sample(&rig.skeleton, t.unwrap_or(0.0), &mut pose);
    let mut world = Vec::new();
    anim::forward_kinematics(&rig.skeleton, &pose.local, DAffine3::IDENTITY, &mut world);
    rig.meshes
        .iter()
        .map(|m| {
            let mut out = SkinnedVertices::default();
            skin(m, &world, Skinning::Lbs, &[], &mut out);
            out.positions
        })
        .collect()
}

fn assert_close(a: &[Vec<Vec3>], b: &[Vec<Vec3>], what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: mesh count");
    for (m, (pa, pb)) in a.iter().zip(b).enumerate() {
        for (v, (x, y)) in pa.iter().zip(pb).enumerate() {
            assert!((*x - *y).length() < 1e-6, "{what}: mesh {m} vertex {v}: {x} vs {y}");
        }
    }
}

const TIMES: [f64; 4] = [0.0, 0.8, 1.3, 4.2];

#[test]
fn the_skinned_mesh_nodes_transform_is_ignored() {
    let Some((bytes, _)) = simple_skin() else { return };
    let original: Value = serde_json::from_slice(&bytes).unwrap();
    let mut moved = original.clone();
    // Node 0 holds the skinned mesh: give it a transform and a transformed parent.
    moved["nodes"][0]["translation"] = json!([5.0, 0.0, -2.0]);
    moved["nodes"][0]["rotation"] = json!([0.0, 0.0, 0.3826834, 0.9238795]);
    moved["nodes"].as_array_mut().unwrap().push(json!({"children": [0], "translation": [0, 7, 0], "scale": [2, 2, 2]}));
    moved["scenes"][0]["nodes"] = json!([3, 1]);
    let (a, b) = (load(&original), load(&moved));
    assert!(!b.meshes.is_empty());
    for t in TIMES {
        assert_close(&skinned(&a, Some(t)), &skinned(&b, Some(t)), &format!("t={t}"));
    }
}

fn base64(bytes: &[u8]) -> String {
    const ABC: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::new();
    for chunk in bytes.chunks(3) {
        let n = (u32::from(chunk[0]) << 16)
            | (u32::from(*chunk.get(1).unwrap_or(&0)) << 8)
            | u32::from(*chunk.get(2).unwrap_or(&0));
        for i in 0..4 {
            if i <= chunk.len() {
                s.push(ABC[(n >> (18 - 6 * i) & 63) as usize] as char);
            } else {
                s.push('=');
            }
        }
    }
    s
}

#[test]
fn influences_in_two_sets_skin_like_one_set() {
    let Some((bytes, path)) = simple_skin() else { return };
    let original: Value = serde_json::from_slice(&bytes).unwrap();
    // The original influences, read with the gltf crate itself.
    let (doc, buffers, _) = gltf::import(&path).unwrap();
    let prim = doc.meshes().next().unwrap().primitives().next().unwrap();
    let reader = prim.reader(|b| Some(&buffers[b.index()]));
    let joints: Vec<[u16; 4]> = reader.read_joints(0).unwrap().into_u16().collect();
    let weights: Vec<[f32; 4]> = reader.read_weights(0).unwrap().into_f32().collect();
    let n = joints.len();
    // Set 0 keeps each vertex's first influence (u8 joints), set 1 its second (u16 joints):
    // every joint still has one non-zero weight per vertex, as the spec requires.
    let (mut j0, mut w0, mut j1, mut w1) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for v in 0..n {
        j0.extend([joints[v][0] as u8, 0, 0, 0]);
        j1.extend([joints[v][1], 0, 0, 0].iter().flat_map(|j| j.to_le_bytes()));
        w0.extend([weights[v][0], 0.0, 0.0, 0.0].iter().flat_map(|w| w.to_le_bytes()));
        w1.extend([weights[v][1], 0.0, 0.0, 0.0].iter().flat_map(|w| w.to_le_bytes()));
    }
    let buffer = original["buffers"].as_array().unwrap().len();
    let mut data = Vec::new();
    let mut views = Vec::new();
    for part in [&j0, &j1, &w0, &w1] {
        views.push(json!({"buffer": buffer, "byteOffset": data.len(), "byteLength": part.len()}));
        data.extend_from_slice(part);
    }
    let mut split = original.clone();
    split["buffers"].as_array_mut().unwrap().push(
        json!({"byteLength": data.len(), "uri": format!("data:application/octet-stream;base64,{}", base64(&data))}),
    );
    let first_view = split["bufferViews"].as_array().unwrap().len();
    split["bufferViews"].as_array_mut().unwrap().extend(views);
    let first_acc = split["accessors"].as_array().unwrap().len();
    for (i, ct) in [5121, 5123, 5126, 5126].into_iter().enumerate() {
        split["accessors"]
            .as_array_mut()
            .unwrap()
            .push(json!({"bufferView": first_view + i, "componentType": ct, "count": n, "type": "VEC4"}));
    }
    let attrs = &mut split["meshes"][0]["primitives"][0]["attributes"];
    attrs["JOINTS_0"] = json!(first_acc);
    attrs["JOINTS_1"] = json!(first_acc + 1);
    attrs["WEIGHTS_0"] = json!(first_acc + 2);
    attrs["WEIGHTS_1"] = json!(first_acc + 3);
    let (a, b) = (load(&original), load(&split));
    assert!(b.warnings.is_empty(), "{:?}", b.warnings);
    let two = (0..n).filter(|&v| b.meshes[0].influences.of(v).count() == 2).count();
    assert!(two >= 4, "vertices with influences from both sets: {two}");
    for t in TIMES {
        assert_close(&skinned(&a, Some(t)), &skinned(&b, Some(t)), &format!("t={t}"));
    }
}

#[test]
fn missing_inverse_bind_matrices_are_identities() {
    let Some((bytes, _)) = simple_skin() else { return };
    let original: Value = serde_json::from_slice(&bytes).unwrap();
    let mut bare = original.clone();
    bare["skins"][0].as_object_mut().unwrap().remove("inverseBindMatrices");
    let rig = load(&bare);
    assert!(rig.meshes[0].inverse_bind.iter().all(|m| *m == DAffine3::IDENTITY));
    // At rest joint 1 sits at (0, 1, 0): with identity IBMs each vertex moves up by its
    // joint-1 weight (SimpleSkin's real IBM would cancel that).
    let rest = &skinned(&rig, None)[0];
    let bound = &rig.meshes[0];
    for (v, got) in rest.iter().enumerate() {
        let w1: f32 = bound
            .influences
            .of(v)
            .filter(|(s, _)| bound.joints[*s] == rig.skeleton.find("node2").unwrap())
            .map(|(_, w)| w)
            .sum();
        let want = bound.positions[v] + Vec3::Y * w1;
        assert!((*got - want).length() < 1e-6, "vertex {v}: {got} vs {want}");
    }
}
