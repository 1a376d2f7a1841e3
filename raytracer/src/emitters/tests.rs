use super::*;
use crate::{PbrMaterial, Scene, TriangleMesh};

fn quad(name: &str, y: f32, size: f32, material: u32, flip: bool) -> TriangleMesh {
    let h = size / 2.0;
    let positions = vec![Vec3::new(-h, y, -h), Vec3::new(h, y, -h), Vec3::new(h, y, h), Vec3::new(-h, y, h)];
    // Counter-clockwise seen from below (normal -y) unless flipped.
    let indices = if flip { vec![[0, 2, 1], [0, 3, 2]] } else { vec![[0, 1, 2], [0, 2, 3]] };
    TriangleMesh { name: name.into(), positions, indices, material, ..Default::default() }
}

#[test]
fn selection_follows_power_and_pdf_matches_sample() {
    let glow = |e: f32| Material::Pbr(PbrMaterial { emission: Vec3::splat(e), ..Default::default() });
    // b beside a (so no ray toward one is blocked by the other), c above both.
    let mut b = quad("b", 2.0, 2.0, 1, false);
    b.positions.iter_mut().for_each(|p| p.x += 3.0);
    let scene = Scene {
        meshes: vec![quad("a", 1.0, 1.0, 0, false), b, quad("c", 3.0, 1.0, 2, false)],
        materials: vec![glow(1.0), glow(0.5), Material::Diffuse { albedo: Vec3::ONE }],
        ..Default::default()
    };
    let accel = SceneAccel::build(&scene).unwrap();
    let em = Emitters::new(&accel, &scene.materials, &scene.textures);
    assert_eq!(em.slots.len(), 4);
    // Powers: a = 1 * 1, b = 4 * 0.5 = 2: a's two triangles have 1/6 each, b's 1/3 each.
    let p: Vec<f32> = em.cdf.iter().scan(0.0, |prev, &c| Some(std::mem::replace(prev, c)).map(|p| c - p)).collect();
    for (got, want) in p.iter().zip([1.0 / 6.0, 1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0]) {
        assert!((got - want).abs() < 1e-6, "{p:?}");
    }
    // Every sample's density is what `pdf` reports for the ray toward it.
    let x = Vec3::new(0.1, 0.0, 0.2);
    for k in 0..64 {
        let u = Vec2::new((k % 8) as f32 / 8.0 + 0.03, (k / 8) as f32 / 8.0 + 0.05);
        let s = em.sample(x, u).unwrap();
        let ray = crate::geometry::make_ray(x, s.wi, f32::INFINITY);
        let hit = accel.intersect(ray).unwrap();
        assert!((hit.t - s.dist).abs() < 1e-4 * s.dist);
        let sp = accel.surface(&ray, hit);
        let pdf = em.pdf(sp.slot, s.wi, hit.t, sp.ng);
        assert!((pdf - s.pdf).abs() < 1e-3 * pdf, "{pdf} {}", s.pdf);
    }
    // From above the one-sided quads (their front faces look down) nothing is sampled.
    assert!(em.sample(Vec3::new(0.0, 5.0, 0.0), Vec2::splat(0.3)).is_none());
}

#[test]
fn no_emitters_without_emission() {
    let scene = Scene {
        meshes: vec![quad("a", 1.0, 1.0, 0, false)],
        materials: vec![Material::Pbr(PbrMaterial::default())],
        ..Default::default()
    };
    let accel = SceneAccel::build(&scene).unwrap();
    let em = Emitters::new(&accel, &scene.materials, &scene.textures);
    assert!(em.is_empty());
    assert!(em.sample(Vec3::ZERO, Vec2::splat(0.5)).is_none());
    assert_eq!(em.pdf(0, Vec3::Y, 1.0, Vec3::Y), 0.0);
}
