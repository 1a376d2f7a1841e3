//! Cameras attached to nodes of the rig's skeleton (read from glTF by `import::gltf::camera`).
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

/// The projection of a glTF camera, as the file gives it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Projection {
    /// `yfov` (radians, vertical) and the optional `aspectRatio` (width / height).
    Perspective {
        /// Vertical field of view in radians.
        yfov: f64,
        /// Width / height; None: the film's own aspect ratio is used.
        aspect_ratio: Option<f64>,
    },
    /// An orthographic camera: [`RigCamera::perspective`] rejects it, as only perspective cameras
    /// are supported.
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
    /// The projection the file gives.
    pub projection: Projection,
}

/// Where a camera is and where it looks, in world space.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraView {
    /// Camera position: the node's world translation.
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
                Err(Error::new(format!("camera '{label}' is orthographic; only perspective cameras are supported"))
                    .kind(crate::ErrorKind::Unsupported))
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
