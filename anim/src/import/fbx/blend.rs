//! FBX blend shapes (blend deformers with channels) as kinetrace's morph targets: one target
//! per channel. The channel's full-weight shape (`target_shape`, its keyframe at 100 %) is
//! the target; its other keyframes (`FullWeights` below 100 %) are in-between shapes at
//! their weights, blended as [`MorphTarget::terms`] says (the FBX SDK's progressive
//! morph: linear between the two keyframes around the weight). Offsets per control point are
//! copied to each rig vertex. A channel's `DeformPercent` (ufbx: `weight`, 0..1) is the
//! default weight; animated weights come with the clips (`anim`).

use glam::Vec3;

use crate::error::{Error, Result};
use crate::mesh::{Inbetween, MorphTarget};

/// Offsets of one shape per control point of the mesh.
struct Shape {
    /// Position offset per control point.
    offsets: Vec<Vec3>,
    /// Normal offset per control point, when the shape has any.
    normal_offsets: Option<Vec<Vec3>>,
}

impl Shape {
    fn positions_for(&self, control_point: &[u32]) -> Vec<Vec3> {
        control_point.iter().map(|&c| self.offsets[c as usize]).collect()
    }

    fn normals_for(&self, control_point: &[u32]) -> Option<Vec<Vec3>> {
        self.normal_offsets.as_ref().map(|n| control_point.iter().map(|&c| n[c as usize]).collect())
    }
}

/// One blend channel of a mesh.
pub(crate) struct Channel {
    /// The channel's `typed_id`, for the animation importer.
    pub(crate) channel: usize,
    /// Its weight without animation.
    pub(crate) default_weight: f32,
    /// The full-weight shape.
    full: Shape,
    /// The in-between shapes with their weights, sorted.
    inbetweens: Vec<(f32, Shape)>,
}

impl Channel {
    /// The morph target for a part whose rig vertices come from `control_point`.
    pub(crate) fn target_for(&self, control_point: &[u32]) -> MorphTarget {
        MorphTarget {
            positions: self.full.positions_for(control_point),
            normals: self.full.normals_for(control_point),
            inbetweens: self
                .inbetweens
                .iter()
                .map(|(weight, s)| Inbetween {
                    weight: *weight,
                    positions: s.positions_for(control_point),
                    normals: s.normals_for(control_point),
                })
                .collect(),
        }
    }
}

/// The offsets of `shape` per control point of `mesh`.
fn read_shape(mesh: &ufbx::Mesh, shape: &ufbx::BlendShape, what: &str) -> Result<Shape> {
    let mut offsets = vec![Vec3::ZERO; mesh.num_vertices];
    let mut normal_offsets = (!shape.normal_offsets.is_empty()).then(|| vec![Vec3::ZERO; mesh.num_vertices]);
    if shape.offset_vertices.len() != shape.position_offsets.len() {
        return Err(Error::new(format!(
            "{what}: {} offset vertices for {} offsets",
            shape.offset_vertices.len(),
            shape.position_offsets.len()
        )));
    }
    for (k, (&v, d)) in shape.offset_vertices.iter().zip(shape.position_offsets.iter()).enumerate() {
        let slot = offsets.get_mut(v as usize).ok_or_else(|| {
            Error::new(format!("{what}: offset {k} is for vertex {v}, but the mesh has {}", mesh.num_vertices))
        })?;
        *slot = Vec3::new(d.x as f32, d.y as f32, d.z as f32);
        if !slot.is_finite() {
            return Err(Error::new(format!("{what}: offset {k} is not finite")));
        }
        if let (Some(n), Some(d)) = (normal_offsets.as_mut(), shape.normal_offsets.get(k)) {
            n[v as usize] = Vec3::new(d.x as f32, d.y as f32, d.z as f32);
        }
    }
    Ok(Shape { offsets, normal_offsets })
}

/// Every channel of every blend deformer of `mesh`, in file order.
pub(crate) fn read_channels(mesh: &ufbx::Mesh, warnings: &mut Vec<String>) -> Result<Vec<Channel>> {
    let mut out = Vec::new();
    for deformer in mesh.blend_deformers.iter() {
        for ch in deformer.channels.iter() {
            let Some(target) = ch.target_shape.as_ref().or_else(|| ch.keyframes.last().map(|k| &k.shape)) else {
                continue;
            };
            let what = format!("blend channel '{}'", ch.element.name);
            let full = read_shape(mesh, target, &what)?;
            let mut inbetweens = Vec::new();
            for k in ch.keyframes.iter().filter(|k| k.shape.element.typed_id != target.element.typed_id) {
                let weight = k.target_weight as f32;
                if !weight.is_finite() || weight == 0.0 || weight == 1.0 {
                    warnings.push(format!(
                        "{what}: the in-between '{}' at weight {weight} is left out (in-betweens lie strictly between 0 and 1, or beyond)",
                        k.shape.element.name
                    ));
                    continue;
                }
                let shape = read_shape(mesh, &k.shape, &format!("{what} in-between '{}'", k.shape.element.name))?;
                inbetweens.push((weight, shape));
            }
            inbetweens.sort_by(|a, b| a.0.total_cmp(&b.0));
            inbetweens.dedup_by(|a, b| a.0 == b.0);
            let w = ch.weight as f32;
            out.push(Channel {
                channel: ch.element.typed_id as usize,
                default_weight: if w.is_finite() { w } else { 0.0 },
                full,
                inbetweens,
            });
        }
    }
    Ok(out)
}
