//! FBX meshes as kinetrace's skinned meshes: one [`SkinnedMesh`] per material part of each
//! mesh node (a node instancing a mesh twice gives two), triangulated by ufbx.
//!
//! Vertex order and duplication, which the reference tests rely on: an FBX mesh stores
//! positions per control point (`vertices`) and normals and UVs per face corner. A rig
//! vertex is one distinct (control point, normal, UV) triple of the part's triangles, in the
//! order of first use as the part's faces are walked in file order and each face's triangles
//! in ufbx's triangulation order; so a control point on a UV seam or a hard edge becomes
//! several rig vertices with the same position and weights.
//!
//! Skinning and blend shapes are read per control point and copied to each of its rig
//! vertices (see `skin` and `blend`).

use std::collections::HashMap;

use glam::{Vec2, Vec3};

use super::blend;
use super::skeleton::NodeTree;
use super::skin;
use crate::error::{Error, Result};
use crate::mesh::{Influences, SkinnedMesh};

/// Most triangles one file may have over all its meshes (a render of more is not a rig).
pub const MAX_TRIANGLES: usize = 50_000_000;

/// A rig mesh and the blend channels (`typed_id`s) its morph targets stand for, in order, so
/// the animation importer can bind channel weights to it.
pub(crate) struct ReadMesh {
    pub(crate) mesh: SkinnedMesh,
    pub(crate) channels: Vec<usize>,
    /// The mesh node's `typed_id`: the parts of one node share their weight tracks.
    pub(crate) node: usize,
}

/// Reads every mesh instance. `material_of` maps a ufbx material's `typed_id` to the
/// material library's index.
pub(crate) fn read_meshes(
    scene: &ufbx::Scene,
    tree: &NodeTree,
    material_of: &HashMap<usize, usize>,
    warnings: &mut Vec<String>,
) -> Result<Vec<ReadMesh>> {
    let triangles: usize = scene.meshes.iter().map(|m| m.num_triangles.saturating_mul(m.element.instances.len())).sum();
    if triangles > MAX_TRIANGLES {
        return Err(Error::new(format!("has {triangles} triangles; at most {MAX_TRIANGLES} are supported")));
    }
    let mut out = Vec::new();
    for (joint, &node_id) in tree.node_of_joint.iter().enumerate() {
        let node = &scene.nodes[node_id];
        let Some(mesh) = node.mesh.as_ref() else { continue };
        let node_name = tree.skeleton.joint(joint).name.clone();
        let what = format!("mesh '{}' (node '{node_name}')", mesh.element.name);
        let skin = skin::read_skin(mesh, joint, tree, warnings).map_err(|e| e.context(&what))?;
        let shapes = blend::read_channels(mesh, warnings).map_err(|e| e.context(&what))?;
        // ufbx lists the parts by material slot; a mesh without materials has one part.
        let whole: Vec<u32>;
        let parts: Vec<(usize, &[u32])> = if mesh.material_parts.is_empty() {
            whole = (0..mesh.faces.len() as u32).collect();
            vec![(0, &whole[..])]
        } else {
            mesh.material_parts.iter().map(|p| (p.index as usize, p.face_indices.as_ref())).collect()
        };
        for (slot, faces) in parts {
            if faces.is_empty() {
                continue;
            }
            let part = read_part(mesh, faces).map_err(|e| e.context(format!("{what} part {slot}")))?;
            if part.indices.is_empty() {
                continue;
            }
            let material = node
                .materials
                .get(slot)
                .or_else(|| mesh.materials.get(slot))
                .and_then(|m| material_of.get(&(m.element.typed_id as usize)).copied());
            let lists: Vec<Vec<(u16, f32)>> =
                part.control_point.iter().map(|&cp| skin.weights[cp as usize].clone()).collect();
            let (influences, _) = Influences::from_lists(&lists, 1e-4);
            let morph_targets = shapes.iter().map(|s| s.target_for(&part.control_point)).collect();
            let m = SkinnedMesh {
                name: node_name.clone(),
                primitive: slot,
                positions: part.positions,
                normals: part.normals,
                indices: part.indices,
                influences,
                joints: skin.joints.clone(),
                inverse_bind: skin.inverse_bind.clone(),
                morph_targets,
                default_morph_weights: shapes.iter().map(|s| s.default_weight).collect(),
                base_color: [1.0; 3],
                material,
                texcoords: [part.uvs, None],
                skinning: skin.method,
            };
            m.validate().map_err(|e| e.context(format!("{what} part {slot}")))?;
            out.push(ReadMesh { mesh: m, channels: shapes.iter().map(|s| s.channel).collect(), node: node_id });
        }
    }
    Ok(out)
}

/// One material part's triangles with its deduplicated vertices (see the module docs).
struct Part {
    positions: Vec<Vec3>,
    normals: Option<Vec<Vec3>>,
    uvs: Option<Vec<Vec2>>,
    indices: Vec<[u32; 3]>,
    /// The control point (ufbx vertex) each rig vertex comes from.
    control_point: Vec<u32>,
}

fn read_part(mesh: &ufbx::Mesh, faces: &[u32]) -> Result<Part> {
    let pos = &mesh.vertex_position;
    let nrm = mesh.vertex_normal.exists.then_some(&mesh.vertex_normal);
    let uv = mesh.vertex_uv.exists.then_some(&mesh.vertex_uv);
    let mut part = Part {
        positions: Vec::new(),
        normals: nrm.map(|_| Vec::new()),
        uvs: uv.map(|_| Vec::new()),
        indices: Vec::new(),
        control_point: Vec::new(),
    };
    let mut vertex_of: HashMap<(u32, u32, u32), u32> = HashMap::new();
    let mut corners = vec![0u32; mesh.max_face_triangles.saturating_mul(3)];
    let index_at = |attr: &[u32], ix: usize| attr.get(ix).copied().unwrap_or(u32::MAX);
    for &f in faces {
        let face = *mesh.faces.get(f as usize).ok_or_else(|| Error::new(format!("face {f} is not in the mesh")))?;
        if face.num_indices < 3 {
            continue;
        }
        let tris = mesh.triangulate_face(&mut corners, face) as usize;
        for tri in corners[..3 * tris].chunks(3) {
            let mut out = [0u32; 3];
            for (k, &ix) in tri.iter().enumerate() {
                let ix = ix as usize;
                let cp = index_at(&mesh.vertex_indices, ix);
                let key = (cp, nrm.map_or(0, |n| index_at(&n.indices, ix)), uv.map_or(0, |u| index_at(&u.indices, ix)));
                let next = part.control_point.len() as u32;
                let v = *vertex_of.entry(key).or_insert(next);
                if v == next {
                    let p = pos.indices.get(ix).and_then(|&i| pos.values.get(i as usize)).ok_or_else(|| {
                        Error::new(format!("face {f}: corner {ix} has no position (index out of range)"))
                    })?;
                    part.positions.push(Vec3::new(p.x as f32, p.y as f32, p.z as f32));
                    if let (Some(n), Some(out_n)) = (nrm, part.normals.as_mut()) {
                        let v = n.indices.get(ix).and_then(|&i| n.values.get(i as usize));
                        out_n.push(v.map_or(Vec3::ZERO, |v| Vec3::new(v.x as f32, v.y as f32, v.z as f32)));
                    }
                    if let (Some(u), Some(out_u)) = (uv, part.uvs.as_mut()) {
                        let v = u.indices.get(ix).and_then(|&i| u.values.get(i as usize));
                        // FBX's V runs up from the image's bottom row; kinetrace's (glTF's) runs
                        // down from the top row.
                        out_u.push(v.map_or(Vec2::ZERO, |v| Vec2::new(v.x as f32, 1.0 - v.y as f32)));
                    }
                    if cp as usize >= mesh.num_vertices {
                        return Err(Error::new(format!(
                            "face {f}: corner {ix} uses vertex {cp}, but the mesh has {} vertices",
                            mesh.num_vertices
                        )));
                    }
                    part.control_point.push(cp);
                }
                out[k] = v;
            }
            part.indices.push(out);
        }
    }
    if let Some(i) = part.positions.iter().position(|p| !p.is_finite()) {
        return Err(Error::new(format!("vertex {} has a non-finite position", part.control_point[i])));
    }
    if let Some(uvs) = &part.uvs
        && let Some(i) = uvs.iter().position(|t| !t.is_finite())
    {
        return Err(Error::new(format!("vertex {} has a non-finite UV", part.control_point[i])));
    }
    Ok(part)
}
