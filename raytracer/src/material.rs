//! Materials and their BSDFs.
//!
//! Two materials: the two-sided Lambertian reflector, `f = albedo / pi` (pbrt-v4 §9.2
//! `DiffuseBxDF`), importance-sampled with cosine-weighted hemisphere directions, and glTF's
//! metallic-roughness model (`ggx`). [`Material::Pbr`] is the textured form of the latter:
//! at each hit [`resolve`] reads its textures into plain `MetallicRoughness` parameters plus
//! an emitted radiance and a tangent-space normal, which [`perturb_normal`] turns into the
//! shading normal (normal maps, glTF 2.0 §3.9.3).
//!
//! Shading normals: interpolated vertex normals bend the reflection lobe away from the
//! geometric normal. The lobe is built around the shading normal, but a direction on the far
//! side of the *geometric* surface would leak light through a surface that cannot transmit,
//! so such directions evaluate to zero and such samples end the path (the choice Veach 1997
//! §5.3 discusses; pbrt-v4 instead lets them through). This loses a little energy at
//! silhouettes of coarse meshes and keeps the estimator consistent.

use std::f32::consts::FRAC_1_PI;

use glam::{Vec2, Vec3, Vec4};

use crate::{
    Material, PbrMaterial, RenderError, TextureRef,
    geometry::Frame,
    ggx::Ggx,
    texture::{ColorSpace, Texture},
    warp::{cosine_hemisphere, cosine_hemisphere_pdf},
};

/// Checks every material parameter: albedo finite and in [0, 1] per channel; for
/// [`Material::Pbr`] also the emission, the normal scale and every texture reference.
pub(crate) fn validate_materials(materials: &[Material], textures: &[Texture]) -> Result<(), RenderError> {
    for (index, m) in materials.iter().enumerate() {
        match m {
            Material::Pbr(p) => validate_pbr(p, textures, index)?,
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

/// Checks that every mesh whose material reads a texture has the texture coordinate set
/// that texture uses.
pub(crate) fn check_texcoords(scene: &crate::Scene) -> Result<(), RenderError> {
    for (mesh_index, mesh) in scene.meshes.iter().enumerate() {
        let Some(Material::Pbr(p)) = scene.materials.get(mesh.material as usize) else { continue };
        let refs = [p.base_color_texture, p.metallic_roughness_texture, p.normal_texture, p.emissive_texture];
        for t in refs.into_iter().flatten() {
            let have = if t.texcoord == 0 { mesh.uvs.is_some() } else { mesh.uvs1.is_some() };
            if !have {
                return Err(RenderError::InvalidMesh {
                    mesh: mesh.name.clone(),
                    mesh_index,
                    reason: format!(
                        "material {} reads texture {} with texture coordinate set {}, which the mesh does not have",
                        mesh.material, t.texture, t.texcoord
                    ),
                });
            }
        }
    }
    Ok(())
}

/// Checks material `index`, a PBR material.
fn validate_pbr(p: &PbrMaterial, textures: &[Texture], index: usize) -> Result<(), RenderError> {
    let invalid = |reason: String| RenderError::InvalidMaterial { index, reason };
    if !p.base_color.is_finite() || p.base_color.min_element() < 0.0 || p.base_color.max_element() > 1.0 {
        return Err(invalid(format!("base_color must be in [0, 1], got {}", p.base_color)));
    }
    for (name, v) in [("metallic", p.metallic), ("roughness", p.roughness)] {
        if !(0.0..=1.0).contains(&v) {
            return Err(invalid(format!("{name} must be in [0, 1], got {v}")));
        }
    }
    if !p.emission.is_finite() || p.emission.min_element() < 0.0 {
        return Err(invalid(format!("emission must be finite and non-negative, got {}", p.emission)));
    }
    if !p.normal_scale.is_finite() {
        return Err(invalid(format!("normal_scale must be finite, got {}", p.normal_scale)));
    }
    for (name, t) in [
        ("base_color_texture", p.base_color_texture),
        ("metallic_roughness_texture", p.metallic_roughness_texture),
        ("normal_texture", p.normal_texture),
        ("emissive_texture", p.emissive_texture),
    ] {
        let Some(t) = t else { continue };
        if t.texture as usize >= textures.len() {
            return Err(invalid(format!(
                "{name} refers to texture {}, but the scene has {}",
                t.texture,
                textures.len()
            )));
        }
        if t.texcoord > 1 {
            return Err(invalid(format!("{name} uses texture coordinate set {}; only 0 and 1 exist", t.texcoord)));
        }
    }
    Ok(())
}

/// The albedo a material reports in the albedo AOV (for a resolved [`Material::Pbr`], the
/// textured base colour).
pub(crate) fn albedo(material: &Material) -> Vec3 {
    match material {
        Material::Diffuse { albedo } => *albedo,
        Material::MetallicRoughness { base_color, .. } => *base_color,
        Material::Pbr(p) => p.base_color,
    }
}

/// A material evaluated at one surface point: the BSDF parameters with the textures read, the
/// emitted radiance of the point (before the one-sidedness test), and the tangent-space
/// normal of the normal map, if any.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Resolved {
    /// `Diffuse` or `MetallicRoughness`, never `Pbr`.
    pub(crate) material: Material,
    pub(crate) emission: Vec3,
    /// Unit tangent-space normal (z away from the surface), from `normal_texture`.
    pub(crate) normal_ts: Option<Vec3>,
    /// Texture coordinate set of the normal map (its tangent frame comes from that set).
    pub(crate) normal_set: u8,
}

/// Reads the textures of `material` at the point whose texture coordinates `uv(set)` gives
/// (glTF 2.0 §3.9.2-§3.9.5; see [`PbrMaterial`]). A missing coordinate set reads `(0, 0)`.
pub(crate) fn resolve(material: &Material, textures: &[Texture], uv: impl Fn(u8) -> Option<Vec2>) -> Resolved {
    let Material::Pbr(p) = material else {
        return Resolved { material: *material, emission: Vec3::ZERO, normal_ts: None, normal_set: 0 };
    };
    let read = |t: TextureRef, space: ColorSpace| -> Vec4 {
        // Texture indices were checked by `validate_materials`.
        textures[t.texture as usize].sample(uv(t.texcoord).unwrap_or(Vec2::ZERO), space)
    };
    let mut base = p.base_color;
    if let Some(t) = p.base_color_texture {
        base *= read(t, ColorSpace::Srgb).truncate();
    }
    let (mut metallic, mut roughness) = (p.metallic, p.roughness);
    if let Some(t) = p.metallic_roughness_texture {
        // glTF 2.0 §3.9.2: roughness in G, metalness in B, both linear.
        let mr = read(t, ColorSpace::Linear);
        roughness *= mr.y;
        metallic *= mr.z;
    }
    let emission = emission_at(p, textures, &uv);
    let normal_ts = p.normal_texture.and_then(|t| {
        // glTF 2.0 §3.9.3: n = normalize((2 rgb - 1) * (scale, scale, 1)).
        let c = read(t, ColorSpace::Linear).truncate();
        let n = (2.0 * c - Vec3::ONE) * Vec3::new(p.normal_scale, p.normal_scale, 1.0);
        n.try_normalize().filter(|n| n.is_finite())
    });
    Resolved {
        material: Material::MetallicRoughness {
            base_color: base.clamp(Vec3::ZERO, Vec3::ONE),
            metallic: metallic.clamp(0.0, 1.0),
            roughness: roughness.clamp(0.0, 1.0),
        },
        emission,
        normal_ts,
        normal_set: p.normal_texture.map_or(0, |t| t.texcoord),
    }
}

/// Emitted radiance of `p` at the point whose texture coordinates `uv(set)` gives: the
/// emission factor times the sRGB-decoded emissive texture (glTF 2.0 §3.9.4).
pub(crate) fn emission_at(p: &PbrMaterial, textures: &[Texture], uv: impl Fn(u8) -> Option<Vec2>) -> Vec3 {
    match p.emissive_texture {
        Some(t) if p.emission != Vec3::ZERO => {
            p.emission
                * textures[t.texture as usize].sample(uv(t.texcoord).unwrap_or(Vec2::ZERO), ColorSpace::Srgb).truncate()
        }
        _ => p.emission,
    }
}

/// Bends the unit normal `n` by a tangent-space normal `ts` (glTF 2.0 §3.9.3).
///
/// The tangent frame comes from the triangle's texture-coordinate derivatives `dpdu`, `dpdv`
/// (pbrt-v4 §6.5.3): `T` is `dpdu` made orthogonal to `n`. glTF puts texture coordinate
/// `(0, 0)` at the top-left of the image and its normal maps have +Y "up" in the image, i.e.
/// toward decreasing `v`, so `B` is `-dpdv` made orthogonal to `n` and `T` (the cotangent
/// frame three.js uses, which also handles mirrored texture coordinates). glTF asks for
/// MikkTSpace tangents when a mesh has no TANGENT attribute; this per-triangle frame is the
/// accepted cheaper alternative (TANGENT attributes are not read): it is constant over a
/// triangle, so normal maps baked against smooth MikkTSpace tangents show faint facets.
/// Returns `None` when the frame is degenerate.
pub(crate) fn perturb_normal(n: Vec3, dpdu: Vec3, dpdv: Vec3, ts: Vec3) -> Option<Vec3> {
    let t = (dpdu - n * n.dot(dpdu)).try_normalize()?;
    let b = (-dpdv - n * n.dot(-dpdv) - t * t.dot(-dpdv)).try_normalize().unwrap_or_else(|| n.cross(t));
    (ts.x * t + ts.y * b + ts.z * n).try_normalize().filter(|v| v.is_finite())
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
            // Unresolved: the factors alone (the tracer resolves textures before this).
            Material::Pbr(p) => Bsdf::new(
                &Material::MetallicRoughness { base_color: p.base_color, metallic: p.metallic, roughness: p.roughness },
                wo,
                ns,
                ng,
            ),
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

    /// The reflectance.
    pub(crate) fn albedo(&self) -> Vec3 {
        self.albedo
    }

    /// The shading frame (`n` the shading normal).
    pub(crate) fn frame(&self) -> Frame {
        self.frame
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
mod tests;
