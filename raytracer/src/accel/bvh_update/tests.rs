//! Tests of the BVH layers and the refit-or-rebuild policy (`bvh_update`), through
//! `SceneAccel`.

use glam::Vec3;

use super::*;
use crate::{
    SceneAccel, TriangleMesh,
    fixtures::{empty_scene, floor_quad, icosphere},
    geometry::make_ray,
};

/// A sphere bent about z by `amount` radians per unit of x (bigger |x|, bigger turn).
fn bent(mesh: &TriangleMesh, amount: f32) -> TriangleMesh {
    let positions = mesh
        .positions
        .iter()
        .map(|p| {
            let a = amount * p.x.max(0.0);
            Vec3::new(p.x * a.cos() - p.y * a.sin(), p.x * a.sin() + p.y * a.cos(), p.z)
        })
        .collect();
    TriangleMesh { positions, ..mesh.clone() }
}

fn rays(n: usize) -> Vec<(Vec3, Vec3)> {
    let mut s = 777u32;
    let mut rnd = move || {
        s ^= s << 13;
        s ^= s >> 17;
        s ^= s << 5;
        s as f32 / u32::MAX as f32 * 2.0 - 1.0
    };
    (0..n)
        .map(|_| {
            let o = Vec3::new(rnd(), rnd(), rnd()).normalize() * 4.0;
            let target = Vec3::new(rnd(), rnd(), rnd()) * 1.2;
            (o, (target - o).normalize())
        })
        .collect()
}

/// `(t, slot)` of every ray's closest hit, and whether it is occluded.
fn hits(accel: &SceneAccel, rays: &[(Vec3, Vec3)]) -> Vec<(Option<(u32, u32)>, bool)> {
    rays.iter()
        .map(|&(o, d)| {
            let ray = make_ray(o, d, f32::INFINITY);
            (accel.intersect(ray).map(|h| (h.t.to_bits(), h.slot)), accel.occluded(ray))
        })
        .collect()
}

fn scene(meshes: Vec<TriangleMesh>) -> Scene {
    Scene { meshes, ..empty_scene(0.5) }
}

const REFIT: UpdateHint = UpdateHint { previous_trace_ms: None, mode: UpdateMode::AlwaysRefit };

#[test]
fn refit_and_rebuild_give_the_same_hits() {
    let sphere = icosphere("s", Vec3::ZERO, 1.0, 3, false);
    let rays = rays(4000);
    let mut accel = SceneAccel::build(&scene(vec![sphere.clone()])).unwrap();
    let mut hit_count = 0;
    for (k, amount) in [0.1f32, 0.4, 1.0, 2.0].into_iter().enumerate() {
        let s = scene(vec![bent(&sphere, amount)]);
        let up = accel.update(&s, &REFIT).unwrap();
        assert_eq!(up.dynamic, DynamicUpdate::Refit, "step {k}");
        assert!(up.sah_ratio.unwrap() > 1.0);
        let fresh = SceneAccel::build(&s).unwrap();
        let (a, b) = (hits(&accel, &rays), hits(&fresh, &rays));
        assert!(a == b, "amount {amount}");
        hit_count += a.iter().filter(|h| h.0.is_some()).count();
    }
    assert!(hit_count > 8000, "{hit_count}");
}

#[test]
fn policy_refits_small_changes_and_rebuilds_poor_trees_or_new_topology() {
    let sphere = icosphere("s", Vec3::ZERO, 1.0, 3, false);
    let mut accel = SceneAccel::default();
    let first = accel.update(&scene(vec![sphere.clone()]), &UpdateHint::default()).unwrap();
    assert_eq!(
        (first.dynamic, first.static_layer, first.sah_ratio),
        (DynamicUpdate::Rebuild, StaticUpdate::None, Some(1.0))
    );
    // Unchanged positions: the refit costs exactly what the build did.
    let same = accel.update(&scene(vec![sphere.clone()]), &UpdateHint::default()).unwrap();
    assert_eq!((same.dynamic, same.sah_ratio), (DynamicUpdate::Refit, Some(1.0)));
    // A small bend is kept without a trace time, and with a short one ...
    let small = scene(vec![bent(&sphere, 0.05)]);
    let up = accel.update(&small, &UpdateHint { previous_trace_ms: Some(1e-3), ..Default::default() }).unwrap();
    assert_eq!(up.dynamic, DynamicUpdate::Refit);
    let ratio = up.sah_ratio.unwrap();
    assert!(ratio > 1.0 && ratio < MAX_SAH_RATIO, "{ratio}");
    // ... but rebuilt when the frame traces so long that the slowdown outweighs a rebuild.
    let long = UpdateHint { previous_trace_ms: Some(1e9), ..Default::default() };
    assert_eq!(accel.update(&small, &long).unwrap().dynamic, DynamicUpdate::Rebuild);
    // A tree degraded past the cap is rebuilt whatever the timings.
    let far = scene(vec![bent(&sphere, 3.0)]);
    let up = accel.update(&far, &UpdateHint::default()).unwrap();
    assert!(up.sah_ratio.unwrap() > MAX_SAH_RATIO, "{:?}", up.sah_ratio);
    assert_eq!(up.dynamic, DynamicUpdate::Rebuild);
    assert_eq!(accel.update(&far, &REFIT).unwrap().sah_ratio, Some(1.0));
    // New topology (one triangle fewer): rebuild, even when asked to refit.
    let mut cut = sphere.clone();
    cut.indices.pop();
    assert_eq!(accel.update(&scene(vec![cut]), &REFIT).unwrap().dynamic, DynamicUpdate::Rebuild);
}

#[test]
fn static_layer_is_built_once_and_hits_match_a_single_tree() {
    let floor = TriangleMesh { is_static: true, ..floor_quad("floor", -0.8, 3.0) };
    let still = TriangleMesh { is_static: true, ..icosphere("still", Vec3::new(1.5, 0.0, 0.0), 0.5, 2, false) };
    let sphere = icosphere("s", Vec3::ZERO, 1.0, 3, false);
    let rays = rays(3000);
    let mut accel = SceneAccel::default();
    for (frame, amount) in [0.0f32, 0.3, 0.6, 1.2].into_iter().enumerate() {
        let s = scene(vec![floor.clone(), bent(&sphere, amount), still.clone()]);
        let up = accel.update(&s, &UpdateHint::default()).unwrap();
        let want_static = if frame == 0 { StaticUpdate::Built } else { StaticUpdate::Reused };
        assert_eq!(up.static_layer, want_static, "frame {frame}");
        assert_eq!(up.static_triangles, 2 + still.indices.len());
        assert_eq!(up.dynamic_triangles, sphere.indices.len());
        // One tree over everything (no static flags) hits the same triangles.
        let flat: Vec<TriangleMesh> = s.meshes.iter().map(|m| TriangleMesh { is_static: false, ..m.clone() }).collect();
        let single = SceneAccel::build(&scene(flat)).unwrap();
        assert!(single.wide().is_some() && hits(&accel, &rays) == hits(&single, &rays), "frame {frame}");
    }
    assert_eq!(accel.static_builds(), 1);
    // A mesh flagged static that moves anyway is still traced where it is.
    let moved = TriangleMesh { positions: still.positions.iter().map(|p| *p + Vec3::Y).collect(), ..still };
    let s = scene(vec![floor, sphere, moved]);
    assert_eq!(accel.update(&s, &UpdateHint::default()).unwrap().static_layer, StaticUpdate::Built);
    assert_eq!(accel.static_builds(), 2);
    let ray = make_ray(Vec3::new(1.5, 5.0, 0.0), Vec3::NEG_Y, f32::INFINITY);
    assert!((accel.intersect(ray).unwrap().t - 3.5).abs() < 1e-3);
    // All static: no dynamic layer.
    let all = scene(vec![TriangleMesh { is_static: true, ..floor_quad("f", 0.0, 1.0) }]);
    let up = accel.update(&all, &UpdateHint::default()).unwrap();
    assert_eq!((up.dynamic, up.static_layer, up.sah_ratio), (DynamicUpdate::None, StaticUpdate::Built, None));
}

#[test]
fn renders_after_refits_and_with_a_static_layer_equal_fresh_single_tree_renders() {
    let floor = TriangleMesh { is_static: true, ..floor_quad("floor", -1.0, 3.0) };
    let sphere = icosphere("s", Vec3::ZERO, 1.0, 3, true);
    let camera = crate::Camera::look_at(Vec3::new(0.5, 1.0, 4.0), Vec3::ZERO, Vec3::Y, 45.0);
    let mut lit = empty_scene(0.7);
    lit.lights.push(crate::Light::Point { position: Vec3::new(1.0, 4.0, 2.0), intensity: Vec3::splat(20.0) });
    lit.environment = crate::Environment::Constant(Vec3::splat(0.2));
    let mut accel = SceneAccel::default();
    for (frame, amount) in [0.0f32, 0.2, 0.4].into_iter().enumerate() {
        let s = Scene { meshes: vec![floor.clone(), bent(&sphere, amount)], ..lit.clone() };
        let up = accel.update(&s, &REFIT).unwrap();
        assert_eq!(up.dynamic, if frame == 0 { DynamicUpdate::Rebuild } else { DynamicUpdate::Refit });
        let settings = crate::RenderSettings { width: 24, height: 16, spp: 2, max_depth: 3, seed: 9, frame: 0 };
        let flat = Scene {
            meshes: s.meshes.iter().map(|m| TriangleMesh { is_static: false, ..m.clone() }).collect(),
            ..s.clone()
        };
        let want = crate::render(&flat, &SceneAccel::build(&flat).unwrap(), &camera, &settings).unwrap();
        let got = crate::render(&s, &accel, &camera, &settings).unwrap();
        assert!(got == want, "frame {frame}");
    }
    assert_eq!(accel.static_builds(), 1);
}

#[test]
fn equal_distances_resolve_to_the_smaller_slot_across_layers() {
    // Two identical quads: every hit is a tie. Slot order decides, whichever layer
    // holds which copy.
    let a = floor_quad("a", 0.0, 1.0);
    let ray = make_ray(Vec3::new(0.3, 2.0, 0.2), Vec3::NEG_Y, f32::INFINITY);
    for (sa, sb) in [(false, false), (true, false), (false, true), (true, true)] {
        let s = scene(vec![TriangleMesh { is_static: sa, ..a.clone() }, TriangleMesh { is_static: sb, ..a.clone() }]);
        let accel = SceneAccel::build(&s).unwrap();
        let h = accel.intersect(ray).unwrap();
        assert!(h.slot < 2, "{sa} {sb}: slot {}", h.slot);
    }
}

#[test]
fn update_errors_leave_an_empty_accel() {
    let mut accel = SceneAccel::build(&scene(vec![floor_quad("a", 0.0, 1.0)])).unwrap();
    let mut bad = floor_quad("bad", 0.0, 1.0);
    bad.vertex_joints = Some(vec![0; 3]);
    let err = accel.update(&scene(vec![bad]), &UpdateHint::default()).unwrap_err();
    assert!(err.to_string().contains("3 vertex joints for 4 vertices"), "{err}");
    assert_eq!(accel.triangle_count(), 0);
    assert!(accel.intersect(make_ray(Vec3::Y, Vec3::NEG_Y, f32::INFINITY)).is_none());
}

#[test]
fn joint_id_is_the_dominant_vertex_joint() {
    let mut q = floor_quad("q", 0.0, 1.0);
    q.vertex_joints = Some(vec![10, 11, 12, 13]);
    let accel = SceneAccel::build(&scene(vec![q])).unwrap();
    // Near each corner, that corner's joint; vertices at (-1,-1), (1,-1), (1,1), (-1,1).
    for (x, z, joint) in [(-0.9, -0.8, 10), (0.9, -0.9, 11), (0.8, 0.9, 12), (-0.9, 0.9, 13)] {
        let ray = make_ray(Vec3::new(x, 1.0, z), Vec3::NEG_Y, f32::INFINITY);
        let h = accel.intersect(ray).unwrap();
        assert_eq!(accel.surface(&ray, h).joint, joint, "({x}, {z})");
    }
    let plain = SceneAccel::build(&scene(vec![floor_quad("p", 0.0, 1.0)])).unwrap();
    let ray = make_ray(Vec3::new(0.1, 1.0, 0.1), Vec3::NEG_Y, f32::INFINITY);
    assert_eq!(plain.surface(&ray, plain.intersect(ray).unwrap()).joint, u32::MAX);
}
