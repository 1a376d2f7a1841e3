//! The job's camera: a fixed one (look-at, automatic framing) or a camera of the glTF rig
//! that follows its node, each with an optional thin-lens depth of field.
//!
//! A glTF camera looks down its node's local -Z with +Y up (glTF 2.0 §3.10), with the
//! file's vertical field of view `yfov`; the image keeps the job's `width` x `height`, so an
//! `aspectRatio` that differs from it only widens or narrows the horizontal view (a warning
//! says so). `znear` / `zfar` are ignored: a path tracer has no depth range.
//!
//! Default focus distance (when `depth_of_field.focus_distance` is not given): the distance
//! from the camera to its look-at point (`to` for look_at; the clip's centre for auto), and
//! for a glTF camera the depth, along the view direction, of the centre of the clip's
//! bounding box (over the spec's frames) on each frame, at least 1e-3.

use anim::Rig;
use anim::camera::RigCamera;
use glam::{DAffine3, Vec3};
use raytracer::{Camera, DepthOfField};

use crate::error::{ErrorKind, JobError, Problem};
use crate::report::{CameraReport, DepthOfFieldReport};
use crate::spec::{CameraSpec, DepthOfFieldSpec};

/// Bounds of the rig over a set of frames, for camera framing and the ground height.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ClipBounds {
    /// Smallest corner, world space (rig units).
    pub min: Vec3,
    /// Largest corner, world space (rig units).
    pub max: Vec3,
}

impl ClipBounds {
    /// Centre of the box.
    pub(crate) fn center(&self) -> Vec3 {
        (self.min + self.max) * 0.5
    }
}

/// The pinhole camera of a look-at or automatic camera; `None` for a glTF camera, which its
/// node places on every frame (see [`crate::camera::CameraPlan`], which also adds the depth
/// of field). Automatic framing puts every corner of the clip's box (scaled by `margin`)
/// inside the frustum.
pub(crate) fn plan_camera(spec: &CameraSpec, bounds: &ClipBounds, aspect: f32) -> Option<Camera> {
    Some(match spec {
        CameraSpec::Gltf { .. } => return None,
        CameraSpec::LookAt { from, to, up, fov_y_deg, .. } => {
            Camera::look_at(Vec3::from(*from), Vec3::from(*to), Vec3::from(*up), *fov_y_deg)
        }
        CameraSpec::Auto { direction, fov_y_deg, margin, .. } => {
            // Camera basis: `d` points from the subject toward the camera.
            let d = Vec3::from(*direction).normalize();
            let up = if d.cross(Vec3::Y).length() < 1e-4 { Vec3::Z } else { Vec3::Y };
            let right = up.cross(d).normalize();
            let true_up = d.cross(right);
            let tan_y = (fov_y_deg.to_radians() * 0.5).min(1.5).tan();
            let tan_x = tan_y * aspect;
            // Every corner of the box (scaled by the margin about its centre) must project
            // inside the frustum: a corner at lateral offsets (x, y) and depth z toward the
            // camera needs a distance of at least z + |x| / tan_x and z + |y| / tan_y.
            let c = bounds.center();
            let half = (bounds.max - bounds.min) * 0.5 * *margin;
            let mut dist: f32 = 1e-3;
            for i in 0..8 {
                let corner = Vec3::new(
                    if i & 1 == 0 { -half.x } else { half.x },
                    if i & 2 == 0 { -half.y } else { half.y },
                    if i & 4 == 0 { -half.z } else { half.z },
                );
                let (x, y, z) = (corner.dot(right), corner.dot(true_up), corner.dot(d));
                dist = dist.max(z + x.abs() / tan_x).max(z + y.abs() / tan_y);
            }
            Camera::look_at(c + d * dist, c, up, *fov_y_deg)
        }
    })
}

/// The camera of a job, planned once before the first frame.
#[derive(Debug, Clone)]
pub(crate) enum CameraPlan {
    /// The same camera on every frame.
    Fixed(Camera),
    /// A glTF camera, placed by its node's world transform on each evaluated pose.
    Node {
        /// The glTF camera and the node that carries it.
        camera: RigCamera,
        /// Vertical field of view, degrees (the file's `yfov`).
        fov_y_deg: f32,
        /// The job's thin lens; `None` for a pinhole.
        depth_of_field: Option<DepthOfFieldSpec>,
        /// What an unset focus distance focuses on: the clip's centre.
        subject: Vec3,
    },
}

impl CameraPlan {
    /// Plans the camera of `spec` for `rig`, the clip's `bounds` and a `width x height`
    /// image. Returns the plan and warnings for the report.
    pub(crate) fn new(
        spec: &CameraSpec,
        rig: &Rig,
        bounds: &ClipBounds,
        width: u32,
        height: u32,
    ) -> Result<(CameraPlan, Vec<String>), JobError> {
        let aspect = width as f32 / height as f32;
        let dof = spec.depth_of_field().copied();
        let CameraSpec::Gltf { name, .. } = spec else {
            // Look-at and automatic cameras are fixed: `plan_camera` places them.
            let fixed = plan_camera(spec, bounds, aspect)
                .ok_or_else(|| JobError::field("render.camera", "this kind of camera cannot be placed"))?;
            let focus = (fixed.to - fixed.from).length();
            let camera = Camera { depth_of_field: dof.map(|d| lens(&d, focus)), ..fixed };
            return Ok((CameraPlan::Fixed(camera), Vec::new()));
        };
        if !matches!(rig.source, anim::RigSource::Gltf | anim::RigSource::Fbx | anim::RigSource::Usd) {
            let message = format!(
                "a gltf camera needs a .gltf, .glb, .fbx or USD rig, but rig '{}' is a {:?} rig without cameras",
                rig.name, rig.source
            );
            return Err(Problem::field("render.camera.name", message).kind(ErrorKind::Mismatch).into());
        }
        let input = |e: anim::Error| JobError::from(e.under("render.camera.name"));
        let camera = rig.camera(name).map_err(input)?;
        let (fov_y_deg, file_aspect) = camera.perspective().map_err(input)?;
        let mut warnings = Vec::new();
        if let Some(a) = file_aspect
            && (a - f64::from(aspect)).abs() > 1e-3 * a
        {
            warnings.push(format!(
                "camera {}: its aspectRatio {a:.4} differs from the image's {width}x{height} ({aspect:.4}); the image \
                 keeps the job's size and the camera's vertical field of view",
                camera.label()
            ));
        }
        let plan = CameraPlan::Node {
            camera: camera.clone(),
            fov_y_deg: fov_y_deg as f32,
            depth_of_field: dof,
            subject: bounds.center(),
        };
        Ok((plan, warnings))
    }

    /// Whether the camera can differ from frame to frame.
    pub(crate) fn moves(&self) -> bool {
        matches!(self, CameraPlan::Node { .. })
    }

    /// The camera for the pose whose world matrices (forward kinematics) are `world`.
    pub(crate) fn camera(&self, world: &[DAffine3]) -> Result<Camera, anim::Error> {
        match self {
            CameraPlan::Fixed(c) => Ok(*c),
            CameraPlan::Node { camera, fov_y_deg, depth_of_field, subject } => {
                let v = camera.view(world)?;
                let (eye, forward) = (v.eye.as_vec3(), v.forward.as_vec3());
                let focus = (*subject - eye).dot(forward).max(1e-3);
                Ok(Camera {
                    from: eye,
                    to: eye + forward,
                    up: v.up.as_vec3(),
                    fov_y_deg: *fov_y_deg,
                    depth_of_field: depth_of_field.map(|d| lens(&d, focus)),
                })
            }
        }
    }

    /// The glTF camera's label, for the report.
    pub(crate) fn gltf_name(&self) -> Option<String> {
        match self {
            CameraPlan::Fixed(_) => None,
            CameraPlan::Node { camera, .. } => Some(camera.name.clone().unwrap_or_else(|| camera.node.clone())),
        }
    }
}

/// The renderer's depth of field, with `default_focus` where the spec gives none.
fn lens(spec: &DepthOfFieldSpec, default_focus: f32) -> DepthOfField {
    DepthOfField {
        aperture_radius: spec.aperture_radius,
        focus_distance: spec.focus_distance.unwrap_or(default_focus.max(1e-3)),
    }
}

impl From<&Camera> for CameraReport {
    fn from(c: &Camera) -> Self {
        CameraReport {
            from: c.from.into(),
            to: c.to.into(),
            up: c.up.into(),
            fov_y_deg: c.fov_y_deg,
            depth_of_field: c
                .depth_of_field
                .map(|d| DepthOfFieldReport { aperture_radius: d.aperture_radius, focus_distance: d.focus_distance }),
            gltf_camera: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn auto_camera_fits_the_box_in_the_frustum() {
        let b = ClipBounds { min: Vec3::new(-1.0, 0.0, -1.0), max: Vec3::new(1.0, 2.0, 1.0) };
        let spec = CameraSpec::Auto { direction: [0.0, 0.0, 1.0], fov_y_deg: 60.0, margin: 1.0, depth_of_field: None };
        let cam = plan_camera(&spec, &b, 2.0).unwrap();
        assert_eq!(cam.to, Vec3::new(0.0, 1.0, 0.0));
        // The box's front face (z = 1, half height 1) fills the 60-degree view exactly:
        // distance 1 + 1 / tan(30 degrees); the width (aspect 2) is not the limit.
        let expected = 1.0 + 1.0 / 30f32.to_radians().tan();
        assert!((cam.from.z - expected).abs() < 1e-4, "{}", cam.from.z);
        // Every corner projects inside the frame.
        let view = (cam.to - cam.from).normalize();
        for i in 0..8 {
            let p = Vec3::new(
                if i & 1 == 0 { -1.0 } else { 1.0 },
                if i & 2 == 0 { 0.0 } else { 2.0 },
                if i & 4 == 0 { -1.0 } else { 1.0 },
            );
            let rel = p - cam.from;
            let depth = rel.dot(view);
            assert!((rel.y / depth).abs() <= 30f32.to_radians().tan() + 1e-5);
            assert!((rel.x / depth).abs() <= 2.0 * 30f32.to_radians().tan() + 1e-5);
        }
        // Straight down: up falls back to +Z.
        let spec = CameraSpec::Auto { direction: [0.0, 1.0, 0.0], fov_y_deg: 40.0, margin: 1.0, depth_of_field: None };
        let cam = plan_camera(&spec, &b, 1.0).unwrap();
        assert_eq!(cam.up, Vec3::Z);
    }

    fn bounds() -> ClipBounds {
        ClipBounds { min: Vec3::new(-1.0, 0.0, -1.0), max: Vec3::new(1.0, 2.0, 1.0) }
    }

    fn json_rig() -> Rig {
        let json = r#"{"version": 1, "name": "stick", "joints": [{"name": "root", "type": "fixed"}]}"#;
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("stick.rig.json");
        std::fs::write(&path, json).unwrap();
        anim::load_rig(&path).unwrap()
    }

    #[test]
    fn fixed_cameras_focus_on_their_look_at_point_by_default() {
        let rig = json_rig();
        let dof = Some(DepthOfFieldSpec { aperture_radius: 0.05, focus_distance: None });
        let spec = CameraSpec::LookAt {
            from: [0.0, 1.0, 6.0],
            to: [0.0, 1.0, 2.0],
            up: [0.0, 1.0, 0.0],
            fov_y_deg: 30.0,
            depth_of_field: dof,
        };
        let (plan, warnings) = CameraPlan::new(&spec, &rig, &bounds(), 64, 48).unwrap();
        assert!(warnings.is_empty() && !plan.moves());
        let cam = plan.camera(&[]).unwrap();
        assert_eq!(cam.depth_of_field, Some(DepthOfField { aperture_radius: 0.05, focus_distance: 4.0 }));
        let spec = CameraSpec::Auto {
            direction: [0.0, 0.0, 1.0],
            fov_y_deg: 40.0,
            margin: 1.0,
            depth_of_field: Some(DepthOfFieldSpec { aperture_radius: 0.1, focus_distance: Some(2.5) }),
        };
        let cam = CameraPlan::new(&spec, &rig, &bounds(), 64, 48).unwrap().0.camera(&[]).unwrap();
        assert_eq!(cam.depth_of_field.unwrap().focus_distance, 2.5);
        assert_eq!(cam.to, bounds().center());
    }

    #[test]
    fn a_gltf_camera_on_a_json_rig_names_the_field() {
        let spec = CameraSpec::Gltf { name: "Camera".into(), depth_of_field: None };
        let err = CameraPlan::new(&spec, &json_rig(), &bounds(), 64, 48).unwrap_err().to_string();
        assert!(err.contains("render.camera.name") && err.contains("stick"), "{err}");
    }
}
