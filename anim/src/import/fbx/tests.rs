//! The FBX importer on small ASCII FBX files written here: unit and axis conversion, skin
//! clusters, textures through the sandbox, and broken or hostile files.

use std::path::{Path, PathBuf};

use glam::{DAffine3, Vec3};

use super::*;
use crate::clip::Clip;
use crate::pose::Pose;
use crate::skinning::{SkinnedVertices, Skinning, skin};

/// An ASCII FBX 7.4: a triangle mesh "Tri" (vertices in file units) under a limb node "Bone"
/// that skins it (all weight `weight`), a material with a texture file `texture`, an animation
/// stack "Take 001" turning the bone 90 degrees about the file's up axis over one second.
fn ascii_fbx(up_axis: i32, unit_cm: f64, weight: f64, texture: &str, vertex_count: &str) -> String {
    // Y up: front +Z; Z up: front -Y (3ds Max's and Blender's), both right-handed.
    let (front, front_sign) = if up_axis == 1 { (2, 1) } else { (1, -1) };
    format!(
        r#"; FBX 7.4.0 project file
FBXHeaderExtension:  {{
	FBXHeaderVersion: 1003
	FBXVersion: 7400
}}
GlobalSettings:  {{
	Version: 1000
	Properties70:  {{
		P: "UpAxis", "int", "Integer", "",{up_axis}
		P: "UpAxisSign", "int", "Integer", "",1
		P: "FrontAxis", "int", "Integer", "",{front}
		P: "FrontAxisSign", "int", "Integer", "",{front_sign}
		P: "CoordAxis", "int", "Integer", "",0
		P: "CoordAxisSign", "int", "Integer", "",1
		P: "UnitScaleFactor", "double", "Number", "",{unit_cm}
		P: "TimeMode", "enum", "", "",6
	}}
}}
Objects:  {{
	Geometry: 1000, "Geometry::Tri", "Mesh" {{
		Vertices: *{vertex_count} {{
			a: 0,0,0,100,0,0,0,0,100
		}}
		PolygonVertexIndex: *3 {{
			a: 0,1,-3
		}}
	}}
	Model: 2000, "Model::Tri", "Mesh" {{
		Version: 232
	}}
	Model: 2100, "Model::Bone", "LimbNode" {{
		Version: 232
		Properties70:  {{
			P: "Lcl Translation", "Lcl Translation", "", "A",0,0,50
		}}
	}}
	NodeAttribute: 2200, "NodeAttribute::Bone", "LimbNode" {{
		TypeFlags: "Skeleton"
	}}
	Deformer: 5000, "Deformer::Skin", "Skin" {{
		Version: 101
	}}
	Deformer: 5100, "SubDeformer::Cluster", "Cluster" {{
		Version: 100
		Indexes: *3 {{
			a: 0,1,2
		}}
		Weights: *3 {{
			a: {weight},{weight},{weight}
		}}
		Transform: *16 {{
			a: 1,0,0,0,0,1,0,0,0,0,1,0,0,0,-50,1
		}}
		TransformLink: *16 {{
			a: 1,0,0,0,0,1,0,0,0,0,1,0,0,0,50,1
		}}
	}}
	Geometry: 7000, "Geometry::Lift", "Shape" {{
		Version: 100
		Indexes: *1 {{
			a: 2
		}}
		Vertices: *3 {{
			a: 0,0,50
		}}
		Normals: *3 {{
			a: 0,0,0
		}}
	}}
	Deformer: 7100, "Deformer::Blend", "BlendShape" {{
		Version: 100
	}}
	Deformer: 7200, "SubDeformer::Lift", "BlendShapeChannel" {{
		Version: 100
		DeformPercent: 25
		FullWeights: *1 {{
			a: 100
		}}
	}}
	NodeAttribute: 8000, "NodeAttribute::Cam", "Camera" {{
		TypeFlags: "Camera"
		Properties70:  {{
			P: "ApertureMode", "enum", "", "",2
			P: "FieldOfView", "FieldOfView", "", "A",40
		}}
	}}
	Model: 8100, "Model::Cam", "Camera" {{
		Version: 232
		Properties70:  {{
			P: "Lcl Translation", "Lcl Translation", "", "A",0,0,300
		}}
	}}
	Material: 3000, "Material::Mat", "" {{
		ShadingModel: "phong"
		Properties70:  {{
			P: "DiffuseColor", "Color", "", "A",0.5,0.25,1
		}}
	}}
	Texture: 4000, "Texture::Tex", "" {{
		FileName: "C:/Users/someone/{texture}"
		RelativeFilename: "{texture}"
	}}
	AnimationStack: 6000, "AnimStack::Take 001", "" {{
		Properties70:  {{
			P: "LocalStart", "KTime", "Time", "",0
			P: "LocalStop", "KTime", "Time", "",46186158000
			P: "ReferenceStart", "KTime", "Time", "",0
			P: "ReferenceStop", "KTime", "Time", "",46186158000
		}}
	}}
	AnimationLayer: 6100, "AnimLayer::BaseLayer", "" {{
	}}
	AnimationCurveNode: 6200, "AnimCurveNode::R", "" {{
		Properties70:  {{
			P: "d|X", "Number", "", "A",0
			P: "d|Y", "Number", "", "A",0
			P: "d|Z", "Number", "", "A",0
		}}
	}}
	AnimationCurve: 6300, "AnimCurve::", "" {{
		Default: 0
		KeyVer: 4009
		KeyTime: *2 {{
			a: 0,46186158000
		}}
		KeyValueFloat: *2 {{
			a: 0,90
		}}
		KeyAttrFlags: *1 {{
			a: 260
		}}
		KeyAttrDataFloat: *4 {{
			a: 0,0,0,0
		}}
		KeyAttrRefCount: *1 {{
			a: 2
		}}
	}}
}}
Connections:  {{
	C: "OO",2100,0
	C: "OO",2200,2100
	C: "OO",2000,2100
	C: "OO",1000,2000
	C: "OO",3000,2000
	C: "OO",5000,1000
	C: "OO",5100,5000
	C: "OO",2100,5100
	C: "OP",4000,3000, "DiffuseColor"
	C: "OO",7100,1000
	C: "OO",7200,7100
	C: "OO",7000,7200
	C: "OO",8100,0
	C: "OO",8000,8100
	C: "OO",6100,6000
	C: "OO",6200,6100
	C: "OP",6200,2100, "Lcl Rotation"
	C: "OP",6300,6200, "d|{axis}"
}}
"#,
        axis = if up_axis == 1 { "Y" } else { "Z" },
    )
}

fn folder(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("kinetrace-fbx-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("job")).unwrap();
    dir
}

fn load_text(dir: &Path, text: &str) -> crate::error::Result<Rig> {
    let path = dir.join("job/tri.fbx");
    std::fs::write(&path, text).unwrap();
    let sandbox = Sandbox::new(&dir.join("job"), &[]).unwrap();
    load_fbx_rig_in(&path, &sandbox)
}

fn skinned(rig: &Rig, clip: &Clip, t: f64) -> Vec<Vec3> {
    let mut pose = Pose::rest(&rig.skeleton);
    clip.sample(&rig.skeleton, t, &mut pose);
    let mut world = Vec::new();
    crate::forward_kinematics(&rig.skeleton, &pose.local, DAffine3::IDENTITY, &mut world);
    let mut out = SkinnedVertices::default();
    skin(&rig.meshes[0], &world, Skinning::Lbs, &[], &mut out);
    out.positions
}

fn assert_near(a: &[Vec3], b: &[Vec3]) {
    for (x, y) in a.iter().zip(b) {
        assert!((*x - *y).length() < 1e-5, "{a:?} vs {b:?}");
    }
}

#[test]
fn centimetres_and_z_up_become_metres_and_y_up_and_the_stack_turns_the_bone() {
    let dir = folder("units");
    // The same triangle, written Y-up and Z-up, in centimetres: vertex 2 is 1 m along the
    // file's Z, which is kinetrace's +Z in a Y-up file and its +Y (up) in a Z-up file.
    let y_up = load_text(&dir, &ascii_fbx(1, 1.0, 1.0, "tex.png", "9")).unwrap();
    let z_up = load_text(&dir, &ascii_fbx(2, 1.0, 1.0, "tex.png", "9")).unwrap();
    let rest_y = skinned(&y_up, &Clip::Rest, 0.0);
    let rest_z = skinned(&z_up, &Clip::Rest, 0.0);
    assert_near(&rest_y, &[Vec3::ZERO, Vec3::new(1.0, 0.0, 0.0), Vec3::new(0.0, 0.0, 1.0)]);
    assert_near(&rest_z, &[Vec3::ZERO, Vec3::new(1.0, 0.0, 0.0), Vec3::new(0.0, 1.0, 0.0)]);
    assert!(y_up.warnings[0].contains("1 unit = 0.01 m; converted to Y up, metres"), "{:?}", y_up.warnings);
    // The bone's rest translation: 50 cm along the file's up axis, in metres.
    let bone = y_up.skeleton.find("Bone").unwrap();
    assert!((y_up.skeleton.joint(bone).rest.translation - glam::DVec3::new(0.0, 0.0, 0.5)).length() < 1e-9);
    // "Take 001" turns the bone 90 degrees about the file's up axis in one second; the mesh
    // follows: the vertex on the up axis stays, the one on +X swings to -Z (Y up, right-handed).
    let take = z_up.animation("Take 001").unwrap();
    assert_near(&skinned(&z_up, &take.clip, 1.0), &[Vec3::ZERO, Vec3::new(0.0, 0.0, -1.0), Vec3::new(0.0, 1.0, 0.0)]);
    let (start, stop) = take.clip.time_range();
    assert!(start.abs() < 1e-9 && (stop - 1.0).abs() < 1e-9, "{start} {stop}");
    // Halfway: 45 degrees.
    let h = std::f32::consts::FRAC_1_SQRT_2;
    assert_near(&skinned(&z_up, &take.clip, 0.5), &[Vec3::ZERO, Vec3::new(h, 0.0, -h), Vec3::new(0.0, 1.0, 0.0)]);
}

#[test]
fn textures_are_read_only_inside_the_sandbox_and_a_missing_one_leaves_the_colour() {
    let dir = folder("textures");
    std::fs::write(dir.join("secret.png"), b"not even a png").unwrap();
    let rig = load_text(&dir, &ascii_fbx(1, 1.0, 1.0, "../secret.png", "9")).unwrap();
    let m = &rig.materials.materials[0];
    assert!(m.base_color_texture.is_none() && rig.materials.images.is_empty());
    assert_eq!(m.base_color_factor, [0.5, 0.25, 1.0, 1.0]);
    assert!(rig.warnings.iter().any(|w| w.contains("is not in the FBX's folder")), "{:?}", rig.warnings);
    // A texture in the folder is decoded.
    let img = image::RgbaImage::from_pixel(2, 2, image::Rgba([10, 20, 30, 255]));
    img.save(dir.join("job/tex.png")).unwrap();
    let rig = load_text(&dir, &ascii_fbx(1, 1.0, 1.0, "tex.png", "9")).unwrap();
    assert_eq!(rig.materials.images.len(), 1);
    assert_eq!(&rig.materials.images[0].rgba[..4], &[10, 20, 30, 255]);
    assert_eq!(rig.materials.materials[0].base_color_factor, [1.0; 4]);
    // What an upload may bring: the relative name, then the bare one; never one that leaves.
    let text = ascii_fbx(1, 1.0, 1.0, "maps/tex.png", "9");
    assert_eq!(external_texture_files(text.as_bytes()).unwrap(), ["maps/tex.png", "tex.png"]);
    let text = ascii_fbx(1, 1.0, 1.0, "../secret.png", "9");
    assert_eq!(external_texture_files(text.as_bytes()).unwrap(), ["secret.png"]);
}

#[test]
fn weights_are_checked_and_renormalised() {
    let dir = folder("weights");
    let rig = load_text(&dir, &ascii_fbx(1, 1.0, 0.5, "tex.png", "9")).unwrap();
    assert!(
        rig.warnings.iter().any(|w| w.contains("not summing to 1") && w.contains("renormalised")),
        "{:?}",
        rig.warnings
    );
    assert!((rig.meshes[0].influences.of(0).map(|(_, w)| w).sum::<f32>() - 1.0).abs() < 1e-6);
    let e = load_text(&dir, &ascii_fbx(1, 1.0, -1.0, "tex.png", "9")).unwrap_err();
    assert!(e.message.contains("weights must be finite and >= 0") && e.to_string().contains("tri.fbx"), "{e}");
}

#[test]
fn huge_counts_and_tiny_memory_budgets_are_errors_not_exhaustion() {
    let dir = folder("huge");
    // A declared count the data does not back is not trusted: the array is its values.
    let rig = load_text(&dir, &ascii_fbx(1, 1.0, 1.0, "tex.png", "2000000000")).unwrap();
    assert_eq!(rig.meshes[0].positions.len(), 3);
    // The budget limits ufbx's allocations.
    let text = ascii_fbx(1, 1.0, 1.0, "tex.png", "9");
    let e = scene::load_scene(text.as_bytes(), 4096).err().expect("an error");
    assert!(e.message.contains("not a readable FBX file") && e.message.to_lowercase().contains("memory"), "{e}");
    let path = dir.join("job/tri.fbx");
    std::fs::write(&path, &text).unwrap();
    let sandbox = Sandbox::new(&dir.join("job"), &[]).unwrap().with_max_bytes(text.len() as u64 + 100);
    let e = load_fbx_rig_in(&path, &sandbox).unwrap_err();
    assert!(e.message.to_lowercase().contains("memory"), "{e}");
}

#[test]
fn blend_shapes_become_morph_targets_and_cameras_keep_their_view() {
    let dir = folder("blend");
    let rig = load_text(&dir, &ascii_fbx(1, 1.0, 1.0, "tex.png", "9")).unwrap();
    let mesh = &rig.meshes[0];
    // One channel: vertex 2 lifted 50 cm along the file's Z (kinetrace's Z in a Y-up file),
    // at its DeformPercent of 25 %.
    assert_eq!(mesh.morph_targets.len(), 1);
    let lift = &mesh.morph_targets[0].positions;
    assert!((lift[2] - Vec3::new(0.0, 0.0, 0.5)).length() < 1e-6 && lift[0] == Vec3::ZERO, "{lift:?}");
    assert!((mesh.default_morph_weights[0] - 0.25).abs() < 1e-6, "{:?}", mesh.default_morph_weights);
    // An FBX camera looks along its node's +X; kinetrace's along -Z: ufbx turns the node so
    // the camera at the identity still looks along world +X, from 3 m up the file's Z.
    let cam = rig.camera("Cam").unwrap();
    let mut world = Vec::new();
    crate::forward_kinematics(&rig.skeleton, &rig.skeleton.rest_pose(), DAffine3::IDENTITY, &mut world);
    let view = cam.view(&world).unwrap();
    assert!((view.forward - glam::DVec3::X).length() < 1e-9, "{view:?}");
    assert!((view.up - glam::DVec3::Y).length() < 1e-9, "{view:?}");
    assert!((view.eye - glam::DVec3::new(0.0, 0.0, 3.0)).length() < 1e-9, "{view:?}");
    let (yfov_deg, _) = cam.perspective().unwrap();
    assert!((yfov_deg - 40.0).abs() < 1e-6, "{yfov_deg}");
}

#[test]
fn a_skin_deformer_asking_for_dual_quaternions_gets_them() {
    let dir = folder("dqs");
    let linear = load_text(&dir, &ascii_fbx(1, 1.0, 1.0, "tex.png", "9")).unwrap();
    assert_eq!(linear.meshes[0].skinning, None, "the default linear blend asks for nothing");
    for (kind, warned) in [("DualQuaternion", false), ("Blend", true)] {
        let text = ascii_fbx(1, 1.0, 1.0, "tex.png", "9").replacen(
            "\"Deformer::Skin\", \"Skin\" {\n\t\tVersion: 101",
            &format!("\"Deformer::Skin\", \"Skin\" {{\n\t\tVersion: 101\n\t\tSkinningType: \"{kind}\""),
            1,
        );
        assert!(text.contains("SkinningType"), "the skin deformer was not found in the test file");
        let rig = load_text(&dir, &text).unwrap();
        assert_eq!(rig.meshes[0].skinning, Some(Skinning::Dqs), "{kind}");
        assert_eq!(rig.warnings.iter().any(|w| w.contains("blends dual quaternion and linear")), warned, "{kind}");
    }
}

/// A channel with an in-between keyframe (`FullWeights: 50, 100`): vertex 2 reaches the
/// half shape (80 cm) at weight 0.5 and the full one (50 cm) at 1, linearly in between (the
/// FBX SDK's progressive morph).
#[test]
fn a_blend_channel_with_an_inbetween_keyframe_passes_through_it() {
    let dir = folder("inbetween");
    let text = ascii_fbx(1, 1.0, 1.0, "tex.png", "9")
        .replacen(
            "\tDeformer: 7100, \"Deformer::Blend\"",
            "\tGeometry: 7001, \"Geometry::LiftHalf\", \"Shape\" {\n\t\tVersion: 100\n\t\tIndexes: *1 {\n\t\t\ta: 2\n\t\t}\n\t\tVertices: *3 {\n\t\t\ta: 0,0,80\n\t\t}\n\t}\n\tDeformer: 7100, \"Deformer::Blend\"",
            1,
        )
        .replacen("FullWeights: *1 {\n\t\t\ta: 100\n\t\t}", "FullWeights: *2 {\n\t\t\ta: 50,100\n\t\t}", 1)
        .replacen("\tC: \"OO\",7000,7200\n", "\tC: \"OO\",7001,7200\n\tC: \"OO\",7000,7200\n", 1);
    assert_eq!(text.matches("7001").count(), 2, "the test file was not changed as meant");
    let rig = load_text(&dir, &text).unwrap();
    let target = &rig.meshes[0].morph_targets[0];
    assert_eq!(target.inbetweens.len(), 1, "{:?}", rig.warnings);
    assert!((target.inbetweens[0].weight - 0.5).abs() < 1e-6);
    let z = |w: f32| target.terms(w).iter().map(|(p, _, f)| p[2].z * f).sum::<f32>();
    for (w, want) in [(0.25, 0.4), (0.5, 0.8), (0.75, 0.65), (1.0, 0.5)] {
        assert!((z(w) - want).abs() < 1e-6, "weight {w}: {} (want {want})", z(w));
    }
    // ufbx reads the channel as two keyframes at 0.5 and 1.
    let scene = super::scene::load_scene(text.as_bytes(), 1 << 26).unwrap();
    let ch = &scene.blend_channels[0];
    assert_eq!(ch.keyframes.len(), 2);
    assert!((ch.keyframes[0].target_weight - 0.5).abs() < 1e-9 && (ch.keyframes[1].target_weight - 1.0).abs() < 1e-9);
}
