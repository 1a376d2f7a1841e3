//! Cameras of a glTF file, attached to nodes of the rig's skeleton.
//!
//! glTF 2.0 §3.10 ("Cameras"): a camera is instantiated by a node's `camera` property and
//! looks along that node's local -Z axis with +Y up, the node's global transform placing it
//! in the world (scale is not part of the view: only the axes' directions are used). A
//! `perspective` camera has a vertical field of view `yfov` in radians and an optional
//! `aspectRatio`; `znear`/`zfar` bound the depth range of a rasteriser and mean nothing to a
//! path tracer. Every glTF node is a joint of the rig (see `gltf_rig`), so forward kinematics
//! gives the camera's node its world transform on every frame and an animated camera follows
//! its node.
//!
//! The camera JSON is read from `gltf-json` directly rather than through
//! `gltf::Camera::projection`, which unwraps the `perspective` / `orthographic` object that
//! the `type` names and panics when it is missing.

use glam::{DAffine3, DVec3};

use crate::error::{Error, Result};
use crate::rig::Rig;
use crate::skeleton::Skeleton;

/// The projection of a glTF camera, as the file gives it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Projection {
    /// `yfov` (radians, vertical) and the optional `aspectRatio` (width / height).
    Perspective {
        yfov: f64,
        aspect_ratio: Option<f64>,
    },
    Orthographic,
    /// The `type` names a projection whose object is missing.
    Missing,
}

/// A camera instantiated by a node of the skeleton.
#[derive(Debug, Clone, PartialEq)]
pub struct RigCamera {
    /// The camera's own `name`, if it has one.
    pub name: Option<String>,
    /// The name of its node (as a joint of the skeleton: unique).
    pub node: String,
    /// The node's joint index.
    pub joint: usize,
    pub projection: Projection,
}

/// Where a camera is and where it looks, in world space.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraView {
    pub eye: DVec3,
    /// Unit viewing direction: the node's -Z axis.
    pub forward: DVec3,
    /// Unit up hint: the node's +Y axis.
    pub up: DVec3,
}

impl RigCamera {
    /// The name jobs use for it: the camera's own name, else its node's.
    pub fn label(&self) -> String {
        match &self.name {
            Some(n) if n != &self.node => format!("'{n}' (node '{}')", self.node),
            _ => format!("'{}'", self.node),
        }
    }

    /// The vertical field of view in degrees and the file's aspect ratio, or an error for
    /// an orthographic camera or a field of view outside (0, 180) degrees.
    pub fn perspective(&self) -> Result<(f64, Option<f64>)> {
        let label = self.name.as_deref().unwrap_or(&self.node);
        match self.projection {
            Projection::Perspective { yfov, aspect_ratio } => {
                let deg = yfov.to_degrees();
                if !(deg.is_finite() && deg > 0.0 && deg < 180.0) {
                    return Err(Error::new(format!(
                        "camera '{label}': yfov must be between 0 and pi radians, got {yfov}"
                    )));
                }
                if let Some(a) = aspect_ratio
                    && !(a.is_finite() && a > 0.0)
                {
                    return Err(Error::new(format!("camera '{label}': aspectRatio must be > 0, got {a}")));
                }
                Ok((deg, aspect_ratio))
            }
            Projection::Orthographic => {
                Err(Error::new(format!("camera '{label}' is orthographic; only perspective cameras are supported")))
            }
            Projection::Missing => {
                Err(Error::new(format!("camera '{label}' has no object for the projection its `type` names")))
            }
        }
    }

    /// The camera's view for the skeleton's world matrices `world` (from forward kinematics).
    /// Errors when the node's transform collapses the view axes (zero scale).
    pub fn view(&self, world: &[DAffine3]) -> Result<CameraView> {
        let m = world
            .get(self.joint)
            .ok_or_else(|| Error::new(format!("camera {}: joint {} is not in the pose", self.label(), self.joint)))?;
        let eye = m.translation;
        let forward = m.transform_vector3(DVec3::NEG_Z).normalize_or_zero();
        let up = m.transform_vector3(DVec3::Y).normalize_or_zero();
        if !eye.is_finite() || forward == DVec3::ZERO || up == DVec3::ZERO || forward.cross(up).length() < 1e-9 {
            return Err(Error::new(format!("camera {}: its node's world transform is degenerate", self.label())));
        }
        Ok(CameraView { eye, forward, up })
    }
}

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

impl Rig {
    /// The camera named `name`: a camera's own name or the name of its node (its own name
    /// first). The error lists the rig's cameras.
    pub fn camera(&self, name: &str) -> Result<&RigCamera> {
        if let Some(c) = self.cameras.iter().find(|c| c.name.as_deref() == Some(name)) {
            return Ok(c);
        }
        if let Some(c) = self.cameras.iter().find(|c| c.node == name) {
            return Ok(c);
        }
        let names: Vec<String> = self.cameras.iter().map(RigCamera::label).collect();
        Err(Error::new(format!(
            "rig '{}' has no camera '{name}' (it has {})",
            self.name,
            if names.is_empty() { "none".to_string() } else { names.join(", ") }
        )))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gltf_rig::load_gltf_bytes;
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
