//! Cost of one texture lookup (`Texture::sample`) on a 1024 x 1024 RGBA8 texture at random
//! coordinates (cache-unfriendly, like the hits of incoherent path-tracing rays): bilinear
//! and nearest, sRGB and linear decoding.
//! `cargo bench -p kinetrace-raytracer --bench texture -- --warm-up-time 1 --measurement-time 3`

use std::sync::Arc;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use kinetrace_raytracer::{ColorSpace, Texture, TextureFilter, WrapMode, glam::Vec2};

fn bench(c: &mut Criterion) {
    let n = 1024u32;
    let texels: Vec<u8> = (0..n * n * 4).map(|i| (i.wrapping_mul(2_654_435_761) >> 24) as u8).collect();
    let texels: Arc<[u8]> = Arc::from(texels);
    let mut s = 0x9E37_79B9u32;
    let uvs: Vec<Vec2> = (0..1 << 16)
        .map(|_| {
            let mut r = || {
                s ^= s << 13;
                s ^= s >> 17;
                s ^= s << 5;
                s as f32 / u32::MAX as f32 * 3.0 - 1.0
            };
            Vec2::new(r(), r())
        })
        .collect();
    let mut g = c.benchmark_group("texture_sample");
    g.throughput(Throughput::Elements(uvs.len() as u64));
    for (name, filter, space) in [
        ("bilinear_srgb", TextureFilter::Linear, ColorSpace::Srgb),
        ("bilinear_linear", TextureFilter::Linear, ColorSpace::Linear),
        ("nearest_srgb", TextureFilter::Nearest, ColorSpace::Srgb),
    ] {
        let tex = Texture::new(n, n, texels.clone(), WrapMode::Repeat, WrapMode::MirroredRepeat, filter).unwrap();
        g.bench_function(name, |b| {
            b.iter(|| uvs.iter().map(|&uv| tex.sample(uv, space).x).sum::<f32>());
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
