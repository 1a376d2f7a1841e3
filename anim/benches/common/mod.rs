//! A 4-influence skinned tube on a chain of joints, for the skinning and deformation benches.

use glam::{DAffine3, DQuat, DVec3};
use kinetrace_anim::deform::testmesh::{Tube, tube};
use kinetrace_anim::mesh::{Influences, SkinnedMesh};

/// Joints in the bench chain, one unit apart along x.
pub(crate) const JOINTS: usize = 8;

/// A tube of `rings x segments` vertices along x (length 8) on a chain of `JOINTS` joints one
/// unit apart; every vertex has four influences, weighted by a smooth kernel of its distance
/// to the four nearest joints.
pub(crate) fn chain_tube(rings: usize, segments: usize) -> SkinnedMesh {
    let t = Tube { length: JOINTS as f32, radius: 0.4, rings, segments };
    let (positions, indices) = tube(&t);
    let lists: Vec<Vec<(u16, f32)>> = positions
        .iter()
        .map(|p| {
            let x = p.x - 0.5;
            let first = (x.floor() as i32 - 1).clamp(0, JOINTS as i32 - 4) as usize;
            (first..first + 4)
                .map(|j| {
                    let d = (x - j as f32).abs();
                    (j as u16, (1.0 / (1.0 + 4.0 * d * d)).max(1e-3))
                })
                .collect()
        })
        .collect();
    let (influences, _) = Influences::from_lists(&lists, 10.0);
    let normals = positions.iter().map(|p| glam::Vec3::new(0.0, p.y, p.z).normalize_or_zero()).collect();
    SkinnedMesh {
        name: "chain".into(),
        positions,
        normals: Some(normals),
        indices,
        influences,
        joints: (0..JOINTS).collect(),
        inverse_bind: (0..JOINTS).map(|j| DAffine3::from_translation(DVec3::new(-(j as f64), 0.0, 0.0))).collect(),
        ..Default::default()
    }
}

/// World matrices of the chain with every joint bent by `bend` about z and twisted by
/// `twist` about x, relative to its parent.
pub(crate) fn chain_pose(bend: f64, twist: f64) -> Vec<DAffine3> {
    let mut world = Vec::with_capacity(JOINTS);
    let local = DQuat::from_rotation_z(bend) * DQuat::from_rotation_x(twist);
    for j in 0..JOINTS {
        let m = if j == 0 {
            DAffine3::IDENTITY
        } else {
            world[j - 1] * DAffine3::from_rotation_translation(local, DVec3::X)
        };
        world.push(m);
    }
    world
}

/// A rayon pool of two threads: the speed goals are for two cores.
pub(crate) fn two_cores() -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new().num_threads(2).build().expect("two threads")
}
