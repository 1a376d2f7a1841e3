//! Light sources prepared for sampling: next-event estimation and, for the lights with a
//! surface (rect and sphere lights), ray intersection and the density needed for multiple
//! importance sampling.
//!
//! Densities are per unit solid angle at the receiving point (pbrt-v4 §12.2). Point and
//! (zero-diameter) sun lights are delta lights: they can only be reached by next-event
//! estimation and need no MIS. A sun with a finite disk is sampled uniformly over its cone;
//! BSDF-sampled rays never "see" the sun (escaped rays only pick up the environment), so the
//! sun's contribution comes entirely from next-event estimation, which is unbiased on its own.
//! Sphere lights are sampled by the cone they subtend (see `sphere`).

use std::f32::consts::PI;

use glam::{Vec2, Vec3};
use obvhs::ray::Ray;

use crate::{Light, RenderError, geometry::Frame, sphere::SphereShape, warp::uniform_cone};

/// A [`Light`] with the quantities sampling needs precomputed.
#[derive(Debug, Clone, Copy)]
pub(crate) enum PreparedLight {
    /// Parallelogram `corner + s u + t v`, s, t in [0, 1].
    Rect {
        corner: Vec3,
        u: Vec3,
        v: Vec3,
        /// `u x v` (length = area) and `1 / |u x v|^2`.
        uxv: Vec3,
        inv_uxv2: f32,
        /// Unit emitting normal.
        n: Vec3,
        area: f32,
        radiance: Vec3,
    },
    Point {
        position: Vec3,
        intensity: Vec3,
    },
    Sun {
        /// Unit direction *toward* the sun, and a frame around it.
        frame: Frame,
        /// `1 - cos(theta_max)` of the half-angle of the disk; 0 for a delta sun.
        one_minus_cos_max: f32,
        /// Radiance of the disk, or irradiance for a delta sun.
        emission: Vec3,
    },
    Sphere {
        shape: SphereShape,
        radiance: Vec3,
    },
}

/// A light sample seen from a receiving point.
#[derive(Debug, Clone, Copy)]
pub(crate) struct LightSample {
    /// Unit direction from the receiver toward the light.
    pub(crate) wi: Vec3,
    /// Distance to the sampled point (infinite for the sun): the shadow ray's extent.
    pub(crate) dist: f32,
    /// Incident radiance divided by the density: `L_i / pdf` (for delta lights, the
    /// irradiance-like term that multiplies `f cos` directly).
    pub(crate) li_over_pdf: Vec3,
    /// Solid-angle density, for MIS; `None` for lights no BSDF ray can hit.
    pub(crate) mis_pdf: Option<f32>,
}

/// Validates and prepares every light.
pub(crate) fn prepare_lights(lights: &[Light]) -> Result<Vec<PreparedLight>, RenderError> {
    lights.iter().enumerate().map(|(index, l)| prepare(l, index)).collect()
}

fn prepare(light: &Light, index: usize) -> Result<PreparedLight, RenderError> {
    let bad = |reason: String| RenderError::InvalidLight { index, reason };
    let check_emission = |name: &str, e: Vec3| {
        if !e.is_finite() || e.min_element() < 0.0 {
            Err(bad(format!("{name} must be finite and non-negative, got {e}")))
        } else {
            Ok(())
        }
    };
    match *light {
        Light::Rect { center, u, v, radiance } => {
            check_emission("radiance", radiance)?;
            if !(center.is_finite() && u.is_finite() && v.is_finite()) {
                return Err(bad("rect light geometry is not finite".into()));
            }
            let uxv = u.cross(v);
            let area = uxv.length();
            if !(area > 0.0 && area.is_finite()) {
                return Err(bad(format!("rect light is degenerate (u = {u}, v = {v})")));
            }
            Ok(PreparedLight::Rect {
                corner: center - 0.5 * (u + v),
                u,
                v,
                uxv,
                inv_uxv2: 1.0 / (area * area),
                n: uxv / area,
                area,
                radiance,
            })
        }
        Light::Point { position, intensity } => {
            check_emission("intensity", intensity)?;
            if !position.is_finite() {
                return Err(bad("point light position is not finite".into()));
            }
            Ok(PreparedLight::Point { position, intensity })
        }
        Light::Sun { direction, irradiance, angular_diameter_deg } => {
            check_emission("irradiance", irradiance)?;
            let to_sun = (-direction).try_normalize().filter(|d| d.is_finite());
            let to_sun = to_sun.ok_or_else(|| bad(format!("sun direction is degenerate: {direction}")))?;
            if !(angular_diameter_deg.is_finite() && (0.0..180.0).contains(&angular_diameter_deg)) {
                return Err(bad(format!("sun angular_diameter_deg must be in [0, 180), got {angular_diameter_deg}")));
            }
            let theta_max = 0.5 * angular_diameter_deg.to_radians();
            // 1 - cos(theta) = 2 sin^2(theta / 2), without cancellation for tiny disks.
            let one_minus_cos_max = 2.0 * (0.5 * theta_max).sin().powi(2);
            // A uniform disk of radiance L subtending half-angle theta_max gives, on a surface
            // facing it, E = integral of L cos(theta) over the cone = L pi sin^2(theta_max),
            // so L = E / (pi sin^2(theta_max)).
            let sin2 = theta_max.sin().powi(2);
            let emission = if one_minus_cos_max > 0.0 && sin2 > 0.0 { irradiance / (PI * sin2) } else { irradiance };
            let one_minus_cos_max = if sin2 > 0.0 { one_minus_cos_max } else { 0.0 };
            Ok(PreparedLight::Sun { frame: Frame::from_normal(to_sun), one_minus_cos_max, emission })
        }
        Light::Sphere { center, radius, radiance } => {
            check_emission("radiance", radiance)?;
            if !center.is_finite() {
                return Err(bad(format!("sphere light center is not finite: {center}")));
            }
            // r^2 must stay a normal float for the cone and area densities.
            if !(radius.is_finite() && radius > 1e-18 && radius < 1e18) {
                return Err(bad(format!("sphere light radius must be > 0 and finite, got {radius}")));
            }
            Ok(PreparedLight::Sphere { shape: SphereShape { center, radius }, radiance })
        }
    }
}

impl PreparedLight {
    /// Samples the light as seen from `p`. `None` when it contributes nothing there (behind a
    /// one-sided rect, zero distance).
    pub(crate) fn sample(&self, p: Vec3, u: Vec2) -> Option<LightSample> {
        match *self {
            PreparedLight::Rect { corner, u: eu, v: ev, n, area, radiance, .. } => {
                // Uniform area sampling, density 1 / A per unit area, converted to solid angle
                // with dA = r^2 / |cos theta_l| dw (pbrt-v4 §4.2.3, §12.2.1):
                // pdf_w = r^2 / (|cos theta_l| A).
                let y = corner + u.x * eu + u.y * ev;
                let d = y - p;
                let dist2 = d.length_squared();
                if dist2 == 0.0 || !dist2.is_finite() {
                    return None;
                }
                let dist = dist2.sqrt();
                let wi = d / dist;
                let cos_l = -wi.dot(n);
                if cos_l <= 0.0 {
                    return None; // Receiver behind the emitting side.
                }
                let pdf = dist2 / (cos_l * area);
                Some(LightSample { wi, dist, li_over_pdf: radiance / pdf, mis_pdf: Some(pdf) })
            }
            PreparedLight::Point { position, intensity } => {
                // Delta light: L_i integrates to I / r^2 along the one direction.
                let d = position - p;
                let dist2 = d.length_squared();
                if dist2 == 0.0 || !dist2.is_finite() {
                    return None;
                }
                let dist = dist2.sqrt();
                Some(LightSample { wi: d / dist, dist, li_over_pdf: intensity / dist2, mis_pdf: None })
            }
            PreparedLight::Sun { frame, one_minus_cos_max, emission } => {
                if one_minus_cos_max == 0.0 {
                    let wi = frame.n;
                    return Some(LightSample { wi, dist: f32::INFINITY, li_over_pdf: emission, mis_pdf: None });
                }
                // Uniform over the cone: pdf = 1 / (2 pi (1 - cos theta_max)).
                let wi = frame.to_world(uniform_cone(u, one_minus_cos_max)).normalize();
                let inv_pdf = 2.0 * PI * one_minus_cos_max;
                Some(LightSample { wi, dist: f32::INFINITY, li_over_pdf: emission * inv_pdf, mis_pdf: None })
            }
            PreparedLight::Sphere { shape, radiance } => {
                let sp = shape.sample(p, u)?;
                if !sp.front {
                    return None; // The inside (back) of the surface: black.
                }
                Some(LightSample { wi: sp.wi, dist: sp.dist, li_over_pdf: radiance / sp.pdf, mis_pdf: Some(sp.pdf) })
            }
        }
    }

    /// Intersection of `ray` with a rect or sphere light: `(t, hit the emitting side)`.
    /// Other lights have no surface and never intersect.
    pub(crate) fn intersect(&self, ray: &Ray) -> Option<(f32, bool)> {
        if let PreparedLight::Sphere { shape, .. } = self {
            return shape.intersect(ray);
        }
        let PreparedLight::Rect { corner, u, v, uxv, inv_uxv2, n, .. } = *self else {
            return None;
        };
        let o = Vec3::from(ray.origin);
        let d = Vec3::from(ray.direction);
        let denom = d.dot(n);
        if denom == 0.0 {
            return None;
        }
        let t = (corner - o).dot(n) / denom;
        if !(t > ray.tmin && t < ray.tmax) {
            return None;
        }
        // Parallelogram coordinates of q = p - corner = s u + t v, by Cramer's rule in the
        // plane: s = ((q x v) . N) / |N|^2, t = ((u x q) . N) / |N|^2 with N = u x v.
        let q = o + t * d - corner;
        let s = q.cross(v).dot(uxv) * inv_uxv2;
        let r = u.cross(q).dot(uxv) * inv_uxv2;
        if (0.0..=1.0).contains(&s) && (0.0..=1.0).contains(&r) { Some((t, denom < 0.0)) } else { None }
    }

    /// Solid-angle density with which [`PreparedLight::sample`] from `origin` would pick
    /// the point at distance `t` along unit `wi` on this rect or sphere (see `sample`).
    pub(crate) fn pdf(&self, origin: Vec3, wi: Vec3, t: f32) -> f32 {
        match *self {
            PreparedLight::Rect { n, area, .. } => {
                let cos_l = (-wi.dot(n)).abs();
                if cos_l == 0.0 { 0.0 } else { t * t / (cos_l * area) }
            }
            PreparedLight::Sphere { shape, .. } => shape.pdf(origin, wi, t),
            _ => 0.0,
        }
    }

    /// True for rect and sphere lights, the lights with a surface: rays can hit them, so they
    /// are estimated with MIS and block shadow rays toward other lights.
    pub(crate) fn has_surface(&self) -> bool {
        matches!(self, PreparedLight::Rect { .. } | PreparedLight::Sphere { .. })
    }

    /// Emitted radiance of the emitting side of a rect or sphere.
    pub(crate) fn radiance(&self) -> Vec3 {
        match *self {
            PreparedLight::Rect { radiance, .. } | PreparedLight::Sphere { radiance, .. } => radiance,
            _ => Vec3::ZERO,
        }
    }

    /// Unit emitting normal of a rect, or the outward normal of a sphere at its surface point
    /// `p` (zero for other lights).
    pub(crate) fn normal_at(&self, p: Vec3) -> Vec3 {
        match *self {
            PreparedLight::Rect { n, .. } => n,
            PreparedLight::Sphere { shape, .. } => (p - shape.center).normalize_or_zero(),
            _ => Vec3::ZERO,
        }
    }
}

#[cfg(test)]
mod tests;
