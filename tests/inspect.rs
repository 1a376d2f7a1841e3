//! `kinetrace inspect`: every rig and clip format through the real binary, and the JSON
//! form's shape pinned (its keys at every level), as the README documents it.

use crate::common;

use std::collections::BTreeSet;
use std::path::Path;

use common::*;
use serde_json::Value;

fn inspect_json(file: &Path) -> Value {
    let o = run(&["inspect", file.to_str().unwrap(), "--json"]);
    assert!(o.status.success(), "inspect {}: {}", file.display(), stderr(&o));
    serde_json::from_slice(&o.stdout).unwrap()
}

fn keys(v: &Value) -> BTreeSet<&str> {
    v.as_object().unwrap_or_else(|| panic!("not an object: {v}")).keys().map(String::as_str).collect()
}

fn set<'a>(k: &[&'a str]) -> BTreeSet<&'a str> {
    k.iter().copied().collect()
}

/// The keys of every object in the document, by where it is (`rig.joints[]`), pinned: the
/// stable shape of `inspect --json` (fields marked optional in the README may be absent).
fn assert_shape(doc: &Value) {
    let top = keys(doc);
    assert!(set(&["format_version", "file", "kind", "animations", "warnings"]).is_subset(&top), "{top:?}");
    assert!(top.is_subset(&set(&["format_version", "file", "kind", "rig", "animations", "bvh", "warnings"])));
    assert_eq!(doc["format_version"], 1);
    if let Some(rig) = doc.get("rig") {
        assert_eq!(keys(rig), set(&["name", "joints", "skins", "meshes", "materials", "cameras"]));
        for j in rig["joints"].as_array().unwrap() {
            let k = keys(j);
            assert!(set(&["name", "parent", "depth", "type"]).is_subset(&k), "{k:?}");
            assert!(k.is_subset(&set(&["name", "parent", "depth", "type", "axis", "limits"])), "{k:?}");
        }
        for s in rig["skins"].as_array().unwrap() {
            assert_eq!(keys(s), set(&["mesh", "primitive", "joints", "vertices", "max_influences"]));
        }
        for m in rig["meshes"].as_array().unwrap() {
            assert_eq!(keys(m), set(&["name", "primitive", "vertices", "triangles", "morph_targets", "material"]));
        }
        for m in rig["materials"].as_array().unwrap() {
            assert_eq!(keys(m), set(&["name", "base_color_factor", "metallic", "roughness", "textures"]));
        }
    }
    for a in doc["animations"].as_array().unwrap() {
        assert_eq!(keys(a), set(&["name", "start_s", "end_s", "duration_s", "keys", "interpolations", "channels"]));
        for c in a["channels"].as_array().unwrap() {
            assert_eq!(keys(c), set(&["target", "property", "keys", "interpolation"]));
        }
    }
    if let Some(b) = doc.get("bvh") {
        assert_eq!(keys(b), set(&["frames", "frame_time_s", "fps", "channels"]));
    }
}

#[test]
fn a_json_rig_and_a_keyframe_clip_are_inspected() {
    let ex = repo().join("examples/leg_walk");
    let rig = inspect_json(&ex.join("leg.rig.json"));
    assert_shape(&rig);
    assert_eq!(rig["kind"], "json_rig");
    let knee = rig["rig"]["joints"].as_array().unwrap().iter().find(|j| j["name"] == "knee").unwrap();
    assert_eq!((knee["type"].as_str(), knee["parent"].as_str()), (Some("pin"), Some("hip")));
    assert_eq!(knee["limits"]["min_deg"].as_f64().map(f64::round), Some(-140.0));
    assert_eq!(rig["rig"]["skins"][0]["max_influences"], 2);
    let clip = inspect_json(&ex.join("walk.clip.json"));
    assert_shape(&clip);
    assert_eq!(clip["kind"], "keyframe_clip");
    assert!(clip.get("rig").is_none());
    assert_eq!(clip["animations"][0]["duration_s"], 1.0);
    assert_eq!(clip["animations"][0]["channels"][0]["target"], "hip");
    // The text form says the same to a person.
    let o = run(&["inspect", ex.join("leg.rig.json").to_str().unwrap()]);
    assert!(stdout(&o).contains("    hip (pin, limits min_deg -30.00, max_deg 45.00)"), "{}", stdout(&o));
}

#[test]
fn gltf_and_bvh_files_list_animations_skins_and_channels() {
    let Some(assets) =
        test_support::require_asset(&["gltf/Fox.glb", "gltf/InterpolationTest.glb", "bvh/cmu_12_01_walk.bvh"])
    else {
        return;
    };
    let fox = inspect_json(&assets.join("gltf/Fox.glb"));
    assert_shape(&fox);
    let names: Vec<&str> = fox["animations"].as_array().unwrap().iter().map(|a| a["name"].as_str().unwrap()).collect();
    assert_eq!(names, ["Survey", "Walk", "Run"], "the names a job's clip.animation selects");
    let walk = &fox["animations"][1];
    assert!((walk["duration_s"].as_f64().unwrap() - 0.708).abs() < 1e-3, "{walk}");
    assert_eq!(walk["interpolations"], serde_json::json!(["linear"]));
    let skin = &fox["rig"]["skins"][0];
    assert_eq!(
        (skin["joints"].as_u64(), skin["vertices"].as_u64(), skin["max_influences"].as_u64()),
        (Some(24), Some(1728), Some(4))
    );
    assert_eq!(fox["rig"]["materials"][0]["name"], "fox_material");

    let interp = inspect_json(&assets.join("gltf/InterpolationTest.glb"));
    let all: BTreeSet<&str> = interp["animations"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|a| a["interpolations"].as_array().unwrap().iter().map(|i| i.as_str().unwrap()))
        .collect();
    assert_eq!(all, set(&["cubicspline", "linear", "step"]));

    let bvh = inspect_json(&assets.join("bvh/cmu_12_01_walk.bvh"));
    assert_shape(&bvh);
    let b = &bvh["bvh"];
    assert_eq!(b["frames"], bvh["animations"][0]["keys"]);
    assert!((b["fps"].as_f64().unwrap() - 120.0).abs() < 0.01, "{b}");
    let hips = &b["channels"][0];
    assert_eq!(hips["joint"], "Hips");
    assert_eq!(hips["channels"].as_array().unwrap().len(), 6, "the root has positions and rotations");
}

#[test]
fn a_file_that_is_not_a_rig_exits_2_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("broken.bvh");
    std::fs::write(&bad, "HIERARCHY\nROOT Hips\n{\n").unwrap();
    let o = run(&["inspect", bad.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("broken.bvh"), "{}", stderr(&o));
    let o = run(&["inspect", "/no/such/rig.glb"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("/no/such/rig.glb"), "{}", stderr(&o));
}
