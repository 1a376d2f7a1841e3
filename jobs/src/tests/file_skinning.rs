//! A mesh's skinning method as the rig file asks for it (USD's `skinningMethod`, an FBX skin
//! deformer's type) is the method the job renders it with, unless the job's
//! `skinning_by_mesh` names the mesh; the job's `skinning` covers the rest.

use anim::skinning::Skinning;

use crate::load::load_spec;
use crate::pipeline::mesh_skinning;
use crate::spec::parse_spec;

/// One triangle skinned to one joint, asking for `method` (none when `None`).
fn stage(method: Option<&str>) -> String {
    let method = method.map_or(String::new(), |m| format!("uniform token primvars:skel:skinningMethod = \"{m}\""));
    format!(
        r#"#usda 1.0
(
    defaultPrim = "Root"
    upAxis = "Y"
    metersPerUnit = 1
)
def SkelRoot "Root" (
    prepend apiSchemas = ["SkelBindingAPI"]
)
{{
    def Skeleton "Skel"
    {{
        uniform token[] joints = ["a"]
        uniform matrix4d[] bindTransforms = [( (1, 0, 0, 0), (0, 1, 0, 0), (0, 0, 1, 0), (0, 0, 0, 1) )]
    }}
    def Mesh "Tri" (
        prepend apiSchemas = ["SkelBindingAPI"]
    )
    {{
        int[] faceVertexCounts = [3]
        int[] faceVertexIndices = [0, 1, 2]
        point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]
        int[] primvars:skel:jointIndices = [0] (
            elementSize = 1
            interpolation = "constant"
        )
        float[] primvars:skel:jointWeights = [1] (
            elementSize = 1
            interpolation = "constant"
        )
        {method}
        rel skel:skeleton = </Root/Skel>
    }}
}}
"#
    )
}

fn methods(method: Option<&str>, job_extra: serde_json::Value) -> Vec<Option<Skinning>> {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("tri.usda"), stage(method)).unwrap();
    let mut job = serde_json::json!({
        "version": 1, "name": "tri", "rig": {"path": "tri.usda"}, "clip": {"kind": "rest"}, "frames": "0",
    });
    job.as_object_mut().unwrap().extend(job_extra.as_object().unwrap().clone());
    let (spec, _) = parse_spec(&job.to_string(), "tri.job.json").unwrap_or_else(|e| panic!("{e}"));
    let job = load_spec(spec, None, dir.path().to_path_buf()).unwrap_or_else(|e| panic!("{e}"));
    mesh_skinning(&job).unwrap()
}

#[test]
fn the_files_method_applies_unless_the_job_names_the_mesh() {
    assert_eq!(methods(None, serde_json::json!({"skinning": "dqs"})), [None], "the job's skinning covers it");
    assert_eq!(methods(Some("dualQuaternion"), serde_json::json!({})), [Some(Skinning::Dqs)]);
    assert_eq!(methods(Some("dualQuaternion"), serde_json::json!({"skinning": "lbs"})), [Some(Skinning::Dqs)]);
    assert_eq!(
        methods(Some("dualQuaternion"), serde_json::json!({"skinning_by_mesh": {"Tri": "lbs"}})),
        [Some(Skinning::Lbs)]
    );
    assert_eq!(methods(Some("classicLinear"), serde_json::json!({"skinning": "dqs"})), [None]);
}
