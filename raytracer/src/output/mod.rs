//! Writing films to disk: OpenEXR with AOVs, and tone-mapped PNG previews. Every file is
//! written to a temporary sibling and renamed into place.

pub mod atomic;
pub mod exr;
pub mod png;
