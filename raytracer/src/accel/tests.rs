use glam::Vec3;

use super::*;
use crate::fixtures::{empty_scene, floor_quad};

fn scene_with(mesh: TriangleMesh) -> Scene {
    let mut scene = empty_scene(0.5);
    scene.meshes.push(floor_quad("good", 0.0, 1.0));
    scene.meshes.push(mesh);
    scene
}

fn expect_mesh_error(mesh: TriangleMesh, needle: &str) {
    let err = SceneAccel::build(&scene_with(mesh)).unwrap_err();
    let msg = err.to_string();
    assert!(matches!(err, RenderError::InvalidMesh { mesh_index: 1, .. }), "{msg}");
    assert!(msg.contains("`bad`") && msg.contains(needle), "{msg}");
}

#[test]
fn bad_geometry_is_rejected_naming_the_mesh() {
    let base = || TriangleMesh { name: "bad".into(), ..floor_quad("bad", 1.0, 1.0) };
    let mut m = base();
    m.positions[2].y = f32::NAN;
    expect_mesh_error(m, "vertex 2");
    let mut m = base();
    m.positions[0].x = f32::INFINITY;
    expect_mesh_error(m, "vertex 0");
    let mut m = base();
    m.indices[1][2] = 4;
    expect_mesh_error(m, "triangle 1 index 4");
    let mut m = base();
    m.normals = Some(vec![Vec3::Y; 3]);
    expect_mesh_error(m, "3 normals for 4 vertices");
    let mut m = base();
    m.normals = Some(vec![Vec3::Y, Vec3::Y, Vec3::NAN, Vec3::Y]);
    expect_mesh_error(m, "normal 2");
    let mut m = base();
    m.material = 1;
    expect_mesh_error(m, "material index 1");
    let chan = |name: &str, values: Vec<f32>| crate::FaceChannel { name: name.into(), values };
    let mut m = base();
    m.face_channels = vec![chan("check.volume", vec![0.0; 3])];
    expect_mesh_error(m, "has 3 values for 2 triangles");
    let mut m = base();
    m.face_channels = vec![chan("check.volume", vec![0.0, f32::NAN])];
    expect_mesh_error(m, "triangle 1 is not finite");
    let mut m = base();
    m.face_channels = vec![chan("a", vec![0.0; 2]), chan("a", vec![1.0; 2])];
    expect_mesh_error(m, "given twice");
    let mut m = base();
    m.face_channels = vec![chan("Z", vec![0.0; 2])];
    expect_mesh_error(m, "built-in");
}

#[test]
fn empty_and_degenerate_meshes_build() {
    let accel = SceneAccel::build(&empty_scene(0.5)).unwrap();
    assert_eq!(accel.triangle_count(), 0);
    let ray = crate::geometry::make_ray(Vec3::ZERO, Vec3::Y, f32::INFINITY);
    assert!(accel.intersect(ray).is_none() && !accel.occluded(ray));
    let mut m = floor_quad("flat", 0.0, 1.0);
    m.indices.push([0, 0, 1]); // zero area: dropped
    let accel = SceneAccel::build(&scene_with(m)).unwrap();
    assert_eq!(accel.triangle_count(), 4);
}

#[test]
fn hit_point_barycentrics_and_normals() {
    let mut m = floor_quad("q", 2.0, 1.0);
    m.normals = Some(vec![Vec3::Y; 4]);
    let mut scene = empty_scene(0.5);
    scene.meshes.push(m);
    let accel = SceneAccel::build(&scene).unwrap();
    let ray = crate::geometry::make_ray(Vec3::new(0.3, 5.0, -0.4), Vec3::NEG_Y, f32::INFINITY);
    let hit = accel.intersect(ray).unwrap();
    assert!((hit.t - 3.0).abs() < 1e-5);
    let s = accel.surface(&ray, hit);
    assert!((s.p - Vec3::new(0.3, 2.0, -0.4)).length() < 1e-5, "{}", s.p);
    assert!((s.ng.abs() - Vec3::Y).length() < 1e-6);
    assert_eq!(s.ns, Some(Vec3::Y));
    assert!(accel.occluded(ray));
    assert!(!accel.occluded(crate::geometry::make_ray(Vec3::new(0.3, 5.0, -0.4), Vec3::NEG_Y, 2.9)));
}
