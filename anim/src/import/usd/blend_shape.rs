//! UsdSkel `BlendShape` prims as morph targets, in-between shapes included.
//!
//! A BlendShape holds `offsets` (and optionally `normalOffsets`), dense or sparse through
//! `pointIndices`, reached at weight 1; each `inbetweens:NAME` attribute is an in-between
//! shape: the same kind of offsets (same `pointIndices`), reached at the weight its `weight`
//! metadata gives, with optional `inbetweens:NAME:normalOffsets` (UsdSkel schema
//! `UsdSkelInbetweenShape`). How a channel weight picks and blends them is
//! [`MorphTarget::terms`] (UsdSkel's `UsdSkelBlendShapeQuery::ComputeSubShapeWeights`).
//! Offsets are in the mesh's space and are carried into bind space by the mesh's linear
//! part (normals by its inverse transpose), then spread to the rig's vertices.

use glam::{DMat3, Vec3};
use openusd::usd::Prim;

use super::values::{attr_metadata, ints, number, vec3s};
use crate::error::{Error, Result};
use crate::mesh::{Inbetween, MorphTarget};

/// How a mesh's points become the rig's vertices, and the transforms into bind space.
pub(crate) struct BindSpace<'a> {
    /// Points of the USD mesh.
    pub(crate) points: usize,
    /// The point each rig vertex was made from.
    pub(crate) vertex_point: &'a [usize],
    /// Mesh space to bind space for offsets.
    pub(crate) linear: DMat3,
    /// Mesh space to bind space for normal offsets.
    pub(crate) normal_m: DMat3,
}

/// The morph target of the BlendShape `shape` (at `path`).
pub(crate) fn read_blend_shape(
    shape: &Prim,
    path: &str,
    space: &BindSpace<'_>,
    warnings: &mut Vec<String>,
) -> Result<MorphTarget> {
    let what = format!("BlendShape {path}");
    let point_indices = ints(&shape.attribute("pointIndices"))?;
    let offsets =
        vec3s(&shape.attribute("offsets"), None)?.ok_or_else(|| Error::new(format!("{what} has no offsets")))?;
    let normal_offsets = vec3s(&shape.attribute("normalOffsets"), None)?;
    let (positions, normals) = spread(&what, &offsets, normal_offsets.as_deref(), point_indices.as_deref(), space)?;

    let names: Vec<String> =
        shape.property_names().map(|p| p.iter().map(|n| n.as_str().to_string()).collect()).unwrap_or_default();
    let mut inbetweens = Vec::new();
    for name in names.iter().filter(|n| n.starts_with("inbetweens:") && !n.ends_with(":normalOffsets")) {
        let attr = shape.attribute(name.as_str());
        let ib = format!("{what} {name}");
        let weight = attr_metadata(&attr, "weight")?
            .as_ref()
            .and_then(number)
            .ok_or_else(|| Error::new(format!("{ib} has no weight")))?;
        if !weight.is_finite() || weight == 0.0 || weight == 1.0 {
            return Err(Error::new(format!(
                "{ib} has weight {weight}; an in-between's weight must be finite and neither 0 nor 1"
            )));
        }
        let Some(offsets) = vec3s(&attr, None)? else {
            warnings.push(format!("{ib} has no offsets; it is left out"));
            continue;
        };
        let normal_offsets = vec3s(&shape.attribute(format!("{name}:normalOffsets").as_str()), None)?;
        let (positions, normals) = spread(&ib, &offsets, normal_offsets.as_deref(), point_indices.as_deref(), space)?;
        inbetweens.push(Inbetween { weight: weight as f32, positions, normals });
    }
    inbetweens.sort_by(|a, b| a.weight.total_cmp(&b.weight));
    if let Some(w) = inbetweens.windows(2).find(|w| w[0].weight == w[1].weight) {
        return Err(Error::new(format!("{what} has two in-betweens at weight {}", w[0].weight)));
    }
    Ok(MorphTarget { positions, normals, inbetweens })
}

/// Offsets (dense, or sparse by `point_indices`) per rig vertex, in bind space.
fn spread(
    what: &str,
    offsets: &[Vec3],
    normal_offsets: Option<&[Vec3]>,
    point_indices: Option<&[i32]>,
    space: &BindSpace<'_>,
) -> Result<(Vec<Vec3>, Option<Vec<Vec3>>)> {
    let n = space.points;
    let mut dense = vec![Vec3::ZERO; n];
    let mut dense_n = normal_offsets.map(|_| vec![Vec3::ZERO; n]);
    match point_indices {
        Some(pi) => {
            if pi.len() != offsets.len() {
                return Err(Error::new(format!("{what} has {} offsets for {} pointIndices", offsets.len(), pi.len())));
            }
            for (k, &i) in pi.iter().enumerate() {
                let slot = dense.get_mut(i as usize).filter(|_| i >= 0).ok_or_else(|| {
                    Error::new(format!("{what}: pointIndices[{k}] is {i}, but the mesh has {n} points"))
                })?;
                *slot = offsets[k];
                if let (Some(d), Some(nrm)) = (&mut dense_n, normal_offsets) {
                    d[i as usize] = nrm.get(k).copied().unwrap_or(Vec3::ZERO);
                }
            }
        }
        None => {
            if offsets.len() != n {
                return Err(Error::new(format!("{what} has {} offsets for {n} points", offsets.len())));
            }
            dense.copy_from_slice(offsets);
            if let (Some(d), Some(nrm)) = (&mut dense_n, normal_offsets) {
                for (i, v) in nrm.iter().enumerate().take(n) {
                    d[i] = *v;
                }
            }
        }
    }
    let positions = space.vertex_point.iter().map(|&p| (space.linear * dense[p].as_dvec3()).as_vec3()).collect();
    let normals =
        dense_n.map(|d| space.vertex_point.iter().map(|&p| (space.normal_m * d[p].as_dvec3()).as_vec3()).collect());
    Ok((positions, normals))
}
