//! Deformation checks: measurements of a skinned mesh that flag bad deformation.
//!
//! * [`volume`]: enclosed volume by the divergence theorem, and the closed parts of a mesh.
//! * [`cells`]: volumes of a face partition, each cell closed at its cuts (they add up).
//! * [`local`]: per-joint-region volume (slabs closed at their cuts) and bone cross-sections.
//! * [`intersect`]: self-intersection, mesh-mesh intersection and ground penetration, with
//!   the [`bvh`] broad phase and the exact [`tritri`] narrow phase.
//! * [`segment`]: the length of the segment where two triangles cross (intersection severity).
//! * `testmesh` (feature `test-fixtures`, for tests and benches only): a two-bone tube, the
//!   subject of the candy-wrapper and elbow experiments.

pub mod bvh;
pub mod cells;
pub mod intersect;
pub mod local;
pub mod segment;
#[cfg(any(test, feature = "test-fixtures"))]
pub mod testmesh;
pub mod tritri;
pub mod volume;

pub use intersect::{MeshBvh, RestTree, Welding, below_ground, mesh_intersections, self_intersections};
pub use local::{LocalRegions, RegionMeasure};
pub use volume::{Parts, boundary_edge_count, signed_volume, signed_volume_of};
