//! Simple meshes and scenes shared by the tests, the benchmarks and the examples.

use std::collections::HashMap;

use glam::Vec3;

use crate::{Environment, Material, Scene, TriangleMesh};

/// A subdivided icosahedron of the given radius around `center`: `20 * 4^subdivisions`
/// triangles, outward counter-clockwise winding, optional smooth normals.
pub fn icosphere(name: &str, center: Vec3, radius: f32, subdivisions: u32, normals: bool) -> TriangleMesh {
    let t = (1.0 + 5f32.sqrt()) / 2.0;
    let mut verts: Vec<Vec3> = [
        (-1.0, t, 0.0),
        (1.0, t, 0.0),
        (-1.0, -t, 0.0),
        (1.0, -t, 0.0),
        (0.0, -1.0, t),
        (0.0, 1.0, t),
        (0.0, -1.0, -t),
        (0.0, 1.0, -t),
        (t, 0.0, -1.0),
        (t, 0.0, 1.0),
        (-t, 0.0, -1.0),
        (-t, 0.0, 1.0),
    ]
    .iter()
    .map(|&(x, y, z)| Vec3::new(x, y, z).normalize())
    .collect();
    let mut faces: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..subdivisions {
        let mut mid: HashMap<(u32, u32), u32> = HashMap::new();
        let mut midpoint = |a: u32, b: u32, verts: &mut Vec<Vec3>| -> u32 {
            let key = (a.min(b), a.max(b));
            *mid.entry(key).or_insert_with(|| {
                verts.push(((verts[a as usize] + verts[b as usize]) * 0.5).normalize());
                verts.len() as u32 - 1
            })
        };
        let mut next = Vec::with_capacity(faces.len() * 4);
        for [a, b, c] in faces {
            let ab = midpoint(a, b, &mut verts);
            let bc = midpoint(b, c, &mut verts);
            let ca = midpoint(c, a, &mut verts);
            next.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        faces = next;
    }
    TriangleMesh {
        name: name.into(),
        positions: verts.iter().map(|&v| center + radius * v).collect(),
        normals: normals.then(|| verts.clone()),
        indices: faces,
        material: 0,
        face_channels: Vec::new(),
        ..Default::default()
    }
}

/// An axis-aligned quad in the plane `y = height`, `[-half, half]^2` in x and z, facing +y.
pub fn floor_quad(name: &str, height: f32, half: f32) -> TriangleMesh {
    let p = |x: f32, z: f32| Vec3::new(x, height, z);
    TriangleMesh {
        name: name.into(),
        positions: vec![p(-half, -half), p(half, -half), p(half, half), p(-half, half)],
        normals: None,
        // (v1 - v0) x (v2 - v0) = (+x) x (+x+z) ~ -y for [0,1,2]; use [0,2,1] for +y.
        indices: vec![[0, 2, 1], [0, 3, 2]],
        material: 0,
        face_channels: Vec::new(),
        ..Default::default()
    }
}

/// A scene with one diffuse material, nothing else.
pub fn empty_scene(albedo: f32) -> Scene {
    Scene {
        meshes: Vec::new(),
        materials: vec![Material::Diffuse { albedo: Vec3::splat(albedo) }],
        lights: Vec::new(),
        ground: None,
        environment: Environment::Constant(Vec3::ZERO),
        ..Default::default()
    }
}

/// The peer comparisons' reference scene (`tests/peers/reference_scene.py`: a diffuse
/// icosphere(5) of albedo 0.8 on a ground plane of albedo 0.5 under one rect light, black
/// environment) and its camera; render it at 256x256 with `max_depth` 4 to match. The
/// sphere is this module's icosphere, not trimesh's: as many triangles, not the same bits.
pub fn reference_scene() -> (Scene, crate::Camera) {
    let scene = Scene {
        meshes: vec![icosphere("sphere", Vec3::ZERO, 1.0, 5, false)],
        materials: vec![Material::Diffuse { albedo: Vec3::splat(0.8) }],
        lights: vec![crate::Light::Rect {
            center: Vec3::new(0.0, 3.0, 0.0),
            u: Vec3::X,
            v: Vec3::Z,
            radiance: Vec3::splat(20.0),
        }],
        ground: Some(crate::GroundPlane { height: -1.0, albedo: Vec3::splat(0.5) }),
        environment: Environment::Constant(Vec3::ZERO),
        ..Default::default()
    };
    (scene, crate::Camera::look_at(Vec3::new(0.0, 0.5, 4.0), Vec3::ZERO, Vec3::Y, 40.0))
}
