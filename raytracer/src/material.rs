//! Materials and their BSDFs.
//!
//! Two materials: the two-sided Lambertian reflector, `f = albedo / pi` (pbrt-v4 §9.2
//! `DiffuseBxDF`), importance-sampled with cosine-weighted hemisphere directions, and glTF's
//! metallic-roughness model (`ggx`).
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
    ggx::Ggx,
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
            Material::MetallicRoughness { base_color, metallic, roughness } => {
                let bad = |reason: String| RenderError::InvalidMaterial { index, reason };
                if !base_color.is_finite() || base_color.min_element() < 0.0 || base_color.max_element() > 1.0 {
                    return Err(bad(format!("base_color must be in [0, 1], got {base_color}")));
                }
                for (name, v) in [("metallic", metallic), ("roughness", roughness)] {
                    if !(0.0..=1.0).contains(v) {
                        return Err(bad(format!("{name} must be in [0, 1], got {v}")));
                    }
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
        Material::MetallicRoughness { base_color, .. } => *base_color,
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

/// The BSDF of a material at one surface point, in world space.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Bsdf {
    Diffuse(DiffuseBsdf),
    Ggx {
        ggx: Ggx,
        frame: Frame,
        ng: Vec3,
        /// Direction toward the viewer, in the shading frame.
        wo: Vec3,
    },
}

impl Bsdf {
    /// `wo` points toward the viewer; `ns`, `ng` are unit and on the viewer's side.
    pub(crate) fn new(material: &Material, wo: Vec3, ns: Vec3, ng: Vec3) -> Self {
        match *material {
            Material::Diffuse { albedo } => Bsdf::Diffuse(DiffuseBsdf::new(albedo, ns, ng)),
            Material::MetallicRoughness { base_color, metallic, roughness } => {
                let frame = Frame::from_normal(ns);
                let wo = Vec3::new(wo.dot(frame.t), wo.dot(frame.b), wo.dot(frame.n));
                Bsdf::Ggx { ggx: Ggx::new(base_color, metallic, roughness), frame, ng, wo }
            }
        }
    }

    /// `f(wo, wi) |cos theta_i|` and the density of sampling `wi`; `None` when `wi` is below
    /// the shading or the geometric hemisphere (see the module docs).
    pub(crate) fn eval(&self, wi: Vec3) -> Option<(Vec3, f32)> {
        match self {
            Bsdf::Diffuse(d) => d.eval(wi),
            Bsdf::Ggx { ggx, frame, ng, wo } => {
                if wi.dot(*ng) <= 0.0 {
                    return None;
                }
                let local = Vec3::new(wi.dot(frame.t), wi.dot(frame.b), wi.dot(frame.n));
                ggx.eval(*wo, local)
            }
        }
    }

    /// Samples an incoming direction; consumes exactly the two dimensions of `u`.
    pub(crate) fn sample(&self, u: Vec2) -> Option<BsdfSample> {
        match self {
            Bsdf::Diffuse(d) => d.sample(u),
            Bsdf::Ggx { ggx, frame, wo, .. } => {
                let local = ggx.sample(*wo, u)?;
                let wi = frame.to_world(local).normalize();
                let (f_cos, pdf) = self.eval(wi)?;
                Some(BsdfSample { wi, weight: f_cos / pdf, pdf })
            }
        }
    }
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
        let mr = |base_color: Vec3, metallic: f32, roughness: f32| Material::MetallicRoughness {
            base_color,
            metallic,
            roughness,
        };
        assert!(validate_materials(&[mr(Vec3::splat(0.5), 1.0, 0.0)]).is_ok());
        for (m, needle) in [
            (mr(Vec3::splat(1.5), 0.0, 0.5), "base_color"),
            (mr(Vec3::ONE, -0.1, 0.5), "metallic"),
            (mr(Vec3::ONE, 0.0, f32::NAN), "roughness"),
        ] {
            let err = validate_materials(&[m]).unwrap_err().to_string();
            assert!(err.contains(needle), "{err}");
        }
    }

    #[test]
    fn ggx_bsdf_sample_weight_is_eval_over_pdf_in_world_space() {
        let n = Vec3::new(0.3, 0.8, 0.2).normalize();
        let m = Material::MetallicRoughness { base_color: Vec3::new(0.8, 0.5, 0.2), metallic: 0.7, roughness: 0.4 };
        let wo = Vec3::new(-0.2, 0.9, 0.5).normalize();
        let bsdf = Bsdf::new(&m, wo, n, n);
        let mut count = 0;
        for i in 0..64 {
            let u = Vec2::new((i % 8) as f32 / 8.0 + 0.06, (i / 8) as f32 / 8.0 + 0.06);
            let Some(s) = bsdf.sample(u) else { continue };
            count += 1;
            assert!(s.wi.dot(n) > 0.0);
            let (f_cos, pdf) = bsdf.eval(s.wi).unwrap();
            assert!((pdf - s.pdf).abs() < 1e-4 * pdf.max(1.0));
            assert!((f_cos / pdf - s.weight).abs().max_element() < 1e-4);
        }
        assert!(count > 50);
        assert!(bsdf.eval(-n).is_none());
    }
}
