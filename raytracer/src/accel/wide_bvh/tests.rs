use glam::Vec3A;
use obvhs::bvh2::Bvh2;

use super::*;
use crate::accel::wide_collapse::{
    MAX_LEAF_TRIANGLES,
    tests::{binary, icosphere},
};

fn grid(n: usize) -> Vec<Triangle> {
    let mut tris = Vec::new();
    for i in 0..n {
        for j in 0..n {
            let (x, z) = (i as f32, j as f32);
            let v = |dx: f32, dz: f32| Vec3A::new(x + dx, (x * 0.3).sin() * (z * 0.2).cos(), z + dz);
            tris.push(Triangle { v0: v(0.0, 0.0), v1: v(1.0, 0.0), v2: v(1.0, 1.0) });
            tris.push(Triangle { v0: v(0.0, 0.0), v1: v(1.0, 1.0), v2: v(0.0, 1.0) });
        }
    }
    tris
}

#[test]
fn every_triangle_is_in_exactly_one_lane_and_inside_its_boxes() {
    for n in [1, 3, 40] {
        let tris = grid(n);
        let ids: Vec<u32> = (0..tris.len() as u32).collect();
        let bvh = WideBvh::build(&tris, &ids).unwrap();
        let mut seen = vec![0u32; tris.len()];
        // Walk the tree, checking each child box contains everything below it.
        let mut stack = vec![(0u32, [Vec3A::splat(f32::NEG_INFINITY), Vec3A::splat(f32::INFINITY)])];
        while let Some((node, [plo, phi])) = stack.pop() {
            let nd = &bvh.nodes[node as usize];
            for lane in 0..WIDTH {
                let c = nd.children[lane];
                if c == EMPTY_CHILD {
                    assert!(nd.bounds[0][lane] > nd.bounds[1][lane]);
                    continue;
                }
                let lo = Vec3A::new(nd.bounds[0][lane], nd.bounds[2][lane], nd.bounds[4][lane]);
                let hi = Vec3A::new(nd.bounds[1][lane], nd.bounds[3][lane], nd.bounds[5][lane]);
                assert!(lo.cmpge(plo).all() && hi.cmple(phi).all());
                if c & LEAF_BIT != 0 {
                    let (first, count) = leaf_packs(c);
                    for (p, prim) in bvh.packs[first..first + count].iter().zip(&bvh.pack_prims[first..]) {
                        for (l, &id) in prim.iter().enumerate() {
                            if id == u32::MAX {
                                assert!(p.v0[0][l].is_nan());
                                continue;
                            }
                            seen[id as usize] += 1;
                            let t = &tris[id as usize];
                            for v in [t.v0, t.v1, t.v2] {
                                assert!(v.cmpge(lo).all() && v.cmple(hi).all());
                            }
                        }
                    }
                } else {
                    stack.push((c, [lo, hi]));
                }
            }
        }
        assert!(seen.iter().all(|&s| s == 1), "n = {n}");
        assert!(bvh.max_stack >= 8);
    }
}

/// Checks that every child box holds every triangle below it (`tris` by slot).
fn assert_boxes_contain(bvh: &WideBvh, tris: &[Triangle]) {
    let mut stack = vec![(0u32, Vec3A::NEG_INFINITY, Vec3A::INFINITY)];
    while let Some((node, plo, phi)) = stack.pop() {
        let nd = &bvh.nodes[node as usize];
        for lane in 0..WIDTH {
            let c = nd.children[lane];
            if c == EMPTY_CHILD {
                continue;
            }
            let (lo, hi) = nd.lane_box(lane);
            assert!(lo.cmpge(plo).all() && hi.cmple(phi).all());
            if c & LEAF_BIT == 0 {
                stack.push((c, lo, hi));
                continue;
            }
            let (first, count) = leaf_packs(c);
            for &id in bvh.pack_prims[first..first + count].iter().flatten().filter(|&&id| id != u32::MAX) {
                let t = &tris[id as usize];
                for v in [t.v0, t.v1, t.v2] {
                    assert!(v.cmpge(lo).all() && v.cmple(hi).all());
                }
            }
        }
    }
}

fn twist(tris: &[Triangle], amount: f32) -> Vec<Triangle> {
    let f = |v: Vec3A| {
        let a = amount * v.x;
        Vec3A::new(v.x * (1.0 + amount), v.y * a.cos() - v.z * a.sin(), v.y * a.sin() + v.z * a.cos())
    };
    tris.iter().map(|t| Triangle { v0: f(t.v0), v1: f(t.v1), v2: f(t.v2) }).collect()
}

#[test]
fn refit_onto_the_build_input_reproduces_the_build_and_its_sah() {
    let tris = grid(30);
    let ids: Vec<u32> = (0..tris.len() as u32).collect();
    let built = WideBvh::build(&tris, &ids).unwrap();
    let mut refitted = WideBvh::build(&twist(&tris, 0.3), &ids).unwrap();
    let moved = refitted.clone();
    let sah = refitted.refit(&tris);
    assert_ne!(moved.to_bits(), refitted.to_bits());
    // Same shape as the tree built on the twisted mesh, boxes exactly the build's own.
    let again = WideBvh::build(&tris, &ids).unwrap();
    assert!(built.to_bits() == again.to_bits());
    assert_boxes_contain(&refitted, &tris);
    assert_eq!(refitted.refit(&tris), sah);
    // A tree refitted onto its own input changes nothing: same packs bit for bit, same
    // boxes (as values: a min or max over 0.0 and -0.0 may pick either).
    let mut same = built.clone();
    assert_eq!(same.refit(&tris), built.sah_cost());
    assert!(same.packs.iter().zip(&built.packs).all(|(a, b)| format!("{a:?}") == format!("{b:?}")));
    assert!(same.nodes.iter().zip(&built.nodes).all(|(a, b)| a.children == b.children && a.bounds == b.bounds));
}

#[test]
fn sah_grows_with_deformation_after_refit() {
    let tris = grid(30);
    let ids: Vec<u32> = (0..tris.len() as u32).collect();
    let base = WideBvh::build(&tris, &ids).unwrap();
    let c0 = base.sah_cost();
    assert!(c0 > 1.0 && c0.is_finite());
    let mut last = c0;
    for amount in [0.05, 0.2, 0.8] {
        let moved = twist(&tris, amount);
        let mut b = base.clone();
        let c = b.refit(&moved);
        assert_boxes_contain(&b, &moved);
        assert!(c > last, "{amount}: {c} after {last}");
        last = c;
    }
}

#[test]
fn degenerate_triangles_get_dead_lanes_until_they_open_up() {
    let mut tris = grid(2);
    let p = tris[3].v0;
    tris[3] = Triangle { v0: p, v1: p, v2: p + Vec3A::X }; // zero area
    let ids: Vec<u32> = (0..tris.len() as u32).collect();
    let mut bvh = WideBvh::build(&tris, &ids).unwrap();
    let lane_of = |bvh: &WideBvh, id: u32| {
        let k = bvh.pack_prims.iter().position(|p| p.contains(&id)).unwrap();
        let l = bvh.pack_prims[k].iter().position(|&x| x == id).unwrap();
        bvh.packs[k].v0[0][l]
    };
    assert!(!is_live(&tris[3]) && lane_of(&bvh, 3).is_nan());
    assert!(lane_of(&bvh, 2).is_finite());
    tris[3].v1 = p + Vec3A::Z;
    bvh.refit(&tris);
    assert!(is_live(&tris[3]) && lane_of(&bvh, 3) == p.x);
    assert_boxes_contain(&bvh, &tris);
}

// The collapse's plan, checked on the tree built from it.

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
