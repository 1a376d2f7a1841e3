//! The ray-triangle acceleration structure: an 8-wide BVH over every mesh triangle
//! (`wide_bvh`, built from obvhs' PLOC binary BVH and traversed by our own AVX2 kernels in
//! `wide_traverse`; see there for why obvhs' own CWBVH traversal is not used), and ray streams
//! (`batch`).
//!
//! Skinned meshes deform every frame. [`SceneAccel::update`] follows them: static meshes
//! live in a BVH built once, the others are refitted or rebuilt per frame by a cost model
//! measured in `benches/bvh_update.rs` (module `bvh_update` documents the layers and the
//! policy). [`SceneAccel::build`] always builds from scratch.
//!
//! Every triangle of every mesh has a slot, in mesh order (degenerate ones too: they get a
//! lane that is never hit, see `wide_bvh`, so slots and refits do not depend on which
//! triangles are degenerate on a given frame); the leaves store copies of the triangles in
//! SoA packs, and `surface` recomputes the hit point from the `RtTriangle` of the slot.
//!
//! Determinism (checked, obvhs 0.4.0 with `parallel`): the build is a pure function of its
//! input whatever the rayon thread count. Its parallel passes split work into per-thread
//! chunks, but no pass's result depends on the chunking (per-element costs, the PLOC
//! nearest-neighbour search, min/max AABB unions), and rayon's `par_sort_unstable` is a
//! parallel pdqsort whose element moves do not depend on scheduling. Identical nodes and
//! primitive order from 1- and 2-thread pools are asserted by
//! `render::tests::bvh_build_is_thread_count_independent` (25k triangles, past the 4k-node
//! threshold of the parallel PLOC search); a one-off run with 655k triangles (past every
//! parallel threshold, up to 500k) and 1/2/3/8 threads also matched bit for bit. So the build
//! runs on the caller's pool, no dedicated single-thread pool needed.

use std::time::Instant;

use glam::{Vec2, Vec3, Vec3A};
use obvhs::{ray::Ray, rt_triangle::RtTriangle, triangle::Triangle};

use crate::{RenderError, Scene, TriangleMesh};
use bvh_update::{BvhLayers, BvhUpdate, UpdateHint};
use wide_bvh::is_live;

mod batch;
pub mod bvh_update;
pub(crate) mod frustum;
pub(crate) mod packet;
pub(crate) mod wide_bvh;
mod wide_collapse;
mod wide_layout;
pub(crate) mod wide_traverse;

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
    /// Per texture-coordinate set: index into [`SceneAccel::uvs`], or [`NO_NORMALS`].
    uvs: [u32; 2],
}

/// Marks a vertex without a joint id.
const NO_JOINT: u32 = u32::MAX;

/// The BVHs over all mesh triangles of a scene (static and dynamic layer), brought up to
/// date every frame by [`SceneAccel::update`].
#[derive(Clone, Default)]
pub struct SceneAccel {
    layers: BvhLayers,
    /// Triangles by slot (mesh order, every triangle of every mesh).
    triangles: Vec<RtTriangle>,
    /// Triangles that can be hit (not degenerate).
    live_triangles: usize,
    /// Per slot: the joint ids of its vertices ([`NO_JOINT`] when the mesh has none).
    joints: Vec<[u32; 3]>,
    /// Per-slot provenance.
    prims: Vec<PrimInfo>,
    /// Vertex normals of triangles that have them.
    normals: Vec<[Vec3; 3]>,
    /// Vertex texture coordinates of triangles that have them (both sets).
    uvs: Vec<[Vec2; 3]>,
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
            .field("static_nodes", &self.layers.static_bvh.as_ref().map_or(0, |b| b.nodes.len()))
            .field("dynamic_nodes", &self.layers.dynamic_bvh().map_or(0, |b| b.nodes.len()))
            .finish()
    }
}

/// A closest-hit result on a triangle.
#[derive(Debug, Clone, Copy)]
pub(crate) struct TriangleHit {
    pub(crate) t: f32,
    pub(crate) slot: u32,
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
    /// Joint id of the triangle's vertex with the largest barycentric weight at the hit
    /// (the first of equal weights); `u32::MAX` when the mesh has no joint ids.
    pub(crate) joint: u32,
    /// Interpolated texture coordinates and derivatives of sets 0 and 1, when the mesh has them.
    pub(crate) uv: [Option<SurfaceUv>; 2],
}

/// Texture coordinates at a hit and the triangle's partial derivatives `dp/du`, `dp/dv`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct SurfaceUv {
    pub(crate) uv: Vec2,
    pub(crate) dpdu: Vec3,
    pub(crate) dpdv: Vec3,
}

impl SceneAccel {
    /// Validates the meshes of `scene` and builds the BVHs over their triangles from scratch.
    ///
    /// Fails, naming the mesh, on a non-finite vertex position or normal, a normal or joint
    /// count that differs from the vertex count, an index out of range, or a material index
    /// past `scene.materials`. Zero-area triangles are never hit. A scene without triangles
    /// gives an empty structure (ground, lights and environment still render).
    pub fn build(scene: &Scene) -> Result<SceneAccel, RenderError> {
        let mut accel = SceneAccel::default();
        accel.update(scene, &UpdateHint::default())?;
        Ok(accel)
    }

    /// Brings the structure to `scene` (the next frame of the scene it was built for, or any
    /// other scene): reuses the static layer when its meshes did not change, refits or
    /// rebuilds the dynamic one (see `bvh_update`), and rewrites the per-triangle data.
    /// Validation and errors as in [`SceneAccel::build`]; after an error the structure is
    /// empty.
    pub fn update(&mut self, scene: &Scene, hint: &UpdateHint) -> Result<BvhUpdate, RenderError> {
        let result = self.update_inner(scene, hint);
        if result.is_err() {
            let static_builds = self.layers.static_builds;
            *self = SceneAccel::default();
            self.layers.static_builds = static_builds;
        }
        result
    }

    fn update_inner(&mut self, scene: &Scene, hint: &UpdateHint) -> Result<BvhUpdate, RenderError> {
        let start = Instant::now();
        let mut tris = Vec::new();
        let mut infos = Vec::new();
        let mut normals = Vec::new();
        let mut uvs: Vec<[Vec2; 3]> = Vec::new();
        let mut joints = Vec::new();
        for (mesh_index, mesh) in scene.meshes.iter().enumerate() {
            validate_mesh(mesh, mesh_index, scene.materials.len())?;
            let bad = |reason: String| invalid(mesh, mesh_index, reason);
            let mesh_id = u32::try_from(mesh_index).map_err(|_| bad("too many meshes".into()))?;
            for (tri_index, idx) in mesh.indices.iter().enumerate() {
                let [a, b, c] = idx.map(|i| mesh.positions[i as usize]);
                let normal_slot = match &mesh.normals {
                    Some(n) => {
                        normals.push(idx.map(|i| n[i as usize]));
                        u32::try_from(normals.len() - 1).map_err(|_| bad("too many triangles".into()))?
                    }
                    None => NO_NORMALS,
                };
                let mut uv_slots = [NO_NORMALS; 2];
                for (set, coords) in [&mesh.uvs, &mesh.uvs1].into_iter().enumerate() {
                    if let Some(c) = coords {
                        uvs.push(idx.map(|i| c[i as usize]));
                        uv_slots[set] = u32::try_from(uvs.len() - 1).map_err(|_| bad("too many triangles".into()))?;
                    }
                }
                joints.push(match &mesh.vertex_joints {
                    Some(j) => idx.map(|i| j[i as usize]),
                    None => [NO_JOINT; 3],
                });
                tris.push(Triangle { v0: a.into(), v1: b.into(), v2: c.into() });
                infos.push(PrimInfo {
                    mesh: mesh_id,
                    triangle: u32::try_from(tri_index).map_err(|_| bad("too many triangles".into()))?,
                    material: mesh.material,
                    normals: normal_slot,
                    uvs: uv_slots,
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
        let update = self.layers.update(scene, &tris, hint)?;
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
        self.live_triangles = tris.iter().filter(|t| is_live(t)).count();
        self.triangles = tris.iter().map(RtTriangle::from).collect();
        self.joints = joints;
        self.prims = prims;
        self.normals = normals;
        self.uvs = uvs;
        self.max_material = max_material;
        self.channel_names = channel_names;
        self.face_values = face_values;
        let update = BvhUpdate { total_ms: start.elapsed().as_secs_f64() * 1e3, ..update };
        tracing::debug!(
            triangles = tris.len(),
            dynamic = ?update.dynamic,
            static_layer = ?update.static_layer,
            sah_ratio = update.sah_ratio,
            ms = update.total_ms,
            "updated bvh"
        );
        Ok(update)
    }

    /// Times the static layer has been built (tests and reports).
    pub fn static_builds(&self) -> u64 {
        self.layers.static_builds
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

    /// Number of triangles that can be hit (zero-area triangles excluded).
    pub fn triangle_count(&self) -> usize {
        self.live_triangles
    }

    /// Largest material index referenced by any triangle.
    pub(crate) fn max_material(&self) -> Option<u32> {
        self.max_material
    }

    /// Closest triangle hit of `ray` in `[ray.tmin, ray.tmax]`: the smallest `(t, slot)` over
    /// both layers (static first, then the dynamic layer with the ray shortened to it).
    pub(crate) fn intersect(&self, ray: Ray) -> Option<TriangleHit> {
        let mut best = None;
        if let Some(bvh) = &self.layers.static_bvh {
            best = bvh.closest_within(&ray, best);
        }
        if let Some(bvh) = self.layers.dynamic_bvh() {
            best = bvh.closest_within(&ray, best);
        }
        best.map(|(t, slot)| TriangleHit { t, slot })
    }

    /// True when some triangle blocks `ray` in `[ray.tmin, ray.tmax]`.
    pub(crate) fn occluded(&self, ray: Ray) -> bool {
        self.layers.dynamic_bvh().is_some_and(|b| b.occluded(&ray))
            || self.layers.static_bvh.as_ref().is_some_and(|b| b.occluded(&ray))
    }

    /// Distance to the closest triangle hit from `origin` along unit `direction` within
    /// `[0, tmax]`, single ray, no reordering (benchmarks and tools; renders go through the
    /// tracer).
    pub fn closest_hit_distance(&self, origin: Vec3, direction: Vec3, tmax: f32) -> Option<f32> {
        self.intersect(Ray::new(origin.into(), direction.into(), 0.0, tmax)).map(|h| h.t)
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
        let weights = [1.0 - uv.x - uv.y, uv.x, uv.y];
        let dominant = (1..3).fold(0, |best, k| if weights[k] > weights[best] { k } else { best });
        let joint = self.joints[slot][dominant];
        let tex = [self.surface_uv(hit.slot, 0, uv), self.surface_uv(hit.slot, 1, uv)];
        SurfacePoint {
            p: Vec3::from(p),
            ng,
            ns,
            mesh: info.mesh,
            material: info.material,
            slot: hit.slot,
            joint,
            uv: tex,
        }
    }

    /// Texture coordinates of set `set` at barycentrics `bary` of the triangle in `slot`, and
    /// the triangle's `dp/du`, `dp/dv`; `None` when its mesh has no such set.
    ///
    /// pbrt-v4 §6.5.3: with `duv02 = uv0 - uv2`, `duv12 = uv1 - uv2`, `dp02 = p0 - p2`,
    /// `dp12 = p1 - p2`, solving `dp02 = duv02.u dpdu + duv02.v dpdv` (and the same for 12)
    /// gives `dpdu = (duv12.v dp02 - duv02.v dp12) / det`, `dpdv = (duv02.u dp12 - duv12.u
    /// dp02) / det`, `det = duv02.u duv12.v - duv02.v duv12.u`. When the coordinates are
    /// degenerate (`det` ~ 0) any frame around the geometric normal is used.
    pub(crate) fn surface_uv(&self, slot: u32, set: usize, bary: Vec2) -> Option<SurfaceUv> {
        let info = self.prims[slot as usize];
        let i = info.uvs[set];
        if i == NO_NORMALS {
            return None;
        }
        let [t0, t1, t2] = self.uvs[i as usize];
        let uv = (1.0 - bary.x - bary.y) * t0 + bary.x * t1 + bary.y * t2;
        let [p0, p1, p2] = self.slot_vertices(slot);
        let (duv02, duv12) = (t0 - t2, t1 - t2);
        let (dp02, dp12) = (p0 - p2, p1 - p2);
        let det = duv02.x * duv12.y - duv02.y * duv12.x;
        let inv = 1.0 / det;
        let dpdu = (duv12.y * dp02 - duv02.y * dp12) * inv;
        let dpdv = (duv02.x * dp12 - duv12.x * dp02) * inv;
        let (dpdu, dpdv) =
            if det.abs() < 1e-12 || !dpdu.is_finite() || !dpdv.is_finite() || dpdu.cross(dpdv) == Vec3::ZERO {
                let ng = (p1 - p0).cross(p2 - p0).normalize_or(Vec3::Y);
                let f = crate::geometry::Frame::from_normal(ng);
                (f.t, f.b)
            } else {
                (dpdu, dpdv)
            };
        Some(SurfaceUv { uv, dpdu, dpdv })
    }

    /// Number of triangle slots (degenerate ones included).
    pub(crate) fn slot_count(&self) -> usize {
        self.triangles.len()
    }

    /// World-space vertices `v0, v1, v2` of the triangle in `slot`.
    pub(crate) fn slot_vertices(&self, slot: u32) -> [Vec3; 3] {
        // RtTriangle: e1 = v0 - v1, e2 = v2 - v0.
        let t = &self.triangles[slot as usize];
        [Vec3::from(t.v0), Vec3::from(t.v0 - t.e1), Vec3::from(t.v0 + t.e2)]
    }

    /// Material index of the triangle in `slot`.
    pub(crate) fn slot_material(&self, slot: u32) -> u32 {
        self.prims[slot as usize].material
    }

    /// Original `(mesh, triangle)` of every BVH slot, in BVH order (for tests).
    #[cfg(test)]
    pub(crate) fn slot_origins(&self) -> Vec<(u32, u32)> {
        self.prims.iter().map(|p| (p.mesh, p.triangle)).collect()
    }

    /// The dynamic BVH (everything for a scene without static meshes); `None` without one.
    #[cfg(test)]
    pub(crate) fn wide(&self) -> Option<&wide_bvh::WideBvh> {
        self.layers.dynamic_bvh()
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
    for (set, coords) in [&mesh.uvs, &mesh.uvs1].into_iter().enumerate() {
        let Some(c) = coords else { continue };
        if c.len() != mesh.positions.len() {
            return Err(bad(format!(
                "{} texture coordinates (set {set}) for {} vertices",
                c.len(),
                mesh.positions.len()
            )));
        }
        if let Some((i, t)) = c.iter().enumerate().find(|(_, t)| !t.is_finite()) {
            return Err(bad(format!("texture coordinate {i} (set {set}) is not finite: {t}")));
        }
    }
    if let Some(normals) = &mesh.normals {
        if normals.len() != mesh.positions.len() {
            return Err(bad(format!("{} normals for {} vertices", normals.len(), mesh.positions.len())));
        }
        if let Some((i, n)) = normals.iter().enumerate().find(|(_, n)| !n.is_finite()) {
            return Err(bad(format!("normal {i} is not finite: {n}")));
        }
    }
    if let Some(joints) = &mesh.vertex_joints
        && joints.len() != mesh.positions.len()
    {
        return Err(bad(format!("{} vertex joints for {} vertices", joints.len(), mesh.positions.len())));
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
mod tests;
