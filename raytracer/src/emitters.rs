//! Emissive mesh triangles as lights: every triangle whose material emits is collected when a
//! frame's tracer is set up, and next-event estimation samples one of them per surface vertex.
//!
//! * Selection by power: triangle `i` is picked with probability `P_i = w_i / sum w`, where
//!   `w_i = A_i * Y(mean emission) * sides` (`A_i` its area, `Y` Rec. 709 luminance, the mean
//!   over the emissive texture's texels times the emissive factor, `sides` 2 when the material
//!   is double-sided). This is pbrt-v4's power light sampler (§12.6.2) with the texture's mean
//!   standing in for the exact integral over the triangle; any positive weight for every
//!   triangle that can emit keeps the estimator unbiased, the weights only steer variance.
//!   Picking is a binary search in the cumulative distribution; the selecting sample is
//!   rescaled to `[0, 1)` inside the chosen bucket and reused for the point (pbrt-v4
//!   `SampleDiscrete`'s `uRemapped`), so a sample costs two dimensions.
//! * The point is uniform on the triangle (the square-to-triangle map of pbrt-v4
//!   `SampleUniformTriangle`, Heitz 2019 "A Low-Distortion Map Between Triangle and Square"):
//!   area density `1 / A_i`, converted to solid angle at the receiver with
//!   `dA = r^2 / |cos theta_l| dw` (pbrt-v4 §4.2.3): `pdf_w = P_i r^2 / (A_i |cos theta_l|)`.
//! * [`Emitters::pdf`] gives that same density for a BSDF-sampled ray that hits an emissive
//!   triangle, so the power heuristic sees the exact density of the other strategy.
//! * Sidedness: glTF materials are one-sided unless `doubleSided` (glTF 2.0 §3.9.5 on back-face
//!   culling); an emissive triangle emits from its front face only (counter-clockwise winding,
//!   normal `(v1 - v0) x (v2 - v0)`), from both when double-sided.

use glam::{Vec2, Vec3};

use crate::{
    Material, SceneAccel,
    material::emission_at,
    texture::{ColorSpace, Texture},
};

/// Rec. 709 / sRGB luminance weights.
fn luminance(c: Vec3) -> f32 {
    c.dot(Vec3::new(0.2126, 0.7152, 0.0722))
}

/// The emissive triangles of one frame's scene.
pub(crate) struct Emitters<'a> {
    accel: &'a SceneAccel,
    materials: &'a [Material],
    textures: &'a [Texture],
    /// Slots of the emissive triangles.
    slots: Vec<u32>,
    /// `cdf[i]`: probability of picking one of the first `i + 1` emitters; the last is 1.
    cdf: Vec<f32>,
    /// Per slot: `P_i / A_i`, the area density with which NEE picks a point on that triangle
    /// (0 for triangles that are not lights). Empty when there are no emitters.
    density: Vec<f32>,
}

/// A point on an emissive triangle seen from a receiver.
#[derive(Debug, Clone, Copy)]
pub(crate) struct EmitterSample {
    /// Unit direction from the receiver toward the point.
    pub(crate) wi: Vec3,
    pub(crate) dist: f32,
    /// Emitted radiance toward the receiver divided by the solid-angle density.
    pub(crate) li_over_pdf: Vec3,
    /// Solid-angle density (light selection included), for MIS.
    pub(crate) pdf: f32,
}

/// Emission of a material (`None` when it cannot emit) and whether it emits from both sides.
fn emissive(material: &Material) -> Option<(&crate::PbrMaterial, bool)> {
    match material {
        Material::Pbr(p) if p.emission != Vec3::ZERO => Some((p, p.double_sided)),
        _ => None,
    }
}

impl<'a> Emitters<'a> {
    /// Collects the emissive triangles. Materials and textures must have been validated.
    pub(crate) fn new(accel: &'a SceneAccel, materials: &'a [Material], textures: &'a [Texture]) -> Self {
        let mut out = Self { accel, materials, textures, slots: Vec::new(), cdf: Vec::new(), density: Vec::new() };
        // Mean luminance of each material's emission (0: not emissive).
        let mean: Vec<f32> = materials
            .iter()
            .map(|m| match emissive(m) {
                None => 0.0,
                Some((p, two)) => {
                    let tex = p
                        .emissive_texture
                        .map_or(Vec3::ONE, |t| textures[t.texture as usize].mean_rgb(ColorSpace::Srgb));
                    luminance(p.emission * tex) * if two { 2.0 } else { 1.0 }
                }
            })
            .collect();
        if mean.iter().all(|&m| m <= 0.0) {
            return out;
        }
        let mut weights = Vec::new();
        let mut areas = Vec::new();
        for slot in 0..accel.slot_count() as u32 {
            let m = mean[accel.slot_material(slot) as usize];
            if m <= 0.0 {
                continue;
            }
            let [a, b, c] = accel.slot_vertices(slot);
            let area = 0.5 * (b - a).cross(c - a).length();
            if !(area > 0.0 && area.is_finite()) {
                continue; // Degenerate: never hit, never sampled.
            }
            out.slots.push(slot);
            weights.push(f64::from(area) * f64::from(m));
            areas.push(area);
        }
        let total: f64 = weights.iter().sum();
        if out.slots.is_empty() || !(total > 0.0 && total.is_finite()) {
            out.slots.clear();
            return out;
        }
        out.density = vec![0.0; accel.slot_count()];
        let mut acc = 0.0f64;
        for (i, w) in weights.iter().enumerate() {
            acc += w;
            out.cdf.push((acc / total) as f32);
            out.density[out.slots[i] as usize] = ((w / total) / f64::from(areas[i])) as f32;
        }
        if let Some(last) = out.cdf.last_mut() {
            *last = 1.0;
        }
        out
    }

    /// True when the scene has emissive triangles (then NEE draws one 2-D sample for them).
    pub(crate) fn is_empty(&self) -> bool {
        self.slots.is_empty()
    }

    /// Samples a point on an emissive triangle as seen from `p`; `None` when the point does
    /// not emit toward `p` (its back face, grazing, zero distance).
    pub(crate) fn sample(&self, p: Vec3, u: Vec2) -> Option<EmitterSample> {
        let n = self.slots.len();
        if n == 0 {
            return None;
        }
        let i = self.cdf.partition_point(|&c| c <= u.x).min(n - 1);
        let lo = if i == 0 { 0.0 } else { self.cdf[i - 1] };
        let hi = self.cdf[i];
        let u0 = if hi > lo { ((u.x - lo) / (hi - lo)).clamp(0.0, 1.0 - f32::EPSILON / 2.0) } else { 0.5 };
        let slot = self.slots[i];
        let [a, b, c] = self.accel.slot_vertices(slot);
        // pbrt-v4 SampleUniformTriangle: barycentrics (b0, b1, 1 - b0 - b1) of v0, v1, v2.
        let (b0, b1) = if u0 < u.y {
            let b0 = u0 / 2.0;
            (b0, u.y - b0)
        } else {
            let b1 = u.y / 2.0;
            (u0 - b1, b1)
        };
        let bary = Vec2::new(b1, 1.0 - b0 - b1); // (u, v) with P = (1-u-v) v0 + u v1 + v v2.
        let y = b0 * a + b1 * b + bary.y * c;
        let d = y - p;
        let dist2 = d.length_squared();
        if !(dist2 > 0.0 && dist2.is_finite()) {
            return None;
        }
        let dist = dist2.sqrt();
        let wi = d / dist;
        let ng = (b - a).cross(c - a).normalize();
        let material = &self.materials[self.accel.slot_material(slot) as usize];
        let (pbr, two_sided) = emissive(material)?;
        let cos_l = -wi.dot(ng);
        if cos_l == 0.0 || (cos_l < 0.0 && !two_sided) {
            return None;
        }
        let pdf = self.density[slot as usize] * dist2 / cos_l.abs();
        if !(pdf > 0.0 && pdf.is_finite()) {
            return None;
        }
        let le = emission_at(pbr, self.textures, |set| self.accel.surface_uv(slot, set as usize, bary).map(|s| s.uv));
        Some(EmitterSample { wi, dist, li_over_pdf: le / pdf, pdf })
    }

    /// Solid-angle density with which [`Emitters::sample`] picks the point at distance `t`
    /// along unit `wi` on the triangle in `slot` with unit normal `ng` (either orientation).
    pub(crate) fn pdf(&self, slot: u32, wi: Vec3, t: f32, ng: Vec3) -> f32 {
        let Some(&density) = self.density.get(slot as usize) else { return 0.0 };
        let cos = wi.dot(ng).abs();
        if cos == 0.0 { 0.0 } else { density * t * t / cos }
    }
}

#[cfg(test)]
mod tests;
