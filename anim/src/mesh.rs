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

/// How vertices follow their joints.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Skinning {
    /// Each vertex follows its heaviest influence only: no blending, creases at joints.
    Rigid,
    /// Linear blend skinning: weighted sum of the skinning matrices (the default).
    #[default]
    Lbs,
    /// Dual quaternion skinning (Kavan et al. 2008): no candy-wrapper collapse under twist.
    Dqs,
}

impl Skinning {
    /// The method's name in job files and reports (`rigid`, `lbs`, `dqs`).
    pub fn name(&self) -> &'static str {
        match self {
            Skinning::Rigid => "rigid",
            Skinning::Lbs => "lbs",
            Skinning::Dqs => "dqs",
        }
    }
}

/// A morph target: per-vertex displacements added, weighted, before skinning.
///
/// Without in-betweens (glTF's only kind) the displacement at weight `w` is `w * positions`.
/// With them (USD `inbetweens:*`, an FBX blend channel's keyframes below full weight) the
/// target is a list of sub-shapes at weights, the implicit null shape at 0 and `positions`
/// at 1 among them: at `w` the displacement interpolates linearly between the two sub-shapes
/// whose weights bracket `w`, and beyond the outermost it extrapolates from the nearest two
/// (UsdSkel's `UsdSkelBlendShapeQuery::ComputeSubShapeWeights`; FBX's `FullWeights`). See
/// [`MorphTarget::terms`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MorphTarget {
    /// Displacement of each vertex's position at full weight (1), bind space, one per mesh
    /// vertex.
    pub positions: Vec<Vec3>,
    /// Displacement of each vertex's normal; None: the target leaves normals alone.
    pub normals: Option<Vec<Vec3>>,
    /// In-between shapes, sorted by weight, their weights finite, distinct and neither 0 nor 1.
    pub inbetweens: Vec<Inbetween>,
}

/// An in-between shape of a [`MorphTarget`]: the displacement the target has at `weight`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Inbetween {
    /// The channel weight at which this shape is reached exactly.
    pub weight: f32,
    /// Displacement of each vertex's position, one per mesh vertex.
    pub positions: Vec<Vec3>,
    /// Displacement of each vertex's normal; None: none (zero).
    pub normals: Option<Vec<Vec3>>,
}

/// One weighted sub-shape of a morph target at some weight: its position displacements,
/// its normal displacements and the factor they are added with.
pub type MorphTerm<'a> = (&'a [Vec3], Option<&'a [Vec3]>, f32);

impl MorphTarget {
    /// The sub-shapes that make the displacement at channel weight `weight`, with their
    /// factors (at most two; the null shape, which adds nothing, is left out). Without
    /// in-betweens: `positions` with factor `weight`, exactly.
    pub fn terms(&self, weight: f32) -> Vec<MorphTerm<'_>> {
        if self.inbetweens.is_empty() {
            return vec![(&self.positions, self.normals.as_deref(), weight)];
        }
        // Sub-shapes by weight: null (None) at 0, the in-betweens, the full shape at 1.
        let mut shapes: Vec<(f32, Option<MorphTerm<'_>>)> = Vec::with_capacity(self.inbetweens.len() + 2);
        shapes.push((0.0, None));
        shapes.push((1.0, Some((&self.positions, self.normals.as_deref(), 0.0))));
        for ib in &self.inbetweens {
            shapes.push((ib.weight, Some((&ib.positions, ib.normals.as_deref(), 0.0))));
        }
        shapes.sort_by(|a, b| a.0.total_cmp(&b.0));
        // The bracketing pair: the first whose upper weight exceeds `weight`, else the last.
        let upper = shapes.iter().position(|s| s.0 > weight).unwrap_or(shapes.len() - 1).max(1);
        let (lo, hi) = (&shapes[upper - 1], &shapes[upper]);
        let t = (weight - lo.0) / (hi.0 - lo.0);
        [(lo.1, 1.0 - t), (hi.1, t)]
            .into_iter()
            .filter_map(|(shape, factor)| shape.map(|(p, n, _)| (p, n, factor)))
            .collect()
    }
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
    pub skinning: Option<Skinning>,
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
        for (k, target) in self.morph_targets.iter().enumerate() {
            let lens = std::iter::once((target.positions.len(), target.normals.as_ref().map(Vec::len)))
                .chain(target.inbetweens.iter().map(|ib| (ib.positions.len(), ib.normals.as_ref().map(Vec::len))));
            if let Some((p, nn)) = lens.into_iter().find(|&(p, nn)| p != n || nn.is_some_and(|nn| nn != n)) {
                return Err(crate::Error::new(format!(
                    "morph target {k} has {p} position and {} normal offsets for {n} vertices",
                    nn.unwrap_or(0)
                )));
            }
            let weights: Vec<f32> = target.inbetweens.iter().map(|ib| ib.weight).collect();
            if weights.iter().any(|w| !w.is_finite() || *w == 0.0 || *w == 1.0)
                || weights.windows(2).any(|w| w[0] >= w[1])
            {
                return Err(crate::Error::new(format!(
                    "morph target {k} has in-between weights {weights:?}; they must be finite, sorted, distinct and neither 0 nor 1"
                )));
            }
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

#[cfg(test)]
mod tests {
    use super::*;

    fn target(inbetweens: &[(f32, f32)]) -> MorphTarget {
        MorphTarget {
            positions: vec![Vec3::X],
            normals: None,
            inbetweens: inbetweens
                .iter()
                .map(|&(weight, x)| Inbetween { weight, positions: vec![Vec3::new(x, 0.0, 0.0)], normals: None })
                .collect(),
        }
    }

    /// The displacement of the one vertex at `w`.
    fn at(t: &MorphTarget, w: f32) -> f32 {
        t.terms(w).iter().map(|(p, _, f)| p[0].x * f).sum()
    }

    #[test]
    fn without_inbetweens_the_target_scales_exactly() {
        let t = target(&[]);
        for w in [0.0, 0.3, 1.0, 1.7, -0.5] {
            assert_eq!(t.terms(w).len(), 1);
            assert_eq!(t.terms(w)[0].2, w);
        }
    }

    #[test]
    fn inbetweens_interpolate_between_and_extrapolate_beyond_their_neighbours() {
        // The shape reaches 4 at weight 0.5 (a bulge), then comes back to 1 at full weight.
        let t = target(&[(0.5, 4.0)]);
        let close = |a: f32, b: f32| (a - b).abs() < 1e-6;
        assert!(close(at(&t, 0.0), 0.0) && close(at(&t, 0.25), 2.0) && close(at(&t, 0.5), 4.0));
        assert!(close(at(&t, 0.75), 2.5) && close(at(&t, 1.0), 1.0));
        // Beyond: the nearest two extrapolated (1 + (1.5 - 1) / 0.5 * (1 - 4)), and below 0.
        assert!(close(at(&t, 1.5), -2.0) && close(at(&t, -0.25), -2.0));
        // A negative in-between and one past full weight sort among the implicit shapes.
        let t = target(&[(1.5, 3.0), (-1.0, -2.0)]);
        assert!(close(at(&t, -0.5), -1.0) && close(at(&t, 1.25), 2.0) && close(at(&t, 0.5), 0.5));
    }

    #[test]
    fn bad_inbetweens_are_refused_by_validate() {
        let mesh = |t: MorphTarget| SkinnedMesh {
            positions: vec![Vec3::ZERO],
            influences: Influences::from_lists(&[vec![(0, 1.0)]], 1e-4).0,
            joints: vec![0],
            inverse_bind: vec![glam::DAffine3::IDENTITY],
            morph_targets: vec![t],
            default_morph_weights: vec![0.0],
            ..Default::default()
        };
        assert!(mesh(target(&[(0.5, 1.0)])).validate().is_ok());
        for bad in [&[(0.5, 1.0), (0.5, 2.0)][..], &[(1.0, 1.0)], &[(f32::NAN, 1.0)], &[(0.7, 1.0), (0.2, 1.0)]] {
            let e = mesh(target(bad)).validate().unwrap_err().to_string();
            assert!(e.contains("in-between weights"), "{bad:?}: {e}");
        }
        let mut t = target(&[(0.5, 1.0)]);
        t.inbetweens[0].positions.push(Vec3::ZERO);
        assert!(mesh(t).validate().unwrap_err().to_string().contains("2 position"));
    }
}
