use glam::Vec3;

use crate::{
    SceneAccel,
    fixtures::{empty_scene, icosphere},
};

#[test]
fn batch_hits_match_single_rays_on_any_thread_count() {
    let mut scene = empty_scene(0.5);
    scene.meshes.push(icosphere("s", Vec3::ZERO, 1.0, 3, false));
    let accel = SceneAccel::build(&scene).unwrap();
    let rays: Vec<[f32; 6]> = (0..5000)
        .map(|i| {
            let a = i as f32 * 0.7;
            let o = Vec3::new(3.0 * a.cos(), (i % 7) as f32 * 0.3 - 1.0, 3.0 * a.sin());
            let d = (Vec3::new((a * 3.1).sin() * 0.8, 0.0, (a * 1.7).cos() * 0.8) - o).normalize();
            [o.x, o.y, o.z, d.x, d.y, d.z]
        })
        .collect();
    let run = |threads| {
        rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap().install(|| accel.closest_hits(&rays))
    };
    let (a, b) = (run(1), run(2));
    assert_eq!(a, b);
    let hits = a.iter().filter(|t| t.is_finite()).count();
    assert!(hits > 4000, "{hits}");
    let mut order = super::coherent_order(&rays);
    order.sort_unstable();
    assert!(order.iter().enumerate().all(|(i, &o)| o == i as u32)); // a permutation
    for (r, t) in rays.iter().zip(&a) {
        let ray = crate::geometry::make_ray(Vec3::new(r[0], r[1], r[2]), Vec3::new(r[3], r[4], r[5]), f32::INFINITY);
        assert_eq!(accel.intersect(ray).map_or(f32::INFINITY, |h| h.t), *t);
    }
}

#[test]
fn camera_rays_traced_as_packets_hit_what_single_rays_hit() {
    let mut scene = empty_scene(0.5);
    scene.meshes.push(icosphere("s", Vec3::ZERO, 1.0, 4, false));
    let accel = SceneAccel::build(&scene).unwrap();
    // A pinhole's rays through a 64 x 64 grid, scanline order (the sphere's silhouette
    // crosses it, so some packets mix hits and misses), and 5 rays of another origin.
    let eye = Vec3::new(0.0, 0.3, 3.0);
    let mut rays: Vec<[f32; 6]> = (0..64 * 64)
        .map(|i| {
            let (x, y) = ((i % 64) as f32 / 63.0 - 0.5, (i / 64) as f32 / 63.0 - 0.5);
            let d = Vec3::new(0.9 * x, 0.9 * y - 0.1, -1.0).normalize();
            [eye.x, eye.y, eye.z, d.x, d.y, d.z]
        })
        .collect();
    rays.extend((0..5).map(|i| [0.1 * i as f32, 0.0, 3.0, 0.0, 0.0, -1.0]));
    let ts = accel.closest_hits(&rays);
    let hits = ts.iter().filter(|t| t.is_finite()).count();
    assert!(hits > 1000 && hits < rays.len() - 500, "{hits}");
    for (r, t) in rays.iter().zip(&ts) {
        let ray = crate::geometry::make_ray(Vec3::new(r[0], r[1], r[2]), Vec3::new(r[3], r[4], r[5]), f32::INFINITY);
        assert_eq!(accel.intersect(ray).map_or(f32::INFINITY, |h| h.t).to_bits(), t.to_bits(), "{r:?}");
    }
}
