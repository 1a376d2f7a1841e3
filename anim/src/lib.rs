//! kinetrace's animation core: rigs, clips, forward kinematics and skinning.
//!
//! The crate knows nothing of rendering, jobs or HTTP. Data flows
//! `Rig + Clip -> (sample) Pose -> (forward_kinematics) world matrices -> (skin) vertices`.
//!
//! Three layers, each using only the ones above it (`tests/architecture.rs` checks that no
//! module cycle forms):
//! * core: [`skeleton`], [`joint`], [`transform`] (the joint tree, joint types, TRS
//!   transforms), [`mesh`], [`material`], [`camera`] (plain data), [`pose`], [`track`] (keyed
//!   curves and their interpolation), [`fk`], [`skinning`], [`deform`] (volume, regions,
//!   intersections);
//! * motion: [`ik`] (solvers and goals), [`mocap`] (BVH motion), [`retarget`], [`motion`]
//!   (motion QA over time: foot slide, floor, pops, jitter), and [`clip`],
//!   the [`Clip`] of every kind (glTF, keyframes, mocap, IK layered on a base clip, retargeted);
//! * rigs: [`rig`] (a skeleton plus skinned meshes and its embedded clips) and [`import`]
//!   (glTF, BVH with a generated capsule skin, the JSON rig), [`load_rig`] choosing by file.

// Core: plain data and the maths on it, no file formats.
pub mod camera;
pub mod deform;
pub mod error;
pub mod fk;
pub mod joint;
pub mod material;
pub mod mesh;
pub mod pose;
pub mod skeleton;
pub mod skinning;
pub mod track;
pub mod transform;
// Motion: solvers and clip kinds, then the `Clip` that names them all.
pub mod clip;
pub mod ik;
pub mod mocap;
pub mod motion;
pub mod retarget;
// Rigs and the importers that build them.
pub mod import;
pub mod rig;

pub use clip::Clip;
pub use error::{Error, ErrorKind, FieldPath, Result};
pub use fk::forward_kinematics;
pub use import::{load_rig, load_rig_in};
pub use joint::{JointKind, JointValue};
pub use mesh::{Influences, SkinnedMesh};
pub use pose::Pose;
pub use rig::{Rig, RigSource};
pub use skeleton::{Joint, Skeleton};
pub use skinning::{SkinnedVertices, Skinning};
pub use transform::Transform;
