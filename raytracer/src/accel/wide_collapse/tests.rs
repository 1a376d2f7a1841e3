use std::time::Duration;

use glam::Vec3A;
use obvhs::{BvhBuildParams, bvh2::builder::build_bvh2_from_tris, triangle::Triangle};

use super::*;
use crate::accel::wide_bvh::{EMPTY_CHILD, LEAF_BIT, WideBvh, leaf_packs};

fn icosphere(subdivisions: u32) -> Vec<Triangle> {
    let m = crate::fixtures::icosphere("s", glam::Vec3::ZERO, 1.0, subdivisions, false);
    m.indices
        .iter()
        .map(|i| {
            let [a, b, c] = i.map(|k| Vec3A::from(m.positions[k as usize]));
            Triangle { v0: a, v1: b, v2: c }
        })
        .collect()
}

fn binary(tris: &[Triangle]) -> Bvh2 {
    let params = BvhBuildParams { max_prims_per_leaf: 1, ..BvhBuildParams::medium_build() };
    build_bvh2_from_tris(tris, params, &mut Duration::default())
}

/// SAH cost of the greedy collapse the programme replaced ("open the inner child with the
/// largest area until there are 8"), over the same binary tree with leaves as they are.
fn greedy_sah(b: &Bvh2) -> f32 {
    let nodes = &b.nodes;
    let area = |n: usize| nodes[n].aabb.half_area();
    let mut weighted = 0.0f64;
    let mut work = vec![0usize];
    while let Some(src) = work.pop() {
        let mut kids = vec![nodes[src].first_index as usize, nodes[src].first_index as usize + 1];
        while kids.len() < WIDTH {
            let Some(i) = (0..kids.len())
                .filter(|&i| nodes[kids[i]].prim_count == 0)
                .max_by(|&a, &b| area(kids[a]).total_cmp(&area(kids[b])))
            else {
                break;
            };
            let k = kids.swap_remove(i);
            kids.extend([nodes[k].first_index as usize, nodes[k].first_index as usize + 1]);
        }
        for k in kids {
            if nodes[k].prim_count > 0 {
                weighted += f64::from(area(k) * C_PACK * nodes[k].prim_count.div_ceil(PACK as u32) as f32);
            } else {
                weighted += f64::from(area(k) * C_NODE);
                work.push(k);
            }
        }
    }
    C_NODE + (weighted / f64::from(area(0))) as f32
}

#[test]
fn the_planned_cost_is_the_built_trees_and_beats_the_greedy_collapse() {
    for tris in [icosphere(4), icosphere(5)] {
        let b = binary(&tris);
        let plan = Collapse::solve(&b);
        let slots: Vec<u32> = (0..tris.len() as u32).collect();
        let wide = WideBvh::build(&tris, &slots).unwrap();
        let (planned, built) = (plan.sah_cost(), wide.sah_cost());
        assert!((planned - built).abs() <= 1e-4 * built, "planned {planned}, built {built}");
        // With one triangle per binary leaf the greedy collapse makes single-triangle leaves;
        // the programme may merge them and must not be worse.
        let greedy = greedy_sah(&b);
        assert!(built < 0.9 * greedy, "optimal {built} against greedy {greedy}");
    }
}

#[test]
fn nodes_are_full_and_leaves_bounded() {
    let tris = icosphere(5);
    let slots: Vec<u32> = (0..tris.len() as u32).collect();
    let wide = WideBvh::build(&tris, &slots).unwrap();
    let used: usize = wide.nodes.iter().map(|n| n.children.iter().filter(|&&c| c != EMPTY_CHILD).count()).sum();
    let fill = used as f64 / wide.nodes.len() as f64;
    // The greedy collapse filled 4.35 lanes of 8 on this kind of mesh.
    assert!(fill > 6.5, "{fill} children per node");
    for n in &wide.nodes {
        for &c in n.children.iter().filter(|&&c| c != EMPTY_CHILD && c & LEAF_BIT != 0) {
            let (first, count) = leaf_packs(c);
            let lanes: usize =
                wide.pack_prims[first..first + count].iter().flatten().filter(|&&s| s != u32::MAX).count();
            assert!(lanes as u32 <= MAX_LEAF_TRIANGLES && lanes > (count - 1) * PACK, "{lanes} in {count} packs");
        }
    }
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
