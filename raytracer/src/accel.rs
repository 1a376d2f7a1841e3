//! The ray-triangle acceleration structure: an 8-wide BVH over every mesh triangle
//! (`wide_bvh`, built from obvhs' PLOC binary BVH and traversed by our own AVX2 kernels in
//! `wide_traverse`; see there for why obvhs' own CWBVH traversal is not used).
//!
//! Skinned meshes deform every frame, so the BVH is rebuilt per frame. The notes measured
//! (`shared/notes/raytracing.md` §1c, 81,920 triangles) refitting a binary BVH at 1.2-3.3 ms
//! but tracing 39-54 % slower after large deformations, against 24 ms for a full medium
//! build; a frame of path tracing costs seconds, so the rebuild is the choice that keeps
//! traversal fast at a BVH cost of ~1 % of the frame.
//!
//! Triangles keep their build-input order (`slot`); the leaves store copies of them in SoA
//! packs, and `surface` recomputes the hit point from the `RtTriangle` of the slot.
//!
//! Determinism (checked, obvhs 0.4.0 with `parallel`): the build is a pure function of its
//! input whatever the rayon thread count. Its parallel passes split work into per-thread
//! chunks, but no pass's result depends on the chunking (per-element costs, the PLOC
//! nearest-neighbour search, min/max AABB unions), and rayon's `par_sort_unstable` is a
//! parallel pdqsort whose element moves do not depend on scheduling. Identical nodes and
//! primitive order from 1- and 2-thread pools are asserted by
//! `render_tests::bvh_build_is_thread_count_independent` (25k triangles, past the 4k-node
//! threshold of the parallel PLOC search); a one-off run with 655k triangles (past every
//! parallel threshold, up to 500k) and 1/2/3/8 threads also matched bit for bit. So the build
//! runs on the caller's pool, no dedicated single-thread pool needed.

use std::time::Instant;

use glam::{Vec2, Vec3, Vec3A};
use obvhs::{ray::Ray, rt_triangle::RtTriangle, triangle::Triangle};

use crate::{RenderError, Scene, TriangleMesh, wide_bvh::WideBvh};

/// Marks a triangle without vertex normals in [`PrimInfo::normals`].
const NO_NORMALS: u32 = u32::MAX;

/// What a BVH slot came from.
#[derive(Debug, Clone, Copy)]
struct PrimInfo {
    /// Index into [`Scene::meshes`].
    mesh: u32,
    /// Triangle index inside that mesh.
    triangle: u32,
    /// Index into [`Scene::materials`].
    material: u32,
    /// Index into [`SceneAccel::normals`], or [`NO_NORMALS`].
    normals: u32,
}

/// The BVH over all mesh triangles of a scene, built once per frame.
#[derive(Clone)]
pub struct SceneAccel {
    /// `None` when the scene has no (non-degenerate) triangles.
    bvh: Option<WideBvh>,
    /// Triangles by slot (the order in which `build` met them, zero-area ones skipped).
    triangles: Vec<RtTriangle>,
    /// Per-slot provenance.
    prims: Vec<PrimInfo>,
    /// Vertex normals of triangles that have them.
    normals: Vec<[Vec3; 3]>,
    /// Largest material index referenced, `None` without triangles.
    max_material: Option<u32>,
    /// Names of the face channels of all meshes, in order of first appearance.
    channel_names: Vec<String>,
    /// `face_values[c][slot]`: value of channel `c` for the triangle in BVH slot `slot`
    /// (0 when its mesh lacks the channel).
    face_values: Vec<Vec<f32>>,
}

impl std::fmt::Debug for SceneAccel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SceneAccel")
            .field("triangles", &self.triangles.len())
            .field("bvh_nodes", &self.bvh.as_ref().map_or(0, |b| b.nodes.len()))
            .finish()
    }
}

/// A closest-hit result on a triangle.
#[derive(Debug, Clone, Copy)]
pub(crate) struct TriangleHit {
    pub(crate) t: f32,
    slot: u32,
}

/// Geometry at a triangle hit point.
#[derive(Debug, Clone, Copy)]
pub(crate) struct SurfacePoint {
    /// Position, interpolated from the vertices (more accurate than `o + t d`).
    pub(crate) p: Vec3,
    /// Unit geometric normal, `normalize((v1 - v0) x (v2 - v0))` (not yet face-forwarded).
    pub(crate) ng: Vec3,
    /// Unit interpolated vertex normal, when the mesh has normals and it is not degenerate.
    pub(crate) ns: Option<Vec3>,
    pub(crate) mesh: u32,
    pub(crate) material: u32,
    /// BVH slot of the triangle (for [`SceneAccel::face_value`]).
    pub(crate) slot: u32,
}

impl SceneAccel {
    /// Validates the meshes of `scene` and builds the BVH over their triangles.
    ///
    /// Fails, naming the mesh, on a non-finite vertex position or normal, a normal count that
    /// differs from the vertex count, an index out of range, or a material index past
    /// `scene.materials`. Zero-area triangles are dropped (they can never be hit). A scene
    /// without triangles gives an empty structure (ground, lights and environment still
    /// render).
    pub fn build(scene: &Scene) -> Result<SceneAccel, RenderError> {
        let start = Instant::now();
        let mut tris = Vec::new();
        let mut infos = Vec::new();
        let mut normals = Vec::new();
        for (mesh_index, mesh) in scene.meshes.iter().enumerate() {
            validate_mesh(mesh, mesh_index, scene.materials.len())?;
            let bad = |reason: String| invalid(mesh, mesh_index, reason);
            let mesh_id = u32::try_from(mesh_index).map_err(|_| bad("too many meshes".into()))?;
            for (tri_index, idx) in mesh.indices.iter().enumerate() {
                let [a, b, c] = idx.map(|i| mesh.positions[i as usize]);
                if (b - a).cross(c - a).length_squared() == 0.0 {
                    continue;
                }
                let normal_slot = match &mesh.normals {
                    Some(n) => {
                        normals.push(idx.map(|i| n[i as usize]));
                        u32::try_from(normals.len() - 1).map_err(|_| bad("too many triangles".into()))?
                    }
                    None => NO_NORMALS,
                };
                tris.push(Triangle { v0: a.into(), v1: b.into(), v2: c.into() });
                infos.push(PrimInfo {
                    mesh: mesh_id,
                    triangle: u32::try_from(tri_index).map_err(|_| bad("too many triangles".into()))?,
                    material: mesh.material,
                    normals: normal_slot,
                });
            }
        }
        if tris.len() >= u32::MAX as usize {
            return Err(RenderError::scene("more than 2^32 - 1 triangles"));
        }
        let max_material = infos.iter().map(|p| p.material).max();
        let mut channel_names: Vec<String> = Vec::new();
        for c in scene.meshes.iter().flat_map(|m| &m.face_channels) {
            if !channel_names.contains(&c.name) {
                channel_names.push(c.name.clone());
            }
        }
        if tris.is_empty() {
            return Ok(Self {
                bvh: None,
                triangles: Vec::new(),
                prims: Vec::new(),
                normals,
                max_material,
                face_values: vec![Vec::new(); channel_names.len()],
                channel_names,
            });
        }

        let bvh = WideBvh::build(&tris).map_err(RenderError::scene)?;
        let triangles = tris.iter().map(RtTriangle::from).collect();
        let prims: Vec<PrimInfo> = infos;
        let face_values = channel_names
            .iter()
            .map(|name| {
                let per_mesh: Vec<Option<&[f32]>> = scene
                    .meshes
                    .iter()
                    .map(|m| m.face_channels.iter().find(|c| &c.name == name).map(|c| c.values.as_slice()))
                    .collect();
                prims.iter().map(|p| per_mesh[p.mesh as usize].map_or(0.0, |v| v[p.triangle as usize])).collect()
            })
            .collect();
        tracing::debug!(
            triangles = tris.len(),
            nodes = bvh.nodes.len(),
            ms = start.elapsed().as_secs_f64() * 1e3,
            "built wide bvh"
        );
        Ok(Self { bvh: Some(bvh), triangles, prims, normals, max_material, channel_names, face_values })
    }

    /// Names of the meshes' face channels, in order of first appearance.
    pub fn face_channel_names(&self) -> &[String] {
        &self.channel_names
    }

    /// Value of face channel `channel` (index into [`Self::face_channel_names`]) for the
    /// triangle in BVH slot `slot`.
    pub(crate) fn face_value(&self, channel: usize, slot: u32) -> f32 {
        self.face_values[channel][slot as usize]
    }

    /// Number of triangles in the BVH (zero-area triangles excluded).
    pub fn triangle_count(&self) -> usize {
        self.triangles.len()
    }

    /// Largest material index referenced by any triangle.
    pub(crate) fn max_material(&self) -> Option<u32> {
        self.max_material
    }

    /// Closest triangle hit of `ray` in `[ray.tmin, ray.tmax)`.
    pub(crate) fn intersect(&self, ray: Ray) -> Option<TriangleHit> {
        let (t, slot) = self.bvh.as_ref()?.closest(&ray)?;
        Some(TriangleHit { t, slot })
    }

    /// True when some triangle blocks `ray` in `[ray.tmin, ray.tmax)`.
    pub(crate) fn occluded(&self, ray: Ray) -> bool {
        match &self.bvh {
            Some(bvh) => bvh.occluded(&ray),
            None => false,
        }
    }

    /// Surface geometry of `hit`, which `ray` produced.
    pub(crate) fn surface(&self, ray: &Ray, hit: TriangleHit) -> SurfacePoint {
        let slot = hit.slot as usize;
        let tri = &self.triangles[slot];
        let info = self.prims[slot];
        // RtTriangle stores e1 = v0 - v1, e2 = v2 - v0; its barycentrics (u, v) satisfy
        // P = (1 - u - v) v0 + u v1 + v v2 (obvhs `RtTriangle::compute_barycentric`; the
        // `Triangle` variant of that method is scaled by twice the area and must not be used).
        let uv: Vec2 = tri.compute_barycentric(ray);
        let p: Vec3A = tri.v0 - uv.x * tri.e1 + uv.y * tri.e2;
        let ng = Vec3::from(tri.compute_normal());
        let ns = (info.normals != NO_NORMALS).then(|| {
            let [n0, n1, n2] = self.normals[info.normals as usize];
            (1.0 - uv.x - uv.y) * n0 + uv.x * n1 + uv.y * n2
        });
        let ns = ns.and_then(|n| n.try_normalize()).filter(|n| n.is_finite());
        SurfacePoint { p: Vec3::from(p), ng, ns, mesh: info.mesh, material: info.material, slot: hit.slot }
    }

    /// Original `(mesh, triangle)` of every BVH slot, in BVH order (for tests).
    #[cfg(test)]
    pub(crate) fn slot_origins(&self) -> Vec<(u32, u32)> {
        self.prims.iter().map(|p| (p.mesh, p.triangle)).collect()
    }

    /// The BVH; `None` without triangles.
    pub(crate) fn wide(&self) -> Option<&WideBvh> {
        self.bvh.as_ref()
    }
}

fn invalid(mesh: &TriangleMesh, mesh_index: usize, reason: String) -> RenderError {
    RenderError::InvalidMesh { mesh: mesh.name.clone(), mesh_index, reason }
}

/// Checks one mesh: finite positions and normals, matching normal count, indices in range,
/// a material that exists.
fn validate_mesh(mesh: &TriangleMesh, mesh_index: usize, material_count: usize) -> Result<(), RenderError> {
    let bad = |reason: String| invalid(mesh, mesh_index, reason);
    if mesh.material as usize >= material_count {
        return Err(bad(format!("material index {} out of range ({} materials)", mesh.material, material_count)));
    }
    if let Some((i, p)) = mesh.positions.iter().enumerate().find(|(_, p)| !p.is_finite()) {
        return Err(bad(format!("vertex {i} is not finite: {p}")));
    }
    if let Some(normals) = &mesh.normals {
        if normals.len() != mesh.positions.len() {
            return Err(bad(format!("{} normals for {} vertices", normals.len(), mesh.positions.len())));
        }
        if let Some((i, n)) = normals.iter().enumerate().find(|(_, n)| !n.is_finite()) {
            return Err(bad(format!("normal {i} is not finite: {n}")));
        }
    }
    let count = mesh.positions.len();
    for (t, idx) in mesh.indices.iter().enumerate() {
        if let Some(&i) = idx.iter().find(|&&i| i as usize >= count) {
            return Err(bad(format!("triangle {t} index {i} out of range ({count} vertices)")));
        }
    }
    for (c, channel) in mesh.face_channels.iter().enumerate() {
        if let Some(reason) = crate::film::channel_name_problem(&channel.name) {
            return Err(bad(format!("face channel {c}: {reason}")));
        }
        if mesh.face_channels[..c].iter().any(|o| o.name == channel.name) {
            return Err(bad(format!("face channel `{}` given twice", channel.name)));
        }
        if channel.values.len() != mesh.indices.len() {
            return Err(bad(format!(
                "face channel `{}` has {} values for {} triangles",
                channel.name,
                channel.values.len(),
                mesh.indices.len()
            )));
        }
        if let Some((t, v)) = channel.values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(bad(format!("face channel `{}` value of triangle {t} is not finite: {v}", channel.name)));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use glam::Vec3;

    use super::*;
    use crate::shapes::{empty_scene, floor_quad};

    fn scene_with(mesh: TriangleMesh) -> Scene {
        let mut scene = empty_scene(0.5);
        scene.meshes.push(floor_quad("good", 0.0, 1.0));
        scene.meshes.push(mesh);
        scene
    }

    fn expect_mesh_error(mesh: TriangleMesh, needle: &str) {
        let err = SceneAccel::build(&scene_with(mesh)).unwrap_err();
        let msg = err.to_string();
        assert!(matches!(err, RenderError::InvalidMesh { mesh_index: 1, .. }), "{msg}");
        assert!(msg.contains("`bad`") && msg.contains(needle), "{msg}");
    }

    #[test]
    fn bad_geometry_is_rejected_naming_the_mesh() {
        let base = || TriangleMesh { name: "bad".into(), ..floor_quad("bad", 1.0, 1.0) };
        let mut m = base();
        m.positions[2].y = f32::NAN;
        expect_mesh_error(m, "vertex 2");
        let mut m = base();
        m.positions[0].x = f32::INFINITY;
        expect_mesh_error(m, "vertex 0");
        let mut m = base();
        m.indices[1][2] = 4;
        expect_mesh_error(m, "triangle 1 index 4");
        let mut m = base();
        m.normals = Some(vec![Vec3::Y; 3]);
        expect_mesh_error(m, "3 normals for 4 vertices");
        let mut m = base();
        m.normals = Some(vec![Vec3::Y, Vec3::Y, Vec3::NAN, Vec3::Y]);
        expect_mesh_error(m, "normal 2");
        let mut m = base();
        m.material = 1;
        expect_mesh_error(m, "material index 1");
        let chan = |name: &str, values: Vec<f32>| crate::FaceChannel { name: name.into(), values };
        let mut m = base();
        m.face_channels = vec![chan("check.volume", vec![0.0; 3])];
        expect_mesh_error(m, "has 3 values for 2 triangles");
        let mut m = base();
        m.face_channels = vec![chan("check.volume", vec![0.0, f32::NAN])];
        expect_mesh_error(m, "triangle 1 is not finite");
        let mut m = base();
        m.face_channels = vec![chan("a", vec![0.0; 2]), chan("a", vec![1.0; 2])];
        expect_mesh_error(m, "given twice");
        let mut m = base();
        m.face_channels = vec![chan("Z", vec![0.0; 2])];
        expect_mesh_error(m, "built-in");
    }

    #[test]
    fn empty_and_degenerate_meshes_build() {
        let accel = SceneAccel::build(&empty_scene(0.5)).unwrap();
        assert_eq!(accel.triangle_count(), 0);
        let ray = crate::geometry::make_ray(Vec3::ZERO, Vec3::Y, f32::INFINITY);
        assert!(accel.intersect(ray).is_none() && !accel.occluded(ray));
        let mut m = floor_quad("flat", 0.0, 1.0);
        m.indices.push([0, 0, 1]); // zero area: dropped
        let accel = SceneAccel::build(&scene_with(m)).unwrap();
        assert_eq!(accel.triangle_count(), 4);
    }

    #[test]
    fn hit_point_barycentrics_and_normals() {
        let mut m = floor_quad("q", 2.0, 1.0);
        m.normals = Some(vec![Vec3::Y; 4]);
        let mut scene = empty_scene(0.5);
        scene.meshes.push(m);
        let accel = SceneAccel::build(&scene).unwrap();
        let ray = crate::geometry::make_ray(Vec3::new(0.3, 5.0, -0.4), Vec3::NEG_Y, f32::INFINITY);
        let hit = accel.intersect(ray).unwrap();
        assert!((hit.t - 3.0).abs() < 1e-5);
        let s = accel.surface(&ray, hit);
        assert!((s.p - Vec3::new(0.3, 2.0, -0.4)).length() < 1e-5, "{}", s.p);
        assert!((s.ng.abs() - Vec3::Y).length() < 1e-6);
        assert_eq!(s.ns, Some(Vec3::Y));
        assert!(accel.occluded(ray));
        assert!(!accel.occluded(crate::geometry::make_ray(Vec3::new(0.3, 5.0, -0.4), Vec3::NEG_Y, 2.9)));
    }
}
