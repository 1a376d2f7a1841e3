//! FBX cameras as rig cameras. ufbx converts each camera node's axes to the target camera
//! axes (`target_camera_axes` right-handed Y up: looking along the node's -Z with +Y up,
//! glTF's and kinetrace's convention) by a helper rotation it folds into the node, so a
//! camera looks the way [`RigCamera::view`] reads it. The field of view is ufbx's effective
//! vertical one (film gate, aperture mode and focal length resolved); aspect from
//! `aspect_ratio`.

use crate::camera::{Projection, RigCamera};

use super::skeleton::NodeTree;

/// Every camera attribute on a node of the tree.
pub(crate) fn read_cameras(scene: &ufbx::Scene, tree: &NodeTree) -> Vec<RigCamera> {
    let mut out = Vec::new();
    for (joint, &id) in tree.node_of_joint.iter().enumerate() {
        let Some(cam) = scene.nodes[id].camera.as_ref() else { continue };
        let projection = match cam.projection_mode {
            ufbx::ProjectionMode::Perspective => {
                let yfov = cam.field_of_view_deg.y.to_radians();
                let aspect = cam.aspect_ratio;
                if yfov.is_finite() && yfov > 0.0 {
                    Projection::Perspective {
                        yfov,
                        aspect_ratio: (aspect.is_finite() && aspect > 0.0).then_some(aspect),
                    }
                } else {
                    Projection::Missing
                }
            }
            ufbx::ProjectionMode::Orthographic => Projection::Orthographic,
        };
        let name = (!cam.element.name.is_empty()).then(|| cam.element.name.to_string());
        out.push(RigCamera { name, node: tree.skeleton.joint(joint).name.clone(), joint, projection });
    }
    out
}
