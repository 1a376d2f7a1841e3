//! Forward kinematics: local joint transforms to world (model-space) matrices.
//!
//! `world[i] = world[parent(i)] * local[i]`, one pass in joint order thanks to the
//! skeleton's topological ordering (the lecture's chain of transforms T_1 T_2 ... T_n).

use glam::DAffine3;

use crate::skeleton::Skeleton;
use crate::transform::Transform;

/// Computes world matrices for every joint. `root` places the whole skeleton (identity for
/// a rig whose roots are already in world space).
pub fn forward_kinematics(skeleton: &Skeleton, local: &[Transform], root: DAffine3, world: &mut Vec<DAffine3>) {
    assert_eq!(local.len(), skeleton.len(), "local pose has the wrong number of joints");
    world.clear();
    world.reserve(local.len());
    for (i, joint) in skeleton.joints().iter().enumerate() {
        let parent = match joint.parent {
            Some(p) => world[p],
            None => root,
        };
        world.push(parent * local[i].to_affine());
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::joint::JointKind;
    use crate::skeleton::Joint;
    use glam::{DQuat, DVec3};

    #[test]
    fn two_link_chain_matches_the_lecture_formula() {
        // Planar 2-link arm: p = (l1 cos t1 + l2 cos(t1+t2), l1 sin t1 + l2 sin(t1+t2)).
        let (l1, l2, t1, t2) = (1.0, 0.5, 0.3, 0.8);
        let joints = vec![
            Joint { name: "shoulder".into(), parent: None, rest: Transform::IDENTITY, kind: JointKind::Fixed },
            Joint {
                name: "elbow".into(),
                parent: Some(0),
                rest: Transform::from_translation(DVec3::X * l1),
                kind: JointKind::Fixed,
            },
            Joint {
                name: "hand".into(),
                parent: Some(1),
                rest: Transform::from_translation(DVec3::X * l2),
                kind: JointKind::Fixed,
            },
        ];
        let skeleton = Skeleton::new(joints).unwrap();
        let mut local = skeleton.rest_pose();
        local[0].rotation = DQuat::from_rotation_z(t1);
        local[1].rotation = DQuat::from_rotation_z(t2);
        let mut world = Vec::new();
        forward_kinematics(&skeleton, &local, DAffine3::IDENTITY, &mut world);
        let p = world[2].translation;
        let expected = DVec3::new(l1 * t1.cos() + l2 * (t1 + t2).cos(), l1 * t1.sin() + l2 * (t1 + t2).sin(), 0.0);
        assert!((p - expected).length() < 1e-12);
    }
}
