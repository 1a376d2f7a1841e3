//! Reading a glTF file's cameras (see [`crate::camera`] for what they mean).

use crate::camera::{Projection, RigCamera};
use crate::skeleton::Skeleton;

/// The cameras of the nodes that made it into the skeleton (`joint_of_node[node index]`),
/// in joint order.
pub(crate) fn read_cameras(
    doc: &gltf::Document,
    joint_of_node: &[Option<usize>],
    skeleton: &Skeleton,
) -> Vec<RigCamera> {
    let json = doc.as_json();
    let mut cameras: Vec<RigCamera> = doc
        .nodes()
        .filter_map(|node| {
            let joint = joint_of_node.get(node.index()).copied().flatten()?;
            // Validation has checked the index (a bad one fails `Gltf::from_slice`).
            let cam = json.cameras.get(node.camera()?.index())?;
            let projection = match cam.type_ {
                gltf::json::validation::Checked::Valid(gltf::json::camera::Type::Perspective) => {
                    match &cam.perspective {
                        Some(p) => Projection::Perspective {
                            yfov: f64::from(p.yfov),
                            aspect_ratio: p.aspect_ratio.map(f64::from),
                        },
                        None => Projection::Missing,
                    }
                }
                gltf::json::validation::Checked::Valid(gltf::json::camera::Type::Orthographic) => {
                    Projection::Orthographic
                }
                gltf::json::validation::Checked::Invalid => Projection::Missing,
            };
            Some(RigCamera { name: cam.name.clone(), node: skeleton.joint(joint).name.clone(), joint, projection })
        })
        .collect();
    cameras.sort_by_key(|c| c.joint);
    cameras
}

#[cfg(test)]
mod tests {
    use crate::import::gltf::load_gltf_bytes;
    use crate::rig::Rig;
    use glam::{DAffine3, DVec3};
    use std::path::Path;

    /// Two camera nodes under a root translated by (0, 1, 0): `Cam` at (0, 0, 5) looking
    /// down -Z, `Side` rotated +90 degrees about Y (its -Z becomes -X) and orthographic
    /// camera on a third node.
    const GLTF: &str = r#"{
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [
            {"name": "root", "translation": [0, 1, 0], "children": [1, 2, 3]},
            {"name": "CamNode", "camera": 0, "translation": [0, 0, 5]},
            {"name": "Side", "camera": 1, "translation": [3, 0, 0],
             "rotation": [0, 0.7071067811865476, 0, 0.7071067811865476]},
            {"name": "Ortho", "camera": 2}
        ],
        "cameras": [
            {"name": "Main", "type": "perspective", "perspective": {"yfov": 0.6, "aspectRatio": 1.5, "znear": 0.1}},
            {"type": "perspective", "perspective": {"yfov": 1.0, "znear": 0.1, "zfar": 100}},
            {"name": "Top", "type": "orthographic", "orthographic": {"xmag": 1, "ymag": 1, "znear": 0.1, "zfar": 10}}
        ]
    }"#;

    fn rig() -> Rig {
        load_gltf_bytes(GLTF.as_bytes(), None, Path::new("cams.gltf")).unwrap()
    }

    #[test]
    fn cameras_are_found_by_camera_or_node_name() {
        let rig = rig();
        assert_eq!(rig.cameras.len(), 3);
        let main = rig.camera("Main").unwrap();
        assert_eq!(main.node, "CamNode");
        assert_eq!(rig.camera("CamNode").unwrap(), main);
        let (fov, aspect) = main.perspective().unwrap();
        assert!((fov - 0.6f64.to_degrees()).abs() < 1e-5);
        assert!((aspect.unwrap() - 1.5).abs() < 1e-6);
        assert_eq!(rig.camera("Side").unwrap().perspective().unwrap().1, None);
        let err = rig.camera("Nope").unwrap_err().to_string();
        assert!(err.contains("no camera 'Nope'") && err.contains("'Main' (node 'CamNode')"), "{err}");
        assert!(err.contains("'Side'") && err.contains("'Top' (node 'Ortho')"), "{err}");
        let ortho = rig.camera("Top").unwrap().perspective().unwrap_err().to_string();
        assert_eq!(ortho, "camera 'Top' is orthographic; only perspective cameras are supported");
    }

    #[test]
    fn the_view_follows_the_node_transform() {
        let rig = rig();
        let clip = rig.default_clip();
        let mut pose = crate::Pose::rest(&rig.skeleton);
        clip.sample(&rig.skeleton, 0.0, &mut pose);
        let mut world = Vec::new();
        crate::forward_kinematics(&rig.skeleton, &pose.local, DAffine3::IDENTITY, &mut world);
        let v = rig.camera("Main").unwrap().view(&world).unwrap();
        assert!((v.eye - DVec3::new(0.0, 1.0, 5.0)).length() < 1e-12);
        assert!((v.forward - DVec3::NEG_Z).length() < 1e-12);
        assert!((v.up - DVec3::Y).length() < 1e-12);
        // +90 degrees about Y turns -Z into -X.
        let side = rig.camera("Side").unwrap().view(&world).unwrap();
        assert!((side.eye - DVec3::new(3.0, 1.0, 0.0)).length() < 1e-12);
        assert!((side.forward - DVec3::NEG_X).length() < 1e-6, "{}", side.forward);
    }

    #[test]
    fn missing_projections_and_bad_fields_are_errors() {
        let bad = GLTF.replace(r#""type": "orthographic", "orthographic""#, r#""type": "perspective", "orthographic""#);
        let rig = load_gltf_bytes(bad.as_bytes(), None, Path::new("cams.gltf")).unwrap();
        let err = rig.camera("Top").unwrap().perspective().unwrap_err().to_string();
        assert!(err.contains("camera 'Top'"), "{err}");
        let wide = GLTF.replace(r#""yfov": 0.6"#, r#""yfov": 4.0"#);
        let rig = load_gltf_bytes(wide.as_bytes(), None, Path::new("cams.gltf")).unwrap();
        let err = rig.camera("Main").unwrap().perspective().unwrap_err().to_string();
        assert!(err.contains("yfov"), "{err}");
    }
}
