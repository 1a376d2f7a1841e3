//! The two BVH layers of a [`SceneAccel`](crate::SceneAccel) and how they follow the scene
//! from frame to frame.
//!
//! * **Static layer**: the triangles of meshes flagged [`TriangleMesh::is_static`](crate::TriangleMesh::is_static). Built
//!   once, and reused as long as those meshes keep their triangles and their exact (bitwise)
//!   vertex positions; if a mesh flagged static does move, the layer is rebuilt, so the flag
//!   can cost time but never correctness.
//! * **Dynamic layer**: everything else, refitted or rebuilt every frame.
//!
//! Slots (the ids in the BVH lanes, for [`SceneAccel::face_value`](crate::SceneAccel) and the
//! per-triangle data) are global: triangle `i` of mesh `m` is slot `sum(len(indices of meshes
//! before m)) + i` in both layers, degenerate triangles included (see `wide_bvh`), so equal
//! topology means equal slots and a refit needs no remapping.
//!
//! ## Refit or rebuild (per frame, from measurements)
//!
//! When the dynamic meshes keep their triangles (same meshes, same index buffers, same
//! static flags) the dynamic tree is refitted first (`wide_bvh::WideBvh::refit`, about a
//! tenth of a rebuild) and its SAH cost `c` compared with the cost `c0` it had right after
//! its last rebuild. A refitted tree traces slower in proportion to how much its boxes grew;
//! `benches/bvh_update.rs` measured the incoherent trace-time increase after refit against
//! a fresh rebuild as roughly `SLOWDOWN_PER_SAH * (c / c0 - 1)` (see [`SLOWDOWN_PER_SAH`]).
//! Measured there (81,920 triangles, one thread, CPU time on a loaded 2-core VM): rebuild
//! 36-40 ms, refit 2.0-2.3 ms, plus about 4 ms per frame for the per-triangle data that
//! both rewrite. So with a frame tracing for `T` ms a refit is kept while
//! `0.8 (c / c0 - 1) T < 40`: up to a ratio of about 1.25 for `T` = 200 ms, 1.025 for 2 s.
//! Keeping the refit costs that fraction of the frame's trace time; rebuilding costs one
//! rebuild (the refit is already paid). So the layer is rebuilt when
//!
//! ```text
//! d > MAX_SAH_RATIO - 1, or
//! SLOWDOWN_PER_SAH * d * trace_ms > rebuild_ms,    with d = max(c / c0, c0 / c) - 1
//! ```
//!
//! with `rebuild_ms` the fastest measured rebuild of the layer and `trace_ms` the render
//! time of the previous frame ([`UpdateHint::previous_trace_ms`]), divided by the slowdown
//! that frame itself was predicted to have, so it estimates the trace time on a fresh tree.
//! Without a trace time only the ratio cap applies. The render time includes shading, so
//! applying the traversal slowdown to all of it overstates the cost of a refit (the policy
//! errs toward rebuilding).
//!
//! Why both directions: the SAH cost is normalised by the root box, so it also moves when the
//! geometry itself gets cheaper or dearer to trace (in the bench a tree rebuilt on the bent
//! arm costs 0.86-1.10 times the rest-pose tree). A ratio below one therefore does not mean
//! the refitted tree is good, only that the mesh moved; on the leg-walk example the refitted
//! cost fell to 0.77 of the post-rebuild cost over a stride. The measured slope is applied to
//! the size of the move either way, which is conservative for the `c < c0` side (not measured
//! separately).
//!
//! Determinism: the choice depends on history (and on measured times), but the hits do not:
//! the closest hit is the smallest `(t, slot)` over all triangles (`wide_traverse`), and a
//! triangle's `t` comes from its pack data alone, which refit and rebuild write identically.

use std::time::Instant;

use obvhs::triangle::Triangle;

use super::wide_bvh::WideBvh;
use crate::{RenderError, Scene};

/// Measured relative increase of incoherent trace time per unit of SAH-ratio increase of a
/// refitted tree: the least-squares slope through the origin of the bench's points with
/// ratios up to 1.36 (`benches/bvh_update.rs`, 81,920 triangles bent 5-90 degrees: ratio
/// 1.029 -> +0.5 %, 1.062 -> +5.0 %, 1.114 -> +5.8 %, 1.145 -> +10.5 %, 1.172 -> +17.3 %,
/// 1.194 -> +17.7 %, 1.359 -> +27.7 %; the noise floor of the measurement is about 4 %).
pub const SLOWDOWN_PER_SAH: f64 = 0.8;

/// Rebuild whatever the timings say once the refitted tree's SAH cost exceeds its
/// post-rebuild cost by this factor: there the measured trace slowdown passes 25 %, which a
/// refit (a tenth of a rebuild) repays only for frames that trace for less than about four
/// rebuild times. Matters mostly for the first frame after a rebuild without a trace time.
pub const MAX_SAH_RATIO: f32 = 1.3;

/// What the caller knows that helps choose between refit and rebuild.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct UpdateHint {
    /// Milliseconds the previous frame spent rendering with this accelerator.
    pub previous_trace_ms: Option<f64>,
    /// Whether the dynamic layer may be refitted, rebuilt, or chosen by the cost model (default).
    pub mode: UpdateMode,
}

/// How the dynamic layer may be updated.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum UpdateMode {
    /// Refit or rebuild by the cost model (module docs).
    #[default]
    Auto,
    /// Refit whenever the topology allows it (benchmarks, tests).
    AlwaysRefit,
    /// Always rebuild.
    AlwaysRebuild,
}

/// What happened to the dynamic layer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DynamicUpdate {
    /// Built from scratch (first frame, new topology, or the refit was too poor).
    Rebuild,
    /// Refitted to the new positions.
    Refit,
    /// There are no dynamic triangles.
    None,
}

/// What happened to the static layer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StaticUpdate {
    /// Built from the static meshes: the first update, new topology, or a static mesh that moved
    /// after all.
    Built,
    /// The tree from an earlier update was kept: the static meshes are bitwise unchanged.
    Reused,
    /// There are no static triangles.
    None,
}

/// The outcome of one [`SceneAccel::update`](crate::SceneAccel::update).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BvhUpdate {
    /// What happened to the dynamic (per-frame) layer.
    pub dynamic: DynamicUpdate,
    /// What happened to the static layer (meshes flagged
    /// [`TriangleMesh::is_static`](crate::TriangleMesh::is_static)).
    pub static_layer: StaticUpdate,
    /// SAH cost of the dynamic tree over its cost right after its last rebuild, as measured
    /// before the decision (1 after a plain rebuild, `None` without a dynamic layer).
    pub sah_ratio: Option<f32>,
    /// SAH cost of the dynamic tree as it is now (after the update; see `wide_bvh`).
    pub sah_cost: Option<f32>,
    /// Milliseconds of refitting (0 when no refit was tried).
    pub refit_ms: f64,
    /// Milliseconds of rebuilding the dynamic layer (0 when kept).
    pub rebuild_ms: f64,
    /// Milliseconds of building the static layer (0 when reused).
    pub static_ms: f64,
    /// Milliseconds of the whole update (per-triangle data included).
    pub total_ms: f64,
    /// Triangles in the dynamic layer.
    pub dynamic_triangles: usize,
    /// Triangles in the static layer.
    pub static_triangles: usize,
}

/// The dynamic layer and what the policy remembers about it.
#[derive(Clone)]
struct DynamicLayer {
    bvh: WideBvh,
    /// SAH cost right after the last rebuild.
    base_sah: f32,
    /// Milliseconds a rebuild takes: the fastest rebuild since the topology last changed.
    rebuild_ms: f64,
    /// Predicted relative slowdown of the last frame's tree (0 after a rebuild).
    predicted_slowdown: f64,
}

/// Per mesh: what must stay equal for slots (and so a refit) to stay valid.
#[derive(Clone)]
struct MeshTopology {
    indices: Vec<[u32; 3]>,
    is_static: bool,
}

/// Both layers and the topology they were built for.
#[derive(Clone, Default)]
pub(crate) struct BvhLayers {
    pub(crate) static_bvh: Option<WideBvh>,
    /// The static triangles (by static slot order) the static layer was built from.
    static_tris: Vec<Triangle>,
    dynamic: Option<DynamicLayer>,
    topology: Vec<MeshTopology>,
    /// Times the static layer was built.
    pub(crate) static_builds: u64,
}

/// How far the SAH ratio is from 1 in either direction: `max(r, 1 / r) - 1` (module docs).
fn sah_deviation(ratio: f32) -> f32 {
    if ratio > 0.0 { ratio.max(1.0 / ratio) - 1.0 } else { f32::INFINITY }
}

fn ms_since(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

/// Whether the triangles of `a` equal those of `b` bit for bit.
fn same_bits<'a>(a: impl ExactSizeIterator<Item = &'a Triangle>, b: &[Triangle]) -> bool {
    let bits = |t: &Triangle| [t.v0, t.v1, t.v2].map(|v| v.to_array().map(f32::to_bits));
    a.len() == b.len() && a.zip(b).all(|(x, y)| bits(x) == bits(y))
}

impl BvhLayers {
    /// The dynamic tree, if any.
    pub(crate) fn dynamic_bvh(&self) -> Option<&WideBvh> {
        self.dynamic.as_ref().map(|d| &d.bvh)
    }

    /// Brings both layers to `tris` (every triangle of `scene`, by slot). `Err` names a size
    /// limit of the BVH encoding; the layers are then empty.
    pub(crate) fn update(
        &mut self,
        scene: &Scene,
        tris: &[Triangle],
        hint: &UpdateHint,
    ) -> Result<BvhUpdate, RenderError> {
        let result = self.update_inner(scene, tris, hint);
        if result.is_err() {
            *self = BvhLayers { static_builds: self.static_builds, ..BvhLayers::default() };
        }
        result
    }

    fn update_inner(&mut self, scene: &Scene, tris: &[Triangle], hint: &UpdateHint) -> Result<BvhUpdate, RenderError> {
        let start = Instant::now();
        let same_topology = self.topology.len() == scene.meshes.len()
            && self
                .topology
                .iter()
                .zip(&scene.meshes)
                .all(|(t, m)| t.is_static == m.is_static && t.indices == m.indices);
        if !same_topology {
            self.topology = scene
                .meshes
                .iter()
                .map(|m| MeshTopology { indices: m.indices.clone(), is_static: m.is_static })
                .collect();
        }
        // Slots of each layer, ascending.
        let (mut static_slots, mut dynamic_slots) = (Vec::new(), Vec::new());
        let mut slot = 0u32;
        for m in &scene.meshes {
            let n = m.indices.len() as u32;
            let range = slot..slot + n;
            if m.is_static {
                static_slots.extend(range)
            } else {
                dynamic_slots.extend(range)
            }
            slot += n;
        }

        let mut static_ms = 0.0;
        let static_layer = if static_slots.is_empty() {
            self.static_bvh = None;
            self.static_tris.clear();
            StaticUpdate::None
        } else if same_topology
            && self.static_bvh.is_some()
            && same_bits(static_slots.iter().map(|&s| &tris[s as usize]), &self.static_tris)
        {
            StaticUpdate::Reused
        } else {
            let t = Instant::now();
            let static_tris: Vec<Triangle> = static_slots.iter().map(|&s| tris[s as usize]).collect();
            self.static_bvh = Some(WideBvh::build(&static_tris, &static_slots)?);
            self.static_tris = static_tris;
            self.static_builds += 1;
            static_ms = ms_since(t);
            StaticUpdate::Built
        };

        let (mut refit_ms, mut rebuild_ms, mut sah_ratio, mut sah_cost) = (0.0, 0.0, None, None);
        let dynamic = if dynamic_slots.is_empty() {
            self.dynamic = None;
            DynamicUpdate::None
        } else {
            let mut kind = DynamicUpdate::Rebuild;
            if same_topology
                && hint.mode != UpdateMode::AlwaysRebuild
                && let Some(layer) = self.dynamic.as_mut()
            {
                let t = Instant::now();
                let sah = layer.bvh.refit(tris);
                refit_ms = ms_since(t);
                let ratio = sah / layer.base_sah;
                sah_ratio = Some(ratio);
                sah_cost = Some(sah);
                let deviation = sah_deviation(ratio);
                let slowdown = SLOWDOWN_PER_SAH * f64::from(deviation);
                let too_slow = hint.previous_trace_ms.is_some_and(|trace| {
                    let fresh_trace = trace / (1.0 + layer.predicted_slowdown);
                    slowdown * fresh_trace > layer.rebuild_ms
                });
                let keep = deviation.is_finite() && deviation <= MAX_SAH_RATIO - 1.0 && !too_slow;
                if keep || hint.mode == UpdateMode::AlwaysRefit {
                    layer.predicted_slowdown = slowdown;
                    kind = DynamicUpdate::Refit;
                }
            }
            if kind == DynamicUpdate::Rebuild {
                let t = Instant::now();
                let dyn_tris: Vec<Triangle> = dynamic_slots.iter().map(|&s| tris[s as usize]).collect();
                let bvh = WideBvh::build(&dyn_tris, &dynamic_slots)?;
                rebuild_ms = ms_since(t);
                let base_sah = bvh.sah_cost();
                // Same triangles, same work: the fastest rebuild seen is the least disturbed
                // estimate (the first one also pays for warming caches and the thread pool).
                let estimate = match (&self.dynamic, same_topology) {
                    (Some(old), true) => old.rebuild_ms.min(rebuild_ms),
                    _ => rebuild_ms,
                };
                self.dynamic = Some(DynamicLayer { bvh, base_sah, rebuild_ms: estimate, predicted_slowdown: 0.0 });
                sah_ratio = sah_ratio.or(Some(1.0));
                sah_cost = Some(base_sah);
            }
            kind
        };
        Ok(BvhUpdate {
            dynamic,
            static_layer,
            sah_ratio,
            sah_cost,
            refit_ms,
            rebuild_ms,
            static_ms,
            total_ms: ms_since(start),
            dynamic_triangles: dynamic_slots.len(),
            static_triangles: static_slots.len(),
        })
    }
}

#[cfg(test)]
mod tests;
