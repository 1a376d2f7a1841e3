//! The USD importer on small stages written here: what the glTF conversions of the
//! reference tests (`anim/tests/usd_reference.rs`) do not exercise.

use std::path::PathBuf;

use glam::{DAffine3, Vec3};

use crate::camera::Projection;
use crate::pose::Pose;
use crate::rig::Rig;
use crate::skinning::{SkinnedVertices, Skinning, skin};

fn write(name: &str, text: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("kinetrace-usd-unit-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

fn skinned(rig: &Rig, clip: Option<(&str, f64)>) -> Vec<Vec3> {
    let mut pose = Pose::rest(&rig.skeleton);
    if let Some((name, t)) = clip {
        rig.animation(name).unwrap().clip.sample(&rig.skeleton, t, &mut pose);
    }
    let mut world = Vec::new();
    crate::forward_kinematics(&rig.skeleton, &pose.local, DAffine3::IDENTITY, &mut world);
    let mut out = SkinnedVertices::default();
    let w = pose.morph_weights.first().map_or(&[][..], Vec::as_slice);
    skin(&rig.meshes[0], &world, Skinning::Lbs, w, &mut out);
    out.positions
}

/// One quad (a polygon of 4) bound to the second of two joints through a `skel:joints`
/// subset, constant interpolation, faceVarying `st`, a sparse blend shape, a camera.
const STAGE: &str = r#"#usda 1.0
(
    defaultPrim = "Root"
    upAxis = "Y"
    metersPerUnit = 1
    timeCodesPerSecond = 10
    startTimeCode = 100
    endTimeCode = 110
)
def SkelRoot "Root" (
    prepend apiSchemas = ["SkelBindingAPI"]
)
{
    rel skel:animationSource = </Root/Anim>
    def Skeleton "Skel"
    {
        uniform token[] joints = ["a", "a/b"]
        uniform matrix4d[] bindTransforms = [( (1, 0, 0, 0), (0, 1, 0, 0), (0, 0, 1, 0), (0, 0, 0, 1) ), ( (1, 0, 0, 0), (0, 1, 0, 0), (0, 0, 1, 0), (0, 1, 0, 1) )]
    }
    def SkelAnimation "Anim"
    {
        uniform token[] joints = ["a/b"]
        uniform token[] blendShapes = ["lift"]
        float3[] translations.timeSamples = { 100: [(0, 1, 0)], 110: [(2, 1, 0)] }
        quatf[] rotations = [(1, 0, 0, 0)]
        float[] blendShapeWeights.timeSamples = { 100: [0], 110: [1] }
    }
    def Mesh "Quad" (
        prepend apiSchemas = ["SkelBindingAPI"]
    )
    {
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        point3f[] points = [(0, 1, 0), (1, 1, 0), (1, 2, 0), (0, 2, 0)]
        texCoord2f[] primvars:st = [(0, 0), (1, 0), (1, 1), (0, 1)] (
            interpolation = "faceVarying"
        )
        int[] primvars:skel:jointIndices = [0] (
            elementSize = 1
            interpolation = "constant"
        )
        float[] primvars:skel:jointWeights = [1] (
            elementSize = 1
            interpolation = "constant"
        )
        uniform token[] skel:joints = ["a/b"]
        uniform token[] skel:blendShapes = ["lift"]
        rel skel:blendShapeTargets = </Root/Quad/Lift>
        rel skel:skeleton = </Root/Skel>
        def BlendShape "Lift"
        {
            uniform vector3f[] offsets = [(0, 0, 3)]
            uniform int[] pointIndices = [2]
        }
    }
    def Camera "Cam"
    {
        float focalLength = 50
        float horizontalAperture = 36
        float verticalAperture = 24
        double3 xformOp:translate = (0, 1, 10)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }
}
"#;

#[test]
fn subsets_constant_influences_face_varying_blend_shapes_and_time_codes() {
    let rig = super::load_usd_rig(&write("stage.usda", STAGE)).unwrap_or_else(|e| panic!("{e}"));
    let mesh = &rig.meshes[0];
    // faceVarying st: four corners, four distinct vertices, fanned into two triangles.
    assert_eq!((mesh.positions.len(), mesh.indices.len()), (4, 2));
    assert_eq!(mesh.texcoords[0].as_ref().unwrap()[2], glam::Vec2::new(1.0, 0.0), "t flipped to glTF's v");
    // Every vertex follows joint 'b' (kinetrace joint 2: 0 is the Skeleton prim).
    assert_eq!(mesh.joints, [2]);
    assert_eq!(skinned(&rig, None), mesh.positions);
    // Clip time 0.5 s is time code 105: b moved by +1 in x, the shape half on.
    let at = skinned(&rig, Some(("Anim", 0.5)));
    assert!((at[0] - Vec3::new(1.0, 1.0, 0.0)).length() < 1e-6, "{}", at[0]);
    assert!((at[2] - Vec3::new(2.0, 2.0, 1.5)).length() < 1e-6, "{}", at[2]);
    assert_eq!(rig.animation("Anim").unwrap().clip.time_range(), (0.0, 1.0));
    // The camera: a root joint at its transform, 2 atan(12 / 50) vertical.
    let cam = rig.camera("Cam").unwrap();
    let Projection::Perspective { yfov, aspect_ratio } = cam.projection else { panic!("{:?}", cam.projection) };
    assert!((yfov - 2.0 * (12.0f64 / 50.0).atan()).abs() < 1e-9 && aspect_ratio == Some(1.5));
    assert_eq!(rig.skeleton.joint(cam.joint).rest.translation, glam::DVec3::new(0.0, 1.0, 10.0));
}

#[test]
fn broken_skeletons_and_weights_are_refused_with_the_reason() {
    for (what, from, to) in [
        ("sum to 0.5, not 1", "float[] primvars:skel:jointWeights = [1]", "float[] primvars:skel:jointWeights = [0.5]"),
        (
            "listed before its parent",
            r#"["a", "a/b"]
        uniform matrix4d[]"#,
            r#"["a/b", "a"]
        uniform matrix4d[]"#,
        ),
        ("uses joint index 3", "int[] primvars:skel:jointIndices = [0]", "int[] primvars:skel:jointIndices = [3]"),
        (
            "not a joint of the Skeleton",
            r#"uniform token[] skel:joints = ["a/b"]"#,
            r#"uniform token[] skel:joints = ["a/c"]"#,
        ),
        ("faceVertexIndices[2] is 9", "[0, 1, 2, 3]", "[0, 1, 9, 3]"),
    ] {
        let text = STAGE.replacen(from, to, 1);
        assert_ne!(text, STAGE, "{what}: the stage was not changed");
        let path = write("broken.usda", &text);
        let e = super::load_usd_rig(&path).unwrap_err().to_string();
        assert!(e.contains(what) && e.contains("broken.usda"), "{what}: {e}");
    }
}

#[test]
fn content_decides_the_encoding() {
    assert_eq!(super::UsdEncoding::sniff(b"#usda 1.0\n"), Some(super::UsdEncoding::Usda));
    assert_eq!(super::UsdEncoding::sniff(b"PXR-USDC\0\x08"), Some(super::UsdEncoding::Usdc));
    assert_eq!(super::UsdEncoding::sniff(b"glTF"), None);
    // A text layer named .glb is recognised as USD by its content, and told to be renamed
    // (openusd picks the layer reader by extension); a crate file named .usd is read.
    let e = crate::load_rig(&write("looks_like.glb", STAGE)).unwrap_err().to_string();
    assert!(e.contains("holds USD (usda) but is named '.glb'"), "{e}");
    let e = crate::load_rig(&write("not_usd.usdc", "plain text")).unwrap_err().to_string();
    assert!(e.contains("is not a USD file"), "{e}");
}

#[test]
fn usd_skinning_method_dual_quaternion_is_the_meshs_method() {
    let plain = super::load_usd_rig(&write("linear.usda", STAGE)).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(plain.meshes[0].skinning, None);
    let anchor = "uniform token[] skel:joints = [\"a/b\"]";
    assert!(STAGE.contains(anchor));
    for (method, want, warned) in [
        ("dualQuaternion", Some(crate::skinning::Skinning::Dqs), false),
        ("classicLinear", None, false),
        ("spline", None, true),
    ] {
        let text = STAGE.replacen(
            anchor,
            &format!("uniform token primvars:skel:skinningMethod = \"{method}\"\n        {anchor}"),
            1,
        );
        let rig = super::load_usd_rig(&write(&format!("{method}.usda"), &text)).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(rig.meshes[0].skinning, want, "{method}");
        assert_eq!(
            rig.warnings.iter().any(|w| w.contains("is not a UsdSkel method")),
            warned,
            "{method}: {:?}",
            rig.warnings
        );
    }
}

/// A prim name holding a path delimiter made openusd take the prim for its own parent and
/// overflow the stack (an abort); the text layer is refused first, naming the line.
#[test]
fn a_text_layer_with_a_prim_name_that_is_not_an_identifier_is_refused() {
    let text = STAGE.replace("\"Root\"", "\"Ro}ot\"").replace("</Root/", "</Ro}ot/");
    assert_ne!(text, STAGE);
    let e = crate::load_rig(&write("bad_name.usda", &text)).unwrap_err().to_string();
    assert!(e.contains("bad_name.usda") && e.contains("prim name 'Ro}ot' (line 10)"), "{e}");
}
