//! The glTF 2.0 metallic-roughness BRDF: a Lambertian base under a GGX microfacet specular
//! layer, as in the glTF 2.0 specification, Appendix B ("BRDF Implementation"):
//!
//! ```text
//! specular = D(h) G2(wo, wi) / (4 |n.wo| |n.wi|)
//! dielectric = (1 - Fo) base / pi + Fd specular,     Fd = 0.04 + 0.96 (1 - |wo.h|)^5
//! metal      = Fm specular,                          Fm = base + (1 - base) (1 - |wo.h|)^5
//! f          = (1 - metallic) dielectric + metallic metal
//! ```
//!
//! with `alpha = roughness^2` and `Fo = 0.04 + 0.96 (1 - cos theta_o)^5` (a departure from
//! the appendix, which uses `Fd` for the base too and so gains energy at grazing angles), the GGX distribution `D` (Walter et al. 2007, "Microfacet
//! Models for Refraction through Rough Surfaces") and Smith's height-correlated masking-
//! shadowing `G2 = 1 / (1 + Lambda(wo) + Lambda(wi))` (Heitz 2014, "Understanding the
//! Masking-Shadowing Function in Microfacet-Based BRDFs", eq. 99).
//!
//! Sampling: with probability `p_spec = (1 + metallic) / 2` a microfacet normal is drawn from
//! the distribution of visible normals (Heitz 2018, "Sampling the GGX Distribution of Visible
//! Normals", JCGT 7(4)) and reflected, else a cosine-weighted direction; the density is the
//! mixture of both, so the estimator is unbiased for any `p_spec` and MIS with light sampling
//! uses that mixture density.
//!
//! Energy: the single-scattering microfacet model loses the light that would bounce more than
//! once between microfacets, so it reflects less than 1 even when nothing absorbs. For white
//! metal at normal incidence (`tests::directional_albedo_is_bounded`, checked against an
//! independent numerical integration) the directional albedo is 0.99 at roughness 0.3, 0.82
//! at 0.6 and `1 - ln 2 = 0.307` at roughness 1 (alpha = 1: `D = 1/pi`,
//! `G2 = 2 cos / (1 + cos)`); Kulla & Conty 2017 ("Revisiting Physically Based Shading at
//! Imageworks") show the same loss. No multiple-scattering compensation is applied yet (their
//! `E(mu)` tables would restore it); the loss is documented instead. It never gains energy.
//!
//! All vectors are in the shading frame (z = shading normal); `wo` points away from the
//! surface toward the viewer.

use std::f32::consts::{FRAC_1_PI, PI};

use glam::{Vec2, Vec3};

/// Smallest GGX `alpha`: below it the lobe is so narrow that f32 round-off in `D` dominates.
const MIN_ALPHA: f32 = 1e-3;

/// Parameters of one surface point.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Ggx {
    pub(crate) base: Vec3,
    pub(crate) metallic: f32,
    alpha: f32,
}

impl Ggx {
    pub(crate) fn new(base: Vec3, metallic: f32, roughness: f32) -> Self {
        Self { base, metallic, alpha: (roughness * roughness).max(MIN_ALPHA) }
    }

    fn p_spec(&self) -> f32 {
        0.5 * (1.0 + self.metallic)
    }

    /// GGX normal distribution `D(h)` for a unit half vector in the local frame.
    fn d(&self, h: Vec3) -> f32 {
        let a2 = self.alpha * self.alpha;
        let t = h.z * h.z * (a2 - 1.0) + 1.0;
        a2 / (PI * t * t)
    }

    /// Smith `Lambda(w)` for GGX: `(-1 + sqrt(1 + alpha^2 tan^2 theta)) / 2`.
    fn lambda(&self, w: Vec3) -> f32 {
        let z2 = w.z * w.z;
        if z2 <= 0.0 {
            return f32::INFINITY;
        }
        let tan2 = ((1.0 - z2) / z2).max(0.0);
        0.5 * (-1.0 + (1.0 + self.alpha * self.alpha * tan2).sqrt())
    }

    /// `f(wo, wi) cos(theta_i)` and the sampling density of `wi`; `None` when either
    /// direction is at or below the horizon.
    pub(crate) fn eval(&self, wo: Vec3, wi: Vec3) -> Option<(Vec3, f32)> {
        if wo.z <= 0.0 || wi.z <= 0.0 {
            return None;
        }
        let h = (wo + wi).try_normalize()?;
        let d = self.d(h);
        let g2 = 1.0 / (1.0 + self.lambda(wo) + self.lambda(wi));
        let g1 = 1.0 / (1.0 + self.lambda(wo));
        let voh = wo.dot(h).clamp(0.0, 1.0);
        let schlick = (1.0 - voh).powi(5);
        let fd = 0.04 + 0.96 * schlick;
        let fm = self.base + (Vec3::ONE - self.base) * schlick;
        // specular * cos_i = D G2 / (4 cos_o)
        let spec_cos = d * g2 / (4.0 * wo.z);
        // The base is weighted by `1 - F(cos theta_o)` on the macro normal instead of glTF's
        // `1 - F(wo.h)`: glTF's form reflects up to 8 % more than it receives at grazing
        // angles (measured, white base, roughness 0.5, theta_o = 80 deg); with the macro
        // normal the base gets only what the specular layer's Fresnel lets through, whose
        // own reflectance (masked) stays below `F(cos theta_o)`.
        let fd_o = 0.04 + 0.96 * (1.0 - wo.z).powi(5);
        let diffuse_cos = (1.0 - fd_o) * self.base * (FRAC_1_PI * wi.z);
        let m = self.metallic;
        let f_cos = (1.0 - m) * (diffuse_cos + Vec3::splat(fd * spec_cos)) + m * fm * spec_cos;
        // Visible-normal density reflected: D_v(h) / (4 wo.h) = G1(wo) D(h) / (4 wo.z).
        let pdf_spec = g1 * d / (4.0 * wo.z);
        let pdf = self.p_spec() * pdf_spec + (1.0 - self.p_spec()) * wi.z * FRAC_1_PI;
        (f_cos.is_finite() && pdf > 0.0 && pdf.is_finite()).then_some((f_cos, pdf))
    }

    /// Samples `wi` (see the module docs); `u` in `[0, 1)^2`.
    pub(crate) fn sample(&self, wo: Vec3, u: Vec2) -> Option<Vec3> {
        if wo.z <= 0.0 {
            return None;
        }
        let p = self.p_spec();
        let wi = if u.x < p {
            let h = self.sample_visible_normal(wo, Vec2::new(u.x / p, u.y));
            2.0 * wo.dot(h) * h - wo
        } else {
            crate::warp::cosine_hemisphere(Vec2::new(((u.x - p) / (1.0 - p)).min(0.999_999_9), u.y))
        };
        (wi.z > 0.0).then_some(wi)
    }

    /// Heitz 2018, listing 1: a normal of the visible-normal distribution for `wo`.
    fn sample_visible_normal(&self, wo: Vec3, u: Vec2) -> Vec3 {
        let a = self.alpha;
        let vh = Vec3::new(a * wo.x, a * wo.y, wo.z).normalize();
        let lensq = vh.x * vh.x + vh.y * vh.y;
        let t1 = if lensq > 0.0 { Vec3::new(-vh.y, vh.x, 0.0) / lensq.sqrt() } else { Vec3::X };
        let t2 = vh.cross(t1);
        let r = u.x.sqrt();
        let phi = 2.0 * PI * u.y;
        let p1 = r * phi.cos();
        let s = 0.5 * (1.0 + vh.z);
        let p2 = (1.0 - s) * (1.0 - p1 * p1).max(0.0).sqrt() + s * r * phi.sin();
        let nh = p1 * t1 + p2 * t2 + (1.0 - p1 * p1 - p2 * p2).max(0.0).sqrt() * vh;
        Vec3::new(a * nh.x, a * nh.y, nh.z.max(0.0)).normalize()
    }
}

#[cfg(test)]
mod tests;
