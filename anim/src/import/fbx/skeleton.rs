//! The FBX node tree as kinetrace's joint tree: every node below ufbx's synthetic root is a
//! joint (bones, limb nodes, nulls, mesh and camera nodes alike, as glTF nodes are), in depth-
//! first order so parents come before children.
//!
//! A joint's rest transform is its node's local transform as ufbx evaluates it without
//! animation (`Lcl Translation/Rotation/Scaling` with pre/post rotation, rotation order,
//! pivots and offsets folded into one translation-rotation-scale), already in kinetrace's
//! axes and unit (see `scene`).

use glam::{DAffine3, DQuat, DVec3};

use crate::error::{Error, Result};
use crate::joint::JointKind;
use crate::skeleton::{Joint, Skeleton, uniquify_names};
use crate::transform::Transform;

/// The skeleton and where each ufbx node (by `typed_id`) went.
pub(crate) struct NodeTree {
    pub(crate) skeleton: Skeleton,
    /// Joint index of `scene.nodes[typed_id]`; `None` for the root node.
    pub(crate) joint_of_node: Vec<Option<usize>>,
    /// `typed_id` of each joint's node.
    pub(crate) node_of_joint: Vec<usize>,
}

/// A ufbx transform as kinetrace's.
pub(crate) fn transform(t: &ufbx::Transform) -> Transform {
    Transform {
        translation: vec3(t.translation),
        rotation: DQuat::from_xyzw(t.rotation.x, t.rotation.y, t.rotation.z, t.rotation.w),
        scale: vec3(t.scale),
    }
}

/// A ufbx vector as glam's.
pub(crate) fn vec3(v: ufbx::Vec3) -> DVec3 {
    DVec3::new(v.x, v.y, v.z)
}

/// A ufbx 3x4 matrix (columns m_0, m_1, m_2 the axes, m_3 the translation) as glam's.
pub(crate) fn affine(m: &ufbx::Matrix) -> DAffine3 {
    DAffine3::from_cols(
        DVec3::new(m.m00, m.m10, m.m20),
        DVec3::new(m.m01, m.m11, m.m21),
        DVec3::new(m.m02, m.m12, m.m22),
        DVec3::new(m.m03, m.m13, m.m23),
    )
}

/// Builds the joint tree. Fails on a node reached twice (a cycle or a node with two
/// parents: ufbx's connection resolution prevents both, checked here all the same), a
/// non-finite transform, or a rotation that is not a unit quaternion.
pub(crate) fn read_nodes(scene: &ufbx::Scene) -> Result<NodeTree> {
    let n = scene.nodes.len();
    let mut joint_of_node: Vec<Option<usize>> = vec![None; n];
    let mut order: Vec<(usize, Option<usize>)> = Vec::with_capacity(n);
    let root = scene.root_node.element.typed_id as usize;
    let mut visited = vec![false; n];
    let mut stack: Vec<(usize, Option<usize>)> = Vec::new();
    let push_children = |stack: &mut Vec<(usize, Option<usize>)>, node: &ufbx::Node, parent: Option<usize>| {
        stack.extend(node.children.iter().rev().map(|c| (c.element.typed_id as usize, parent)));
    };
    visited[root] = true;
    push_children(&mut stack, &scene.root_node, None);
    while let Some((id, parent)) = stack.pop() {
        let node = scene.nodes.get(id).ok_or_else(|| Error::new(format!("node {id} is not in the scene")))?;
        if std::mem::replace(&mut visited[id], true) {
            return Err(Error::new(format!(
                "node '{}' is reached twice: the node hierarchy has a cycle or a node with two parents",
                node.element.name
            )));
        }
        let me = order.len();
        joint_of_node[id] = Some(me);
        order.push((id, parent));
        push_children(&mut stack, node, Some(me));
    }
    let mut names: Vec<String> = order
        .iter()
        .map(|&(id, _)| {
            let name = &scene.nodes[id].element.name;
            if name.is_empty() { format!("node{id}") } else { name.to_string() }
        })
        .collect();
    uniquify_names(&mut names);
    let mut joints = Vec::with_capacity(order.len());
    for (&(id, parent), name) in order.iter().zip(names) {
        let rest = transform(&scene.nodes[id].local_transform);
        if !rest.is_finite() {
            return Err(Error::new(format!("node '{name}' has a non-finite transform")));
        }
        let len = rest.rotation.length();
        if (len - 1.0).abs() > 1e-6 {
            return Err(Error::new(format!("node '{name}': rotation has length {len}, not a rotation")));
        }
        joints.push(Joint { name, parent, rest, kind: JointKind::Free });
    }
    let node_of_joint = order.iter().map(|&(id, _)| id).collect();
    Ok(NodeTree { skeleton: Skeleton::new(joints)?, joint_of_node, node_of_joint })
}
