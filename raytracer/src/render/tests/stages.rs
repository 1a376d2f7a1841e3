//! The wavefront stages against the path tracer they split: the staged loop (camera rays
//! eight at a time, their hits found together, then each path shaded) must give the bits of
//! tracing every sample start to finish on its own, with the AVX2 kernels and the baseline.

use glam::{DVec3, Vec2, Vec3};

use super::busy_scene;
use crate::{
    Camera, Environment, Film, Material, RenderSettings, Scene, SceneAccel,
    camera::CameraRays,
    fixtures::icosphere,
    geometry::make_ray,
    integrator::{RectStrategy, trace_path},
    render::{render, render_with_kernel},
    sampler::FrameSampler,
    simd::Simd,
    tracer::SceneTracer,
};

/// The beauty of `scene`, every sample traced on its own through the whole BVH (no frustum,
/// no packet): the per-sample loop the stages replaced, kept here as the reference.
fn sample_by_sample(scene: &Scene, accel: &SceneAccel, camera: &Camera, s: &RenderSettings) -> Vec<[f32; 4]> {
    slices_sample_by_sample(&[crate::SceneSlice { scene, accel, camera }], s)
}

fn bits(beauty: &[[f32; 4]]) -> Vec<[u32; 4]> {
    beauty.iter().map(|b| b.map(f32::to_bits)).collect()
}

/// The busy scene (point, rect and sun light, ground, environment, smooth sphere, floor)
/// and an emissive sphere in front, seen close up so that most pixels' frusta hold their
/// leaves and the camera packets are used.
fn scene() -> (Scene, Camera) {
    let mut scene = busy_scene();
    scene
        .materials
        .push(Material::Pbr(crate::PbrMaterial { emission: Vec3::new(2.0, 1.0, 0.5), ..Default::default() }));
    let mut glow = icosphere("glow", Vec3::new(0.9, 0.4, 1.2), 0.3, 2, false);
    glow.material = scene.materials.len() as u32 - 1;
    scene.meshes.push(glow);
    (scene, Camera::look_at(Vec3::new(0.6, 1.3, 3.2), Vec3::new(0.0, 0.8, 0.0), Vec3::Y, 50.0))
}

#[test]
fn staged_samples_match_paths_traced_one_by_one() {
    let (scene, camera) = scene();
    let accel = SceneAccel::build(&scene).unwrap();
    // 13 spp: one full packet and one of five; 4 spp: the least that uses the frustum;
    // 3 spp: no frustum, every camera ray through the whole tree.
    for spp in [13, 4, 3] {
        let s = RenderSettings { width: 37, height: 21, spp, max_depth: 5, seed: 5, frame: 2 };
        let film = render(&scene, &accel, &camera, &s).unwrap();
        assert_eq!(bits(&film.beauty), bits(&sample_by_sample(&scene, &accel, &camera, &s)), "{spp} spp");
        assert!(film.beauty.iter().any(|b| b[3] > 0.0 && b[3] < 1.0), "no silhouette pixels");
    }
}

#[test]
fn the_avx2_and_the_baseline_kernels_render_the_same_bits() {
    let (mut scene, camera) = scene();
    scene.environment = Environment::Constant(Vec3::splat(0.3));
    let accel = SceneAccel::build(&scene).unwrap();
    let s = RenderSettings { width: 40, height: 24, spp: 11, max_depth: 4, seed: 9, frame: 0 };
    let run = |kernel| render_with_kernel(&scene, &accel, &camera, &s, kernel).unwrap();
    let (avx2, baseline): (Film, Film) = (run(Simd::Avx2), run(Simd::Baseline));
    assert_eq!(bits(&avx2.beauty), bits(&baseline.beauty));
    assert_eq!(avx2, baseline); // AOVs and stats too.
    assert_eq!(avx2, render(&scene, &accel, &camera, &s).unwrap());
}

/// [`sample_by_sample`] of a motion-blurred frame: each sample's slice from its time
/// dimension, as `render::camera_sample` draws it (with one slice the time dimension's
/// value goes unused, as `render` passes it over).
fn slices_sample_by_sample(slices: &[crate::SceneSlice<'_>], s: &RenderSettings) -> Vec<[f32; 4]> {
    let views: Vec<_> = slices
        .iter()
        .map(|v| {
            let tracer = SceneTracer::new(v.scene, v.accel).unwrap();
            (tracer, CameraRays::new(v.camera, s.width, s.height).unwrap())
        })
        .collect();
    let frame = FrameSampler::new(s.seed, s.frame, s.width, s.height, s.spp);
    let mut out = Vec::new();
    for y in 0..s.height {
        for x in 0..s.width {
            let mut sampler = frame.pixel(x, y);
            let (mut sum, mut finite, mut hits) = (DVec3::ZERO, 0u32, 0u32);
            for i in 0..s.spp {
                sampler.start_sample(i);
                let jitter = sampler.next_2d();
                sampler.skip(2); // Pinhole: the lens sample is unread.
                let n = views.len();
                let slice = ((sampler.next_1d() * n as f32) as usize).min(n - 1);
                let (tracer, cam) = &views[slice];
                let (origin, dir) = cam.ray(Vec2::new(x as f32 + jitter.x, y as f32 + jitter.y), Vec2::ZERO);
                let hit = tracer.closest(make_ray(origin, dir, f32::INFINITY));
                let p = trace_path(tracer, origin, dir, hit, s.max_depth, RectStrategy::Mis, &mut sampler);
                hits += u32::from(p.hit);
                if p.radiance.is_finite() {
                    sum += p.radiance.as_dvec3();
                    finite += 1;
                }
            }
            let mean = if finite > 0 { sum / f64::from(finite) } else { DVec3::ZERO };
            out.push([mean.x as f32, mean.y as f32, mean.z as f32, (f64::from(hits) / f64::from(s.spp)) as f32]);
        }
    }
    out
}

#[test]
fn motion_slices_with_different_sample_layouts_share_no_batch() {
    // Three slices whose path vertices draw different dimensions: the busy scene's lights,
    // one light fewer, and an environment map (two more dimensions per vertex). A batch of
    // eight samples then holds paths of several layouts, which the wavefront traces apart.
    let (scene, camera) = scene();
    let mut fewer = scene.clone();
    fewer.lights.pop();
    let mut mapped = scene.clone();
    let texels = vec![[0.2, 0.3, 0.4], [1.5, 1.2, 0.9], [0.1, 0.1, 0.1], [0.6, 0.5, 0.4]];
    mapped.environment = Environment::Map(crate::EnvironmentMap::from_texels(2, 2, texels).unwrap());
    let scenes = [scene, fewer, mapped];
    let accels: Vec<SceneAccel> = scenes.iter().map(|s| SceneAccel::build(s).unwrap()).collect();
    let slices: Vec<crate::SceneSlice<'_>> =
        scenes.iter().zip(&accels).map(|(scene, accel)| crate::SceneSlice { scene, accel, camera: &camera }).collect();
    let s = RenderSettings { width: 19, height: 13, spp: 12, max_depth: 5, seed: 3, frame: 1 };
    let film = crate::render_motion(slices[0], &slices, &s).unwrap();
    assert_eq!(bits(&film.beauty), bits(&slices_sample_by_sample(&slices, &s)));
}
