//! kinetrace's animation core: rigs, clips, forward kinematics and skinning.
//!
//! The crate knows nothing of rendering, jobs or HTTP. Data flows
//! `Rig + Clip -> (sample) Pose -> (forward_kinematics) world matrices -> (skin) vertices`.
//!
//! * [`skeleton`], [`joint`], [`transform`]: the joint tree, joint types, TRS transforms.
//! * [`clip`]: glTF animations, JSON keyframe clips, the sampling of keyed tracks.
//! * [`mocap`]: Biovision BVH files.
//! * [`rig`]: a skeleton plus skinned meshes, loaded from glTF, BVH or a JSON rig.
//! * [`fk`], [`skinning`]: evaluating a pose.

pub mod capsule;
pub mod clip;
pub mod deform;
pub mod error;
pub mod fk;
pub mod gltf_camera;
pub mod gltf_material;
pub mod gltf_rig;
pub mod ik;
pub mod joint;
pub mod mesh;
pub mod mocap;
pub mod retarget;
pub mod rig;
pub mod rig_json;
pub mod skeleton;
pub mod skinning;
pub mod transform;

pub use clip::{Clip, Pose};
pub use error::{Error, Result};
pub use fk::forward_kinematics;
pub use joint::{JointKind, JointValue};
pub use mesh::{Influences, SkinnedMesh};
pub use rig::{Rig, RigSource};
pub use skeleton::{Joint, Skeleton};
pub use skinning::{SkinnedVertices, Skinning};
pub use transform::Transform;
