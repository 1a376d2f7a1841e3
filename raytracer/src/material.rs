//! Materials and their BSDFs.
//!
//! The only material is the two-sided Lambertian reflector, `f = albedo / pi` (pbrt-v4
//! §9.2 `DiffuseBxDF`), importance-sampled with cosine-weighted hemisphere directions.
//!
//! Shading normals: interpolated vertex normals bend the reflection lobe away from the
//! geometric normal. The lobe is built around the shading normal, but a direction on the far
//! side of the *geometric* surface would leak light through a surface that cannot transmit,
//! so such directions evaluate to zero and such samples end the path (the choice Veach 1997
//! §5.3 discusses; pbrt-v4 instead lets them through). This loses a little energy at
//! silhouettes of coarse meshes and keeps the estimator consistent.

use std::f32::consts::FRAC_1_PI;

use glam::{Vec2, Vec3};

use crate::{
    Material, RenderError,
    geometry::Frame,
    warp::{cosine_hemisphere, cosine_hemisphere_pdf},
};

/// Checks every material parameter: albedo finite and in [0, 1] per channel.
pub(crate) fn validate_materials(materials: &[Material]) -> Result<(), RenderError> {
    for (index, m) in materials.iter().enumerate() {
        match m {
            Material::Diffuse { albedo } => {
                if !albedo.is_finite() || albedo.min_element() < 0.0 || albedo.max_element() > 1.0 {
                    return Err(RenderError::InvalidMaterial {
                        index,
                        reason: format!("diffuse albedo must be in [0, 1], got {albedo}"),
                    });
                }
            }
        }
    }
    Ok(())
}

/// The albedo a material reports in the albedo AOV.
pub(crate) fn albedo(material: &Material) -> Vec3 {
    match material {
        Material::Diffuse { albedo } => *albedo,
    }
}

/// A BSDF sample: direction, weight `f cos / pdf` and density.
#[derive(Debug, Clone, Copy)]
pub(crate) struct BsdfSample {
    pub(crate) wi: Vec3,
    /// `f(wo, wi) |cos theta_i| / pdf(wi)`.
    pub(crate) weight: Vec3,
    /// Solid-angle density of `wi`.
    pub(crate) pdf: f32,
}

/// A Lambertian BSDF at one surface point.
#[derive(Debug, Clone, Copy)]
pub(crate) struct DiffuseBsdf {
    albedo: Vec3,
    /// Shading frame; `frame.n` is the shading normal on the side of the incoming ray.
    frame: Frame,
    /// Geometric normal on the side of the incoming ray.
    ng: Vec3,
}

impl DiffuseBsdf {
    /// `ns` and `ng` must be unit length and already on the side the ray arrived from.
    pub(crate) fn new(albedo: Vec3, ns: Vec3, ng: Vec3) -> Self {
        Self { albedo, frame: Frame::from_normal(ns), ng }
    }

    /// `f(wi) |cos theta_i|` and the sampling density of `wi`; `None` when `wi` is below the
    /// shading or geometric hemisphere.
    pub(crate) fn eval(&self, wi: Vec3) -> Option<(Vec3, f32)> {
        let cos_s = wi.dot(self.frame.n);
        if cos_s <= 0.0 || wi.dot(self.ng) <= 0.0 {
            return None;
        }
        Some((self.albedo * (FRAC_1_PI * cos_s), cosine_hemisphere_pdf(cos_s)))
    }

    /// Samples `wi` with density `cos(theta) / pi` around the shading normal (Malley's
    /// method). `f cos / pdf = (albedo / pi) cos / (cos / pi) = albedo` exactly, so with an
    /// albedo of one the path throughput stays exactly one (the white furnace relies on it).
    pub(crate) fn sample(&self, u: Vec2) -> Option<BsdfSample> {
        let local = cosine_hemisphere(u);
        let wi = self.frame.to_world(local).normalize();
        if local.z <= 0.0 || wi.dot(self.ng) <= 0.0 {
            return None;
        }
        Some(BsdfSample { wi, weight: self.albedo, pdf: cosine_hemisphere_pdf(local.z) })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eval_matches_sample() {
        let n = Vec3::new(0.2, 0.9, -0.1).normalize();
        let bsdf = DiffuseBsdf::new(Vec3::splat(0.5), n, n);
        for i in 0..64 {
            let u = Vec2::new((i % 8) as f32 / 8.0 + 0.06, (i / 8) as f32 / 8.0 + 0.06);
            let s = bsdf.sample(u).unwrap();
            let (f_cos, pdf) = bsdf.eval(s.wi).unwrap();
            assert!((pdf - s.pdf).abs() < 1e-3 * pdf.max(1.0), "{pdf} {}", s.pdf);
            assert!((f_cos / pdf - s.weight).abs().max_element() < 1e-3);
        }
        assert!(bsdf.eval(-n).is_none());
    }

    #[test]
    fn bad_albedo_is_rejected() {
        let ok = Material::Diffuse { albedo: Vec3::splat(0.5) };
        assert!(validate_materials(&[ok]).is_ok());
        for a in [Vec3::splat(1.5), Vec3::new(0.5, -0.1, 0.5), Vec3::new(f32::NAN, 0.0, 0.0)] {
            let err = validate_materials(&[ok, Material::Diffuse { albedo: a }]).unwrap_err();
            assert!(err.to_string().contains("material #1"), "{err}");
        }
    }
}
