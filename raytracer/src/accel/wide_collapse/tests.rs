use std::time::Duration;

use glam::Vec3A;
use obvhs::{BvhBuildParams, bvh2::builder::build_bvh2_from_tris, triangle::Triangle};

use super::*;

/// The triangles of `fixtures::icosphere` (also used by `wide_bvh`'s tests of the plan).
pub(in crate::accel) fn icosphere(subdivisions: u32) -> Vec<Triangle> {
    let m = crate::fixtures::icosphere("s", glam::Vec3::ZERO, 1.0, subdivisions, false);
    m.indices
        .iter()
        .map(|i| {
            let [a, b, c] = i.map(|k| Vec3A::from(m.positions[k as usize]));
            Triangle { v0: a, v1: b, v2: c }
        })
        .collect()
}

/// obvhs' binary tree over `tris`, one triangle per leaf, as `WideBvh::build` makes it.
pub(in crate::accel) fn binary(tris: &[Triangle]) -> Bvh2 {
    let params = BvhBuildParams { max_prims_per_leaf: 1, ..BvhBuildParams::medium_build() };
    build_bvh2_from_tris(tris, params, &mut Duration::default())
}

#[test]
fn tiny_trees_collapse_to_one_node() {
    for n in [1usize, 2, 5, 9] {
        let tris: Vec<Triangle> = icosphere(1).into_iter().take(n).collect();
        let b = binary(&tris);
        let plan = Collapse::solve(&b);
        let kids = plan.children(0);
        assert!(!kids.is_empty() && kids.len() <= WIDTH);
        let mut all = Vec::new();
        for k in &kids {
            assert!(k.leaf, "{n} triangles: a second level was planned");
            plan.triangles(k.node, &mut all);
        }
        all.sort_unstable();
        assert_eq!(all, (0..n as u32).collect::<Vec<_>>());
    }
}
