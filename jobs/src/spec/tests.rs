//! The spec against the libraries: its enums map onto theirs by name, and an `ik` clip is
//! `anim`'s IK layer description beside its `base`, in the job format as before.

use super::*;

#[test]
fn spec_enums_become_the_library_enum_of_the_same_name() {
    use anim::skinning::Skinning;
    for (spec, lib) in
        [(SkinningSpec::Rigid, Skinning::Rigid), (SkinningSpec::Lbs, Skinning::Lbs), (SkinningSpec::Dqs, Skinning::Dqs)]
    {
        assert_eq!(Skinning::from(spec), lib);
        // The job file's name of the method is the one reports use.
        assert_eq!(serde_json::to_value(spec).unwrap(), lib.name());
    }
    assert_eq!(Skinning::from(SkinningSpec::default()), Skinning::default());
    use raytracer::{Compression, PixelType};
    assert_eq!(PixelType::from(PixelSpec::Half), PixelType::Half);
    assert_eq!(PixelType::from(PixelSpec::Float), PixelType::Float);
    assert_eq!(PixelType::from(PixelSpec::default()), PixelType::default());
    for (spec, lib) in [
        (CompressionSpec::None, Compression::None),
        (CompressionSpec::Rle, Compression::Rle),
        (CompressionSpec::Zip, Compression::Zip),
        (CompressionSpec::Piz, Compression::Piz),
        (CompressionSpec::Pxr24, Compression::Pxr24),
    ] {
        assert_eq!(Compression::from(spec), lib);
    }
    assert_eq!(Compression::from(CompressionSpec::default()), Compression::default());
    use anim::mocap::{RootPosition, UpAxis};
    assert_eq!(RootPosition::from(RootPositionSpec::Replace), RootPosition::Replace);
    assert_eq!(RootPosition::from(RootPositionSpec::AddToOffset), RootPosition::AddToOffset);
    assert_eq!(UpAxis::from(UpAxisSpec::Y), UpAxis::Y);
    assert_eq!(UpAxis::from(UpAxisSpec::Z), UpAxis::Z);
}

#[test]
fn a_bvh_clip_without_options_reads_as_the_parser_defaults_and_each_option_is_passed_on() {
    let none: BvhClipSpec = serde_json::from_value(serde_json::json!({"path": "a.bvh"})).unwrap();
    assert_eq!(none.options(), anim::mocap::BvhOptions::default());
    let all: BvhClipSpec = serde_json::from_value(
        serde_json::json!({"path": "a.bvh", "root_position": "add_to_offset", "scale": 0.01, "up_axis": "z"}),
    )
    .unwrap();
    let o = all.options();
    assert_eq!(o.root_position, anim::mocap::RootPosition::AddToOffset);
    assert_eq!(o.up_axis, anim::mocap::UpAxis::Z);
    assert_eq!(o.scale, 0.01);
}

#[test]
fn lights_and_materials_become_the_renderers_with_the_sun_direction_normalised() {
    use glam::Vec3;
    use raytracer::{Light, Material};
    let sun = LightSpec::Sun { direction: [0.0, -2.0, 0.0], irradiance: [1.0, 2.0, 3.0], angular_diameter_deg: 0.53 };
    assert_eq!(
        Light::from(&sun),
        Light::Sun { direction: Vec3::NEG_Y, irradiance: Vec3::new(1.0, 2.0, 3.0), angular_diameter_deg: 0.53 }
    );
    let rect = LightSpec::Rect { center: [0.0, 1.0, 0.0], u: [2.0, 0.0, 0.0], v: [0.0, 0.0, 3.0], radiance: [4.0; 3] };
    assert_eq!(
        Light::from(&rect),
        Light::Rect {
            center: Vec3::Y,
            u: Vec3::new(2.0, 0.0, 0.0),
            v: Vec3::new(0.0, 0.0, 3.0),
            radiance: Vec3::splat(4.0)
        }
    );
    let point = LightSpec::Point { position: [1.0, 2.0, 3.0], intensity: [5.0; 3] };
    assert_eq!(Light::from(&point), Light::Point { position: Vec3::new(1.0, 2.0, 3.0), intensity: Vec3::splat(5.0) });
    let sphere = LightSpec::Sphere { center: [0.0; 3], radius: 0.5, radiance: [6.0; 3] };
    assert_eq!(Light::from(&sphere), Light::Sphere { center: Vec3::ZERO, radius: 0.5, radiance: Vec3::splat(6.0) });
    let diffuse = MaterialSpec::Diffuse { mesh: None, albedo: [0.1, 0.2, 0.3] };
    assert_eq!(Material::from(&diffuse), Material::Diffuse { albedo: Vec3::new(0.1, 0.2, 0.3) });
    let mr = MaterialSpec::MetallicRoughness {
        mesh: Some("a".into()),
        base_color: [0.5; 3],
        metallic: 1.0,
        roughness: 0.25,
    };
    assert_eq!(
        Material::from(&mr),
        Material::MetallicRoughness { base_color: Vec3::splat(0.5), metallic: 1.0, roughness: 0.25 }
    );
}

/// The job file at `rel` (from the repository root), parsed.
fn parse_file(rel: &str) -> JobSpec {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(rel);
    let text = std::fs::read_to_string(&path).unwrap();
    parse_spec(&text, rel).unwrap().0
}

/// The error of parsing the ik example with its clip changed by `edit`.
fn ik_error(edit: impl FnOnce(&mut serde_json::Value)) -> String {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/ik_reach/ik_reach.job.json");
    let mut job: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    edit(&mut job["clip"]);
    parse_spec(&job.to_string(), "job.json").unwrap_err().to_string()
}

#[test]
fn the_ik_example_parses_to_anims_ik_layer_with_every_setting() {
    let spec = parse_file("examples/ik_reach/ik_reach.job.json");
    let ClipSpec::Ik(ik) = &spec.clip else { panic!("{:?}", spec.clip) };
    assert!(ik.base.is_none());
    let layer = &ik.layer;
    assert_eq!(layer.solver, Some(anim::ik::Solver::TwoBone));
    assert_eq!((layer.tolerance, layer.max_residual), (Some(1e-5), Some(1e-4)));
    assert_eq!((layer.max_iterations, layer.passes, layer.angle_tolerance_deg), (None, None, None));
    assert_eq!(layer.goals.len(), 1);
    let g = &layer.goals[0];
    assert_eq!((g.name.as_deref(), g.effector.as_str(), g.root.as_str()), (Some("foot"), "ankle", "hip"));
    assert_eq!(g.pole.as_ref().and_then(|p| p.value.clone()), Some(vec![0.0, 0.0, 1.0]));
    let keys = g.target.keys.as_ref().unwrap();
    assert_eq!(keys.len(), 5);
    assert_eq!(keys[2].time, 1.0);
    // The golden case's job parses too.
    let golden = parse_file("golden/leg_ik/job.json");
    let ClipSpec::Ik(ik) = &golden.clip else { panic!("{:?}", golden.clip) };
    assert_eq!(ik.layer.goals[0].effector, "ankle");
}

#[test]
fn an_ik_clip_serialises_flat_as_the_job_file_has_it_and_reads_back_the_same() {
    let spec = parse_file("examples/ik_reach/ik_reach.job.json");
    let clip = serde_json::to_value(&spec.clip).unwrap();
    let keys: Vec<&str> = clip.as_object().unwrap().keys().map(String::as_str).collect();
    let mut want = vec![
        "kind",
        "base",
        "goals",
        "solver",
        "tolerance",
        "max_iterations",
        "passes",
        "angle_tolerance_deg",
        "max_residual",
        "max_angle_residual_deg",
    ];
    let mut keys = keys.clone();
    keys.sort_unstable();
    want.sort_unstable();
    assert_eq!(keys, want);
    let again: ClipSpec = serde_json::from_value(clip.clone()).unwrap();
    assert_eq!(serde_json::to_value(&again).unwrap(), clip);
}

#[test]
fn a_base_clip_and_every_layer_setting_are_read() {
    let clip: ClipSpec = serde_json::from_value(serde_json::json!({
        "kind": "ik",
        "base": {"kind": "keyframes", "channels": [{"joint": "knee", "keys": [{"time": 0, "value": -20}]}]},
        "goals": [{"effector": "ankle", "root": "hip", "target": {"value": [0, 0.2, 0]}}],
        "solver": "dls", "tolerance": 0.001, "max_iterations": 7, "passes": 2, "angle_tolerance_deg": 0.5,
        "max_residual": 0.01, "max_angle_residual_deg": 3
    }))
    .unwrap();
    let ClipSpec::Ik(ik) = clip else { panic!() };
    assert!(matches!(ik.base.as_deref(), Some(ClipSpec::Keyframes(k)) if k.channels.as_ref().unwrap().len() == 1));
    let l = &ik.layer;
    assert_eq!(l.solver, Some(anim::ik::Solver::Dls));
    assert_eq!((l.tolerance, l.max_iterations, l.passes), (Some(0.001), Some(7), Some(2)));
    assert_eq!((l.angle_tolerance_deg, l.max_residual, l.max_angle_residual_deg), (Some(0.5), Some(0.01), Some(3.0)));
    let null_base: ClipSpec = serde_json::from_value(serde_json::json!({
        "kind": "ik", "base": null, "goals": [{"effector": "ankle", "root": "hip", "target": {"value": [0, 0, 0]}}]
    }))
    .unwrap();
    assert!(matches!(null_base, ClipSpec::Ik(IkClipSpec { base: None, .. })));
}

#[test]
fn unknown_fields_of_an_ik_clip_are_refused_with_their_path() {
    let e = ik_error(|c| c["foo"] = 1.into());
    assert!(
        e.contains(
            "job.json: clip.foo: unknown field `foo`, expected one of `base`, `goals`, `solver`, `tolerance`, \
             `max_iterations`, `passes`, `angle_tolerance_deg`, `max_residual`, `max_angle_residual_deg`"
        ),
        "{e}"
    );
    let e = ik_error(|c| c["goals"][0]["bar"] = 1.into());
    assert!(e.contains("job.json: clip.goals[0].bar: unknown field `bar`, expected one of `name`, `effector`"), "{e}");
    let e = ik_error(|c| c["goals"][0]["target"]["baz"] = 1.into());
    assert!(e.contains("clip.goals[0].target.baz: unknown field `baz`"), "{e}");
    let e = ik_error(|c| c["base"] = serde_json::json!({"kind": "keyframes", "zzz": 1}));
    assert!(e.contains("clip.base.zzz: unknown field `zzz`, expected one of `path`, `loop`, `channels`"), "{e}");
}

#[test]
fn wrong_values_in_an_ik_clip_name_their_field() {
    let e = ik_error(|c| c["goals"][0]["target"]["keys"][1]["time"] = "x".into());
    assert!(e.contains("clip.goals[0].target.keys[1].time: invalid type: string \"x\", expected f64"), "{e}");
    let e = ik_error(|c| c["solver"] = "nope".into());
    assert!(e.contains("clip.solver: unknown variant `nope`"), "{e}");
    let e = ik_error(|c| {
        c.as_object_mut().unwrap().remove("goals");
    });
    assert!(e.contains("job.json: clip: missing field `goals`"), "{e}");
    let e = ik_error(|c| c["base"] = serde_json::json!({"kind": "nope"}));
    assert!(e.contains("clip.base.kind: unknown kind `nope`"), "{e}");
    let e = ik_error(|c| {
        c["base"] = serde_json::json!({"kind": "keyframes", "channels": [{"joint": "knee", "keys": [{"time": "x", "value": 0}]}]})
    });
    assert!(e.contains("clip.base.channels[0].keys[0].time: invalid type"), "{e}");
    let e = ik_error(|c| c["base"] = 3.into());
    assert!(e.contains("clip.base: must be an object with a `kind`"), "{e}");
}

#[test]
fn the_schema_describes_an_ik_clip_flat_and_closed() {
    let schema: serde_json::Value = serde_json::from_str(&json_schema()).unwrap();
    let variants = schema["$defs"]["ClipSpec"]["oneOf"].as_array().unwrap();
    let ik = variants.iter().find(|v| v["properties"]["kind"]["const"] == "ik").unwrap();
    let mut props: Vec<&str> = ik["properties"].as_object().unwrap().keys().map(String::as_str).collect();
    props.sort_unstable();
    assert_eq!(
        props,
        [
            "angle_tolerance_deg",
            "base",
            "goals",
            "kind",
            "max_angle_residual_deg",
            "max_iterations",
            "max_residual",
            "passes",
            "solver",
            "tolerance"
        ]
    );
    assert_eq!(ik["additionalProperties"], false);
    assert_eq!(ik["required"], serde_json::json!(["kind", "goals"]));
    assert_eq!(ik["properties"]["goals"]["items"]["$ref"], "#/$defs/GoalDesc");
}

#[test]
fn motion_thresholds_are_checked_by_field_and_null_turns_a_check_off() {
    let job = |checks: &str| {
        format!(r#"{{"version":1,"name":"m","rig":{{"path":"r.json"}},"frames":"1-2","checks":{checks}}}"#)
    };
    let bad = job(r#"{"foot_slide":-1,"floor":-0.5,"pop":0,"hover_seconds":-2,"jitter":-0.1,"contacts":[" "]}"#);
    let err = parse_spec(&bad, "job").err().map(|e| e.to_string()).unwrap_or_default();
    for field in [
        "checks.foot_slide",
        "checks.floor",
        "checks.pop",
        "checks.hover_seconds",
        "checks.jitter",
        "checks.contacts[0]",
    ] {
        assert!(err.contains(field), "{field} not named: {err}");
    }
    let (spec, _) = parse_spec(&job(r#"{"jitter":null,"contacts":["LeftFoot"]}"#), "job").unwrap();
    let c = &spec.checks;
    assert!(c.jitter.is_none() && c.contacts == ["LeftFoot"]);
    assert_eq!((c.foot_slide, c.floor, c.pop), (Some(DEFAULT_FOOT_SLIDE), Some(DEFAULT_FLOOR), Some(DEFAULT_POP)));
    assert!(json_schema().contains("foot_slide") && json_schema().contains("hover_seconds"));
}
