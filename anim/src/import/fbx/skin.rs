//! FBX skin deformers: clusters (one per bone) with their bind matrices and per-vertex
//! weights, as kinetrace's joints, inverse bind matrices and influences.
//!
//! A cluster's `geometry_to_bone` (ufbx: the inverse of `TransformLink` times the mesh's
//! `Transform` at bind time, in the converted space) maps the mesh's geometry into the bone's
//! space at bind, the role glTF's inverse bind matrix has, so skinning is
//! `Σ w · world(bone) · geometry_to_bone · v` in both. Control points no cluster weights stay
//! with the mesh's own node (an extra slot with the identity), as they do in Maya and ufbx.
//!
//! Weights must be finite and non-negative (an error otherwise). Weights that do not sum to 1
//! are divided by their sum, as ufbx's evaluator, Maya and Blender's armature deform do (so
//! Blender's own exports, whose weights need not be normalised, read as Blender shows
//! them); the rig's warnings count the vertices whose sum was off by more than
//! [`WEIGHT_SUM_TOLERANCE`]. A deformer that asks for dual
//! quaternion skinning is noted in the rig's warnings (the job's `skinning` chooses the
//! method; kinetrace has no per-file default).

use glam::DAffine3;

use crate::skinning::Skinning;

use super::skeleton::{NodeTree, affine};
use crate::error::{Error, Result};

/// How far a control point's weights may sum from 1 before the rig's warnings say so.
pub const WEIGHT_SUM_TOLERANCE: f64 = 1e-2;

/// A mesh's skinning per control point.
pub(crate) struct Skin {
    /// Joint of each skin slot.
    pub(crate) joints: Vec<usize>,
    /// Geometry to joint space at bind, per slot.
    pub(crate) inverse_bind: Vec<DAffine3>,
    /// `(slot, weight)` per control point, weights summing to 1.
    pub(crate) weights: Vec<Vec<(u16, f32)>>,
    /// Dual quaternions when the deformer asks for them (`None`: linear blend).
    pub(crate) method: Option<Skinning>,
}

/// The skinning of `mesh`, instanced by the node of joint `node_joint`: its first skin
/// deformer, or rigid with the node when it has none.
pub(crate) fn read_skin(
    mesh: &ufbx::Mesh,
    node_joint: usize,
    tree: &NodeTree,
    warnings: &mut Vec<String>,
) -> Result<Skin> {
    let Some(deformer) = mesh.skin_deformers.first() else { return Ok(rigid(node_joint, mesh.num_vertices)) };
    if mesh.skin_deformers.len() > 1 {
        warnings.push(format!(
            "mesh '{}' has {} skin deformers; only the first is used",
            mesh.element.name,
            mesh.skin_deformers.len()
        ));
    }
    let method = match deformer.skinning_method {
        ufbx::SkinningMethod::DualQuaternion => Some(Skinning::Dqs),
        ufbx::SkinningMethod::BlendedDqLinear => {
            warnings.push(format!(
                "mesh '{}' blends dual quaternion and linear skinning per vertex; it is skinned with dual quaternions throughout",
                mesh.element.name
            ));
            Some(Skinning::Dqs)
        }
        _ => None,
    };
    if deformer.clusters.len() >= u16::MAX as usize {
        return Err(Error::new(format!(
            "skin '{}' has {} clusters; at most {} are supported",
            deformer.element.name,
            deformer.clusters.len(),
            u16::MAX - 1
        )));
    }
    let mut joints = Vec::with_capacity(deformer.clusters.len() + 1);
    let mut inverse_bind = Vec::with_capacity(deformer.clusters.len() + 1);
    for cluster in deformer.clusters.iter() {
        let bone = cluster
            .bone_node
            .as_ref()
            .ok_or_else(|| Error::new(format!("skin cluster '{}' has no bone node", cluster.element.name)))?;
        let joint = tree.joint_of_node.get(bone.element.typed_id as usize).copied().flatten().ok_or_else(|| {
            Error::new(format!(
                "skin cluster '{}' uses node '{}', which is not in the scene",
                cluster.element.name, bone.element.name
            ))
        })?;
        let ibm = affine(&cluster.geometry_to_bone);
        if !ibm.is_finite() {
            return Err(Error::new(format!("skin cluster '{}' has a non-finite bind matrix", cluster.element.name)));
        }
        joints.push(joint);
        inverse_bind.push(ibm);
    }
    // The slot of control points no cluster weights.
    let own_slot = joints.len() as u16;
    joints.push(node_joint);
    inverse_bind.push(DAffine3::IDENTITY);
    let mut weights = Vec::with_capacity(mesh.num_vertices);
    let mut unweighted = 0;
    let mut off = 0;
    for v in 0..mesh.num_vertices {
        let Some(sv) = deformer.vertices.get(v) else {
            unweighted += 1;
            weights.push(vec![(own_slot, 1.0)]);
            continue;
        };
        let begin = sv.weight_begin as usize;
        let list = begin
            .checked_add(sv.num_weights as usize)
            .and_then(|end| deformer.weights.get(begin..end))
            .ok_or_else(|| Error::new(format!("vertex {v}: its weights run past the skin's weight list")))?;
        let mut out = Vec::with_capacity(list.len());
        let mut sum = 0.0;
        for w in list {
            if !w.weight.is_finite() || w.weight < 0.0 {
                return Err(Error::new(format!(
                    "vertex {v} has weight {} for cluster {}: weights must be finite and >= 0",
                    w.weight, w.cluster_index
                )));
            }
            if w.cluster_index as usize >= deformer.clusters.len() {
                return Err(Error::new(format!(
                    "vertex {v} is weighted to cluster {}, but the skin has {}",
                    w.cluster_index,
                    deformer.clusters.len()
                )));
            }
            if w.weight > 0.0 {
                sum += w.weight;
                out.push((w.cluster_index as u16, w.weight as f32));
            }
        }
        if out.is_empty() {
            unweighted += 1;
            out.push((own_slot, 1.0));
        } else if (sum - 1.0).abs() > WEIGHT_SUM_TOLERANCE {
            off += 1;
        }
        weights.push(out);
    }
    if unweighted > 0 {
        warnings.push(format!(
            "mesh '{}': {unweighted} of {} vertices have no skin weight and follow the mesh's node",
            mesh.element.name, mesh.num_vertices
        ));
    }
    if off > 0 {
        warnings.push(format!(
            "mesh '{}': {off} of {} vertices have skin weights not summing to 1 (off by more than {WEIGHT_SUM_TOLERANCE}); renormalised",
            mesh.element.name, mesh.num_vertices
        ));
    }
    Ok(Skin { joints, inverse_bind, weights, method })
}

/// The skinning of an unskinned mesh: every control point follows its node rigidly (its
/// geometry is in the node's space once ufbx has baked geometric transforms).
pub(crate) fn rigid(joint: usize, vertices: usize) -> Skin {
    Skin {
        joints: vec![joint],
        inverse_bind: vec![DAffine3::IDENTITY],
        weights: vec![vec![(0, 1.0)]; vertices],
        method: None,
    }
}
