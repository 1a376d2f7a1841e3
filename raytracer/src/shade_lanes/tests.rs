//! The lane kernels against the scalar code they rewrite, lane by lane and bit for bit, on
//! vertices around a rect light (in front, behind, grazing, on its plane) and on the
//! samples that hit the concentric map's special cases.

use glam::{Vec2, Vec3};

use super::*;
use crate::{
    Light, Material,
    geometry::make_ray,
    integrator::{RectStrategy, light_sample},
    material::Bsdf,
    tracer::{Hit, SceneTracer},
};

fn xorshift(state: &mut u32) -> f32 {
    *state ^= *state << 13;
    *state ^= *state >> 17;
    *state ^= *state << 5;
    (*state >> 8) as f32 / (1u32 << 24) as f32
}

fn bits(s: Option<ShadowRay>) -> Option<[u32; 11]> {
    s.map(|s| {
        let v = [s.origin, s.dir, s.contribution];
        let mut out = [0u32; 11];
        for (i, x) in v.iter().flat_map(|v| v.to_array()).enumerate() {
            out[i] = x.to_bits();
        }
        out[9] = s.dist.to_bits();
        out[10] = s.skip.map_or(u32::MAX, |i| i as u32);
        out
    })
}

/// A surface point of a floor `y = h` or a wall, normals toward the incoming ray.
fn surface(state: &mut u32) -> (Surface, Vec3) {
    let p = Vec3::new(4.0 * xorshift(state) - 2.0, 3.5 * xorshift(state) - 0.5, 4.0 * xorshift(state) - 2.0);
    let ng = Vec3::new(xorshift(state) - 0.5, xorshift(state) - 0.3, xorshift(state) - 0.5).normalize();
    let ns = (ng + 0.3 * Vec3::new(xorshift(state) - 0.5, xorshift(state) - 0.5, xorshift(state) - 0.5)).normalize();
    let albedo = Vec3::new(xorshift(state), xorshift(state), 0.5 * xorshift(state));
    let s = Surface {
        t: 1.0,
        p,
        ng,
        ns,
        material: Material::Diffuse { albedo },
        emission: Vec3::ZERO,
        mesh: Some(0),
        slot: Some(0),
        joint: u32::MAX,
    };
    (s, albedo)
}

#[test]
fn lanes_give_the_scalar_bits() {
    let mut scene = crate::fixtures::empty_scene(0.0);
    scene.lights.push(Light::Rect {
        center: Vec3::new(0.2, 2.0, -0.1),
        u: Vec3::new(0.8, 0.0, 0.1),
        v: Vec3::new(0.0, 0.1, 0.6),
        radiance: Vec3::new(9.0, 7.0, 5.0),
    });
    scene.lights.push(Light::Point { position: Vec3::new(-0.5, 1.5, 0.7), intensity: Vec3::new(3.0, 2.0, 1.0) });
    let sun = |deg| Light::Sun {
        direction: Vec3::new(-0.3, -1.0, 0.2),
        irradiance: Vec3::new(2.0, 1.5, 1.0),
        angular_diameter_deg: deg,
    };
    scene.lights.push(sun(2.0));
    scene.lights.push(sun(0.0)); // A delta sun.
    scene.meshes.push(crate::fixtures::floor_quad("floor", 0.0, 1.0));
    let accel = crate::SceneAccel::build(&scene).unwrap();
    let tracer = SceneTracer::new(&scene, &accel).unwrap();
    let mut state = 3u32;
    let (mut kept, mut sampled) = (0, 0);
    for round in 0..400 {
        let mut lanes = DiffuseLanes::default();
        let mut vertices = Vec::new();
        for k in 0..LANES {
            if round % 7 == 0 && k == 3 {
                vertices.push(None); // An inactive lane.
                continue;
            }
            let (s, _) = surface(&mut state);
            let wo = Vec3::from(make_ray(s.p, s.ng, 1.0).direction);
            let bsdf = Bsdf::new(&s.material, wo, s.ns, s.ng);
            let beta = Vec3::new(xorshift(&mut state), 1.0, 0.0);
            let Bsdf::Diffuse(d) = bsdf else { unreachable!() };
            lanes.set(k, &s, &d, beta);
            vertices.push(Some((s, bsdf, beta)));
        }
        // Samples with the concentric map's edge cases: the centre and the diagonals.
        let u: [Vec2; LANES] = std::array::from_fn(|k| match (round + k) % 11 {
            0 => Vec2::splat(0.5),
            1 => Vec2::new(0.25, 0.25),
            2 => Vec2::new(0.5, 0.9),
            _ => Vec2::new(xorshift(&mut state), xorshift(&mut state)),
        });
        for simd in [Simd::Baseline, Simd::detect()] {
            for mis in [true, false] {
                let strategy = if mis { RectStrategy::Mis } else { RectStrategy::NeeOnly };
                let mut bsdfs = [None; LANES];
                diffuse_samples(simd, &lanes, &u, &mut bsdfs);
                for (index, light) in tracer.lights.iter().enumerate() {
                    let mut rays = [None; LANES];
                    assert!(light_samples(simd, &lanes, light, index, &u, mis, &mut rays));
                    for (k, v) in vertices.iter().enumerate() {
                        let want =
                            v.map(|(s, bsdf, beta)| light_sample(&tracer, index, &s, &bsdf, beta, u[k], strategy));
                        assert_eq!(
                            bits(rays[k]),
                            bits(want.flatten()),
                            "round {round} light {index} lane {k} {simd:?}"
                        );
                        kept += usize::from(want.flatten().is_some());
                    }
                }
                for (k, v) in vertices.iter().enumerate() {
                    let Some((_, bsdf, _)) = v else {
                        assert!(bsdfs[k].is_none());
                        continue;
                    };
                    let want = bsdf.sample(u[k]);
                    let b = |x: Option<BsdfSample>| {
                        x.map(|x| (x.wi.to_array().map(f32::to_bits), x.weight, x.pdf.to_bits()))
                    };
                    assert_eq!(b(bsdfs[k]), b(want), "round {round} lane {k} {simd:?}");
                    sampled += usize::from(want.is_some());
                }
            }
        }
        let _ = Hit::Light { t: 0.0, index: 0, front: true };
    }
    // Both outcomes occur often: the tests compare kept samples, not only misses.
    assert!(kept > 8000 && sampled > 4000, "{kept} {sampled}");
}
