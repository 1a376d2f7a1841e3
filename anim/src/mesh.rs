//! Skinned meshes: bind-pose geometry plus per-vertex joint influences.

use glam::{DAffine3, Vec3};

/// Per-vertex joint influences in compressed-row form: vertex `v` is influenced by
/// `joint[offsets[v]..offsets[v+1]]` with the matching `weight`s. Joint entries are *skin
/// slots* (indices into [`SkinnedMesh::joints`]). Any number of influences per vertex.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Influences {
    /// Start of each vertex's run in `joint`/`weight`; `vertex_count + 1` entries, the last the
    /// total.
    pub offsets: Vec<u32>,
    /// Skin slot of each influence (an index into [`SkinnedMesh::joints`]).
    pub joint: Vec<u16>,
    /// Weight of each influence; a vertex's weights sum to 1.
    pub weight: Vec<f32>,
}

impl Influences {
    /// Number of vertices the influences cover.
    pub fn vertex_count(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }

    /// The (slot, weight) pairs of vertex `v`.
    pub fn of(&self, v: usize) -> impl Iterator<Item = (usize, f32)> + '_ {
        let (a, b) = (self.offsets[v] as usize, self.offsets[v + 1] as usize);
        self.joint[a..b].iter().zip(&self.weight[a..b]).map(|(&j, &w)| (j as usize, w))
    }

    /// Builds influences from per-vertex lists, dropping zero weights and renormalising each
    /// vertex's weights to sum to 1. Returns the influences and how many vertices' sums were
    /// off by more than `tolerance` before renormalising.
    pub fn from_lists(lists: &[Vec<(u16, f32)>], tolerance: f32) -> (Influences, usize) {
        let mut out = Influences { offsets: Vec::with_capacity(lists.len() + 1), ..Default::default() };
        out.offsets.push(0);
        let mut off = 0;
        for list in lists {
            let sum: f32 = list.iter().map(|(_, w)| *w).sum();
            if (sum - 1.0).abs() > tolerance {
                off += 1;
            }
            for &(j, w) in list {
                if w > 0.0 {
                    out.joint.push(j);
                    out.weight.push(if sum > 0.0 { w / sum } else { w });
                }
            }
            out.offsets.push(out.joint.len() as u32);
        }
        (out, off)
    }
}

/// A morph target: per-vertex displacements added, weighted, before skinning.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MorphTarget {
    /// Displacement of each vertex's position, bind space, one per mesh vertex.
    pub positions: Vec<Vec3>,
    /// Displacement of each vertex's normal; None: the target leaves normals alone.
    pub normals: Option<Vec<Vec3>>,
}

/// One skinned primitive instance: the geometry in bind space, the skeleton joints it is
/// bound to, and their inverse bind matrices.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SkinnedMesh {
    /// The node (glTF) or body (JSON rig, BVH) this mesh belongs to.
    pub name: String,
    /// Primitive index within that node's mesh.
    pub primitive: usize,
    /// Bind-pose vertex positions, bind space (rig units).
    pub positions: Vec<Vec3>,
    /// Bind-pose vertex normals, one per vertex; None: the mesh has none and none are skinned.
    pub normals: Option<Vec<Vec3>>,
    /// Triangles as vertex index triples, front faces counter-clockwise (the glTF winding).
    pub indices: Vec<[u32; 3]>,
    /// The joints (skin slots) and weights each vertex follows.
    pub influences: Influences,
    /// Skin slot -> skeleton joint index.
    pub joints: Vec<usize>,
    /// Skin slot -> inverse bind matrix (bind space to the joint's space).
    pub inverse_bind: Vec<DAffine3>,
    /// Morph targets, in the order morph weights refer to them (empty: none).
    pub morph_targets: Vec<MorphTarget>,
    /// Morph weights used when no clip animates them (glTF `mesh.weights` / `node.weights`).
    pub default_morph_weights: Vec<f32>,
    /// Linear RGB base colour of the primitive's material, used for rendering.
    pub base_color: [f32; 3],
    /// The primitive's material: an index into [`crate::Rig::materials`]'s
    /// [`MaterialLibrary::materials`](crate::material::MaterialLibrary); `None` for
    /// meshes without one (JSON rigs, BVH capsules, glTF primitives without `material`), which
    /// render with `base_color` alone.
    pub material: Option<usize>,
    /// Texture coordinates per set (`TEXCOORD_0`, `TEXCOORD_1`), one per vertex, `(0, 0)` at
    /// the top-left of an image. Set 1 is read only when the material uses it.
    pub texcoords: [Option<Vec<glam::Vec2>>; 2],
    /// The skinning method the file asks for (an FBX skin deformer's dual-quaternion
    /// method, USD's `primvars:skel:skinningMethod = "dualQuaternion"`); `None` when it asks
    /// for none beyond the default linear blend. A job's `skinning_by_mesh` overrides it, and
    /// it overrides the job's `skinning`.
    pub skinning: Option<crate::skinning::Skinning>,
}

impl SkinnedMesh {
    /// Checks indices and influences against the geometry; returns a reason on failure.
    pub fn validate(&self) -> Result<(), crate::Error> {
        let n = self.positions.len();
        if let Some(normals) = &self.normals
            && normals.len() != n
        {
            return Err(crate::Error::new(format!("has {} normals for {n} vertices", normals.len())));
        }
        for (set, uv) in self.texcoords.iter().enumerate() {
            if let Some(uv) = uv {
                if uv.len() != n {
                    return Err(crate::Error::new(format!("has {} TEXCOORD_{set} values for {n} vertices", uv.len())));
                }
                if let Some(i) = uv.iter().position(|t| !t.is_finite()) {
                    return Err(crate::Error::new(format!("vertex {i} has a non-finite TEXCOORD_{set}")));
                }
            }
        }
        if let Some((i, t)) = self.indices.iter().enumerate().find(|(_, t)| t.iter().any(|&v| v as usize >= n)) {
            return Err(crate::Error::new(format!(
                "triangle {i} refers to vertex {:?}, but there are only {n} vertices",
                t
            )));
        }
        if self.influences.vertex_count() != n {
            return Err(crate::Error::new(format!(
                "has influences for {} vertices but {n} vertices",
                self.influences.vertex_count()
            )));
        }
        if self.joints.len() != self.inverse_bind.len() {
            return Err(crate::Error::new(format!(
                "has {} joints but {} inverse bind matrices",
                self.joints.len(),
                self.inverse_bind.len()
            )));
        }
        if let Some(&j) = self.influences.joint.iter().find(|&&j| j as usize >= self.joints.len()) {
            return Err(crate::Error::new(format!(
                "a vertex is influenced by joint slot {j}, but the skin has only {} joints",
                self.joints.len()
            )));
        }
        if let Some(p) = self.positions.iter().position(|p| !p.is_finite()) {
            return Err(crate::Error::new(format!("vertex {p} has a non-finite position")));
        }
        Ok(())
    }

    /// Slot of the heaviest influence of each vertex (ties: the first listed).
    pub fn dominant_slot(&self, v: usize) -> Option<usize> {
        self.influences
            .of(v)
            .fold(None, |best: Option<(usize, f32)>, (j, w)| match best {
                Some((_, bw)) if bw >= w => best,
                _ => Some((j, w)),
            })
            .map(|(j, _)| j)
    }
}
