//! Camera ray generation: a pinhole, or a thin lens for depth of field.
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
//!
//! # Thin lens
//!
//! With a [`DepthOfField`](crate::DepthOfField) the camera is pbrt-v4's thin-lens
//! `PerspectiveCamera` (§5.2.3): the pinhole ray `from + t d` is followed to the plane of
//! focus, `t_f = focus_distance / (d . forward)`, giving the point `p_f` that every ray of
//! this raster position passes through; the ray then starts at a point of the lens disk,
//! `from + r (l.x right + l.y up')` with `l` a concentric-disk sample of the unit disk
//! (Shirley & Chiu 1997, `warp::concentric_disk`) and `r = aperture_radius`, and points at
//! `p_f`. Points on the plane of focus are therefore sharp. A point at depth `z` (along
//! `forward`) is seen through a disk of pinhole directions of radius
//! `r |1/z - 1/focus_distance|` on the image plane at distance 1, so its circle of
//! confusion has the diameter, in pixels,
//!
//! ```text
//! c = 2 r |1/z - 1/z_f| * height / (2 tan(fov_y / 2))
//! ```
//!
//! (the thin-lens formula `c = A |z - z_f| / z * f / (z_f - f)` in the limit of a focal
//! length `f` small against `z_f`, with `A = 2r` and the sensor scaled to the image plane).
//! An aperture radius of exactly 0 takes the pinhole path, bit for bit.

use glam::{Vec2, Vec3};

use crate::{Camera, RenderError, warp::concentric_disk};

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
    /// `(aperture radius * unit right, aperture radius * unit up', focus distance)` when the
    /// aperture is not zero.
    lens: Option<(Vec3, Vec3, f32)>,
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
        let lens = match camera.depth_of_field {
            None => None,
            Some(dof) => {
                let r = dof.aperture_radius;
                if !(r.is_finite() && r >= 0.0) {
                    return Err(RenderError::scene(format!(
                        "camera depth_of_field.aperture_radius must be finite and >= 0, got {r}"
                    )));
                }
                let f = dof.focus_distance;
                if !(f.is_finite() && f > 0.0) {
                    return Err(RenderError::scene(format!(
                        "camera depth_of_field.focus_distance must be finite and > 0, got {f}"
                    )));
                }
                (r > 0.0).then_some((right * r, true_up * r, f))
            }
        };
        let tan_half = (camera.fov_y_deg.to_radians() * 0.5).tan();
        let aspect = width as f32 / height as f32;
        Ok(Self {
            origin: camera.from,
            forward,
            right: right * (tan_half * aspect),
            up: true_up * tan_half,
            inv_size: Vec2::new(1.0 / width as f32, 1.0 / height as f32),
            lens,
        })
    }

    /// The pinhole position (the centre of the lens).
    pub(crate) fn origin(&self) -> Vec3 {
        self.origin
    }

    /// Unit direction of the pinhole ray (the ray through the lens centre) through raster
    /// position `raster` (pixel `(x, y)` covers `[x, x + 1) x [y, y + 1)`).
    pub(crate) fn direction(&self, raster: Vec2) -> Vec3 {
        let ndc_x = 2.0 * raster.x * self.inv_size.x - 1.0;
        let ndc_y = 1.0 - 2.0 * raster.y * self.inv_size.y;
        (self.forward + ndc_x * self.right + ndc_y * self.up).normalize()
    }

    /// True when rays start on a lens disk (depth of field), so [`Self::ray`] reads its lens
    /// sample; a pinhole ignores it.
    pub(crate) fn has_lens(&self) -> bool {
        self.lens.is_some()
    }

    /// The camera ray (origin, unit direction) through `raster` for the lens sample `u` in
    /// `[0, 1)^2` (ignored by a pinhole).
    pub(crate) fn ray(&self, raster: Vec2, u: Vec2) -> (Vec3, Vec3) {
        let d = self.direction(raster);
        let Some((lens_x, lens_y, focus)) = self.lens else { return (self.origin, d) };
        // pbrt-v4 §5.2.3: the point on the plane of focus, then aim at it from the lens.
        let p_focus = self.origin + d * (focus / d.dot(self.forward));
        let l = concentric_disk(u);
        let o = self.origin + l.x * lens_x + l.y * lens_y;
        (o, (p_focus - o).normalize())
    }
}

#[cfg(test)]
mod tests;
