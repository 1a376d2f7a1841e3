//! Quick end-to-end sanity run (no criterion, nothing asserted on timing): renders a small
//! scene, writes EXR + PNG, prints throughput.
//!
//! `cargo run --release -p kinetrace-raytracer --example sanity -- [OUT_DIR] [SPP]`

use std::{path::PathBuf, time::Instant};

use kinetrace_raytracer::{
    Camera, Environment, ExrOptions, GroundPlane, Light, Material, RenderSettings, Scene, SceneAccel, TriangleMesh,
    glam::Vec3, render, write_exr, write_png_preview,
};

/// A UV sphere with `rings x segments` quads (split into triangles) and smooth normals.
fn uv_sphere(center: Vec3, radius: f32, rings: u32, segments: u32) -> TriangleMesh {
    let mut positions = Vec::new();
    let mut normals = Vec::new();
    for r in 0..=rings {
        let theta = std::f32::consts::PI * r as f32 / rings as f32;
        for s in 0..=segments {
            let phi = std::f32::consts::TAU * s as f32 / segments as f32;
            let n = Vec3::new(theta.sin() * phi.cos(), theta.cos(), theta.sin() * phi.sin());
            positions.push(center + radius * n);
            normals.push(n);
        }
    }
    let row = segments + 1;
    let mut indices = Vec::new();
    for r in 0..rings {
        for s in 0..segments {
            let (a, b) = (r * row + s, r * row + s + 1);
            let (c, d) = (a + row, b + row);
            indices.push([a, b, c]);
            indices.push([b, d, c]);
        }
    }
    TriangleMesh {
        name: "sphere".into(),
        positions,
        normals: Some(normals),
        indices,
        material: 0,
        face_channels: Vec::new(),
        ..Default::default()
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let out = args.next().map(PathBuf::from).unwrap_or_else(std::env::temp_dir);
    let spp: u32 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(16);

    let scene = Scene {
        meshes: vec![uv_sphere(Vec3::new(0.0, 1.0, 0.0), 1.0, 128, 256)],
        materials: vec![Material::Diffuse { albedo: Vec3::new(0.8, 0.6, 0.4) }],
        lights: vec![
            Light::Rect {
                center: Vec3::new(0.0, 4.0, 0.0),
                u: Vec3::new(2.0, 0.0, 0.0),
                v: Vec3::new(0.0, 0.0, 2.0),
                radiance: Vec3::splat(5.0),
            },
            Light::Sun {
                direction: Vec3::new(-0.4, -1.0, -0.3),
                irradiance: Vec3::splat(2.0),
                angular_diameter_deg: 0.53,
            },
        ],
        ground: Some(GroundPlane { height: 0.0, albedo: Vec3::splat(0.5) }),
        environment: Environment::Constant(Vec3::new(0.2, 0.3, 0.5)),
        ..Default::default()
    };
    let camera = Camera::look_at(Vec3::new(0.0, 1.5, 5.0), Vec3::new(0.0, 0.8, 0.0), Vec3::Y, 40.0);
    let settings = RenderSettings { width: 320, height: 240, spp, max_depth: 6, seed: 1, frame: 0 };

    let t = Instant::now();
    let accel = SceneAccel::build(&scene)?;
    let build = t.elapsed();
    let t = Instant::now();
    let film = render(&scene, &accel, &camera, &settings)?;
    let secs = t.elapsed().as_secs_f64();
    println!(
        "{} triangles, build {:.1} ms; render {:.2} s, {} rays, {:.2} Mrays/s, {} non-finite",
        accel.triangle_count(),
        build.as_secs_f64() * 1e3,
        secs,
        film.stats.total_rays,
        film.stats.total_rays as f64 / secs / 1e6,
        film.stats.nonfinite_samples
    );
    let exr = out.join("kinetrace_sanity.exr");
    let png = out.join("kinetrace_sanity.png");
    let options = ExrOptions { attributes: vec![("kinetrace.spp".into(), spp.to_string())], ..ExrOptions::default() };
    write_exr(&exr, &film, &options)?;
    write_png_preview(&png, &film, &kinetrace_raytracer::PreviewOptions::default())?;
    println!("wrote {} and {}", exr.display(), png.display());
    Ok(())
}
