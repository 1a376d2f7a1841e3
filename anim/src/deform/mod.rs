//! Deformation checks: measurements of a skinned mesh that flag bad deformation.

pub mod volume;

pub use volume::{boundary_edge_count, signed_volume};
