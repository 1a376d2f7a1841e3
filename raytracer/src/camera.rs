//! Pinhole camera ray generation.
//!
//! The camera frame is built from `from`, `to` and `up` like `gluLookAt` (pbrt-v4 §3.10.5
//! `LookAt`): `forward = normalize(to - from)`, `right = normalize(forward x up)`,
//! `up' = right x forward`. In a right-handed, y-up world this puts image x along `right`
//! and image y (which grows downward: pixel (0, 0) is the top-left corner) along `-up'`.
//!
//! A pixel position `(px, py)` in raster space (continuous, `[0, width] x [0, height]`) maps
//! to the point on the image plane at distance 1 in front of the pinhole
//!
//! ```text
//! ndc = (2 px / width - 1, 1 - 2 py / height)
//! d   = forward + ndc.x * tan(fov_y / 2) * aspect * right + ndc.y * tan(fov_y / 2) * up'
//! ```
//!
//! with `aspect = width / height`, and the ray direction is `normalize(d)`. `fov_y_deg` is
//! therefore the full vertical field of view.

use glam::{Vec2, Vec3};

use crate::{Camera, RenderError};

/// A camera prepared for one image size.
#[derive(Debug, Clone, Copy)]
pub(crate) struct CameraRays {
    origin: Vec3,
    forward: Vec3,
    /// `right * tan(fov_y / 2) * aspect`.
    right: Vec3,
    /// `up' * tan(fov_y / 2)`.
    up: Vec3,
    inv_size: Vec2,
}

impl CameraRays {
    /// Prepares `camera` for a `width x height` image, rejecting degenerate cameras.
    pub(crate) fn new(camera: &Camera, width: u32, height: u32) -> Result<Self, RenderError> {
        let finite =
            camera.from.is_finite() && camera.to.is_finite() && camera.up.is_finite() && camera.fov_y_deg.is_finite();
        if !finite {
            return Err(RenderError::scene(format!("camera is not finite: {camera:?}")));
        }
        if !(camera.fov_y_deg > 0.0 && camera.fov_y_deg < 180.0) {
            return Err(RenderError::scene(format!("camera fov_y_deg must be in (0, 180), got {}", camera.fov_y_deg)));
        }
        let forward = (camera.to - camera.from).normalize_or_zero();
        if forward == Vec3::ZERO {
            return Err(RenderError::scene("camera `from` and `to` coincide"));
        }
        let right = forward.cross(camera.up).normalize_or_zero();
        if right == Vec3::ZERO {
            return Err(RenderError::scene("camera `up` is zero or parallel to the view direction"));
        }
        let true_up = right.cross(forward);
        let tan_half = (camera.fov_y_deg.to_radians() * 0.5).tan();
        let aspect = width as f32 / height as f32;
        Ok(Self {
            origin: camera.from,
            forward,
            right: right * (tan_half * aspect),
            up: true_up * tan_half,
            inv_size: Vec2::new(1.0 / width as f32, 1.0 / height as f32),
        })
    }

    /// The pinhole position.
    pub(crate) fn origin(&self) -> Vec3 {
        self.origin
    }

    /// Unit direction of the ray through raster position `raster` (pixel `(x, y)` covers
    /// `[x, x + 1) x [y, y + 1)`).
    pub(crate) fn direction(&self, raster: Vec2) -> Vec3 {
        let ndc_x = 2.0 * raster.x * self.inv_size.x - 1.0;
        let ndc_y = 1.0 - 2.0 * raster.y * self.inv_size.y;
        (self.forward + ndc_x * self.right + ndc_y * self.up).normalize()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn camera() -> Camera {
        Camera { from: Vec3::new(0.0, 0.0, 5.0), to: Vec3::ZERO, up: Vec3::Y, fov_y_deg: 90.0 }
    }

    #[test]
    fn centre_corners_and_handedness() {
        let c = CameraRays::new(&camera(), 200, 100).unwrap();
        let centre = c.direction(Vec2::new(100.0, 50.0));
        assert!((centre - Vec3::NEG_Z).length() < 1e-6);
        // Top-left raster corner: left (-x) and up (+y); aspect 2, tan(45 deg) = 1.
        let tl = c.direction(Vec2::ZERO);
        let expect = Vec3::new(-2.0, 1.0, -1.0).normalize();
        assert!((tl - expect).length() < 1e-6, "{tl}");
        // Image x to the right is world +x for a camera looking down -z.
        assert!(c.direction(Vec2::new(150.0, 50.0)).x > 0.0);
    }

    #[test]
    fn degenerate_cameras_are_rejected() {
        let bad = [
            Camera { to: camera().from, ..camera() },
            Camera { up: Vec3::Z, ..camera() },
            Camera { fov_y_deg: 0.0, ..camera() },
            Camera { fov_y_deg: 180.0, ..camera() },
            Camera { from: Vec3::NAN, ..camera() },
        ];
        for cam in bad {
            assert!(CameraRays::new(&cam, 4, 4).is_err(), "{cam:?}");
        }
    }
}
