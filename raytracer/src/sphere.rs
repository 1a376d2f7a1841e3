//! Geometry of spherical area lights: ray intersection and sampling of the sphere as seen
//! from a receiving point.
//!
//! From a point outside the sphere, the sphere covers the cone of directions of half-angle
//! `theta_max`, `sin(theta_max) = r / d` (`d` the distance to the centre). Directions are
//! sampled uniformly in that cone, density `1 / (2 pi (1 - cos theta_max))` per unit solid
//! angle (pbrt-v4 §6.2.4, `Sphere::Sample(const ShapeSampleContext &, Point2f)`; pbrt-v4
//! §A.5.4 `SampleUniformCone`). Unlike pbrt-v4, which turns the cone angle into the angle at
//! the centre and returns that point of the sphere, the direction itself is kept and the
//! distance to the sphere along it computed (as pbrt-v3 §14.2.2 does): the density of
//! directions is then exact in f32 even for a receiver a hair off a large sphere, where
//! the centre-angle formula loses digits at the rim. For a point inside (or on) the
//! sphere every direction hits it, so a point is sampled uniformly by area instead and its
//! density converted to solid angle (pbrt-v4 §6.2.4 and §6.1 `Sphere::Sample(Point2f)`).

use std::f32::consts::PI;

use glam::{Vec2, Vec3};
use obvhs::ray::Ray;

use crate::geometry::Frame;

/// Below `sin^2(1.5 degrees)` the cone is so narrow that `1 - cos(theta)` loses its digits to
/// cancellation; pbrt-v4 switches to the Taylor expansion `1 - cos x ~ sin^2 x / 2` there.
const SMALL_SIN2: f32 = 0.000_685_23;

/// A sphere seen as an emitter: its centre and radius.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct SphereShape {
    pub(crate) center: Vec3,
    pub(crate) radius: f32,
}

/// A point sampled on the sphere from a receiver.
#[derive(Debug, Clone, Copy)]
pub(crate) struct SpherePoint {
    /// Unit direction from the receiver to the point, and the distance to it.
    pub(crate) wi: Vec3,
    pub(crate) dist: f32,
    /// The outside (emitting side) of the surface faces the receiver.
    pub(crate) front: bool,
    /// Density of the sample per unit solid angle at the receiver.
    pub(crate) pdf: f32,
}

impl SphereShape {
    /// `(sin^2 theta_max, 1 - cos theta_max)` of the cone the sphere subtends from a point at
    /// squared distance `d2` from the centre (outside the sphere).
    fn cone(&self, d2: f32) -> (f32, f32) {
        let sin2_max = self.radius * self.radius / d2;
        let one_minus_cos = if sin2_max < SMALL_SIN2 { sin2_max / 2.0 } else { 1.0 - (1.0 - sin2_max).max(0.0).sqrt() };
        (sin2_max, one_minus_cos)
    }

    fn contains(&self, p: Vec3) -> bool {
        p.distance_squared(self.center) <= self.radius * self.radius
    }

    /// Samples a point of the sphere that the receiver at `p` sees (outside), or any point of
    /// the sphere (inside). `None` for a degenerate density.
    pub(crate) fn sample(&self, p: Vec3, u: Vec2) -> Option<SpherePoint> {
        let to_center = self.center - p;
        let d2 = to_center.length_squared();
        if self.contains(p) {
            // Uniform on the sphere: z = 1 - 2 u0, phi = 2 pi u1 (pbrt-v4 §A.5.3
            // `SampleUniformSphere`), area density 1 / (4 pi r^2), converted with
            // dA = dist^2 / |cos theta_l| dw.
            let z = 1.0 - 2.0 * u.x;
            let s = (1.0 - z * z).max(0.0).sqrt();
            let phi = 2.0 * PI * u.y;
            let n = Vec3::new(s * phi.cos(), s * phi.sin(), z);
            let y = self.center + self.radius * n;
            let d = y - p;
            let dist2 = d.length_squared();
            let dist = dist2.sqrt();
            let wi = d / dist;
            let cos_l = wi.dot(n);
            let pdf = dist2 / (cos_l.abs() * 4.0 * PI * self.radius * self.radius);
            return (pdf.is_finite() && pdf > 0.0).then_some(SpherePoint { wi, dist, front: cos_l < 0.0, pdf });
        }
        let (sin2_max, mut one_minus_cos_max) = self.cone(d2);
        // cos(theta) uniform in [cos(theta_max), 1].
        let mut cos_theta = 1.0 - u.x * one_minus_cos_max;
        let mut sin2_theta = 1.0 - cos_theta * cos_theta;
        if sin2_max < SMALL_SIN2 {
            sin2_theta = sin2_max * u.x;
            cos_theta = (1.0 - sin2_theta).sqrt();
            one_minus_cos_max = sin2_max / 2.0;
        }
        let sin_theta = sin2_theta.max(0.0).sqrt();
        let phi = 2.0 * PI * u.y;
        let d = d2.sqrt();
        let frame = Frame::from_normal(to_center / d);
        let wi = frame.to_world(Vec3::new(sin_theta * phi.cos(), sin_theta * phi.sin(), cos_theta)).normalize();
        // Nearer root of |p + t wi - c| = r with the angle theta between wi and c - p:
        // t = d cos(theta) - sqrt(r^2 - d^2 sin^2(theta)), rationalised to
        // (d^2 - r^2) / (d cos(theta) + sqrt(...)) so a receiver close to the surface keeps
        // its digits.
        let r2 = self.radius * self.radius;
        let dist = (d2 - r2) / (d * cos_theta + (r2 - d2 * sin2_theta).max(0.0).sqrt());
        let pdf = 1.0 / (2.0 * PI * one_minus_cos_max);
        (pdf.is_finite() && pdf > 0.0 && dist.is_finite() && dist > 0.0).then_some(SpherePoint {
            wi,
            dist,
            front: true,
            pdf,
        })
    }

    /// Solid-angle density with which [`SphereShape::sample`] from `origin` produces the
    /// direction `wi` that reaches the sphere at distance `t`.
    pub(crate) fn pdf(&self, origin: Vec3, wi: Vec3, t: f32) -> f32 {
        if self.contains(origin) {
            let n = (origin + t * wi - self.center) / self.radius;
            let cos_l = wi.dot(n).abs();
            let pdf = t * t / (cos_l * 4.0 * PI * self.radius * self.radius);
            return if pdf.is_finite() { pdf } else { 0.0 };
        }
        let (_, one_minus_cos_max) = self.cone(origin.distance_squared(self.center));
        1.0 / (2.0 * PI * one_minus_cos_max)
    }

    /// First intersection of `ray` (unit direction) in `(tmin, tmax)`: `(t, hit from
    /// outside)`.
    ///
    /// The quadratic is solved in the numerically careful form of Haines et al. 2019,
    /// "Precision Improvements for Ray/Sphere Intersection" (Ray Tracing Gems, ch. 7), also
    /// used by pbrt-v4 §6.8.2: the discriminant from the perpendicular distance
    /// `|f - (f.d) d|`, and the roots `q` and `c / q` without cancellation.
    pub(crate) fn intersect(&self, ray: &Ray) -> Option<(f32, bool)> {
        let o = Vec3::from(ray.origin);
        let d = Vec3::from(ray.direction);
        let f = o - self.center;
        let b = -f.dot(d);
        let r2 = self.radius * self.radius;
        let disc = r2 - (f + b * d).length_squared();
        if disc < 0.0 {
            return None;
        }
        let c = f.length_squared() - r2;
        let q = b + disc.sqrt().copysign(b);
        if q == 0.0 {
            return None;
        }
        let (t0, t1) = {
            let (a, b) = (c / q, q);
            if a <= b { (a, b) } else { (b, a) }
        };
        let t = if t0 > ray.tmin && t0 < ray.tmax {
            t0
        } else if t1 > ray.tmin && t1 < ray.tmax {
            t1
        } else {
            return None;
        };
        let n = o + t * d - self.center;
        Some((t, n.dot(d) < 0.0))
    }
}

#[cfg(test)]
mod tests;
