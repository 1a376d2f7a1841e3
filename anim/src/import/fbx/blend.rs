//! FBX blend shapes (blend deformers with channels) as kinetrace's morph targets: one target
//! per channel, the channel's full-weight shape (`target_shape`, the keyframe at 100 %),
//! offsets per control point copied to each rig vertex. A channel's `DeformPercent` (ufbx:
//! `weight`, 0..1) is the default weight; animated weights come with the clips (`anim`).
//! In-between shapes are not interpolated: a channel with several keyframes uses its last.

use glam::Vec3;

use crate::error::{Error, Result};
use crate::mesh::MorphTarget;

/// One blend channel of a mesh.
pub(crate) struct Channel {
    /// The channel's `typed_id`, for the animation importer.
    pub(crate) channel: usize,
    /// Its weight without animation.
    pub(crate) default_weight: f32,
    /// Position offset per control point.
    offsets: Vec<Vec3>,
    /// Normal offset per control point, when the shape has any.
    normal_offsets: Option<Vec<Vec3>>,
}

impl Channel {
    /// The morph target for a part whose rig vertices come from `control_point`.
    pub(crate) fn target_for(&self, control_point: &[u32]) -> MorphTarget {
        MorphTarget {
            positions: control_point.iter().map(|&c| self.offsets[c as usize]).collect(),
            normals: self.normal_offsets.as_ref().map(|n| control_point.iter().map(|&c| n[c as usize]).collect()),
        }
    }
}

/// Every channel of every blend deformer of `mesh`, in file order.
pub(crate) fn read_channels(mesh: &ufbx::Mesh) -> Result<Vec<Channel>> {
    let mut out = Vec::new();
    for deformer in mesh.blend_deformers.iter() {
        for ch in deformer.channels.iter() {
            let Some(shape) = ch.target_shape.as_ref().or_else(|| ch.keyframes.last().map(|k| &k.shape)) else {
                continue;
            };
            let what = || format!("blend channel '{}'", ch.element.name);
            let mut offsets = vec![Vec3::ZERO; mesh.num_vertices];
            let mut normal_offsets = (!shape.normal_offsets.is_empty()).then(|| vec![Vec3::ZERO; mesh.num_vertices]);
            if shape.offset_vertices.len() != shape.position_offsets.len() {
                return Err(Error::new(format!(
                    "{}: {} offset vertices for {} offsets",
                    what(),
                    shape.offset_vertices.len(),
                    shape.position_offsets.len()
                )));
            }
            for (k, (&v, d)) in shape.offset_vertices.iter().zip(shape.position_offsets.iter()).enumerate() {
                let slot = offsets.get_mut(v as usize).ok_or_else(|| {
                    Error::new(format!(
                        "{}: offset {k} is for vertex {v}, but the mesh has {}",
                        what(),
                        mesh.num_vertices
                    ))
                })?;
                *slot = Vec3::new(d.x as f32, d.y as f32, d.z as f32);
                if !slot.is_finite() {
                    return Err(Error::new(format!("{}: offset {k} is not finite", what())));
                }
                if let (Some(n), Some(d)) = (normal_offsets.as_mut(), shape.normal_offsets.get(k)) {
                    n[v as usize] = Vec3::new(d.x as f32, d.y as f32, d.z as f32);
                }
            }
            let w = ch.weight as f32;
            out.push(Channel {
                channel: ch.element.typed_id as usize,
                default_weight: if w.is_finite() { w } else { 0.0 },
                offsets,
                normal_offsets,
            });
        }
    }
    Ok(out)
}
