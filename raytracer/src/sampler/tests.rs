use super::*;
use crate::simd::Simd;

fn frame(spp: u32) -> FrameSampler {
    FrameSampler::new(7, 3, 256, 192, spp)
}

/// Sample `index` of pixel `(x, y)`, dimensions `0..n` drawn one at a time.
fn draw_1d(f: &FrameSampler, x: u32, y: u32, index: u32, n: usize) -> Vec<f32> {
    let mut s = f.pixel(x, y);
    s.start_sample(index);
    (0..n).map(|_| s.next_1d()).collect()
}

/// True when the points put exactly one point in every cell of every `2^a x 2^(m - a)` grid
/// (the (0, m, 2)-net property of `2^m` points).
fn is_net(points: &[Vec2]) -> bool {
    let m = points.len().trailing_zeros();
    assert_eq!(points.len(), 1 << m);
    (0..=m).all(|a| {
        let (nx, ny) = (1u32 << a, 1u32 << (m - a));
        let mut seen = vec![false; points.len()];
        points.iter().all(|p| {
            let cell = ((p.y * ny as f32) as usize) * nx as usize + (p.x * nx as f32) as usize;
            !std::mem::replace(&mut seen[cell], true)
        })
    })
}

#[test]
fn values_depend_only_on_the_key() {
    let f = frame(16);
    // Draw b's samples in a different order, after other pixels: values must still match.
    let mut b = f.pixel(10, 20);
    b.start_sample(5);
    let b5: Vec<f32> = (0..300).map(|_| b.next_1d()).collect();
    b.start_sample(2);
    let b2: Vec<f32> = (0..300).map(|_| b.next_1d()).collect();
    let _ = draw_1d(&f, 11, 20, 2, 50);
    assert_eq!(draw_1d(&f, 10, 20, 2, 300), b2);
    assert_eq!(draw_1d(&f, 10, 20, 5, 300), b5);
    assert!(b2.iter().chain(&b5).all(|v| (0.0..1.0).contains(v)));
    // The cache of the pixel digits changes nothing: a fresh sampler per value agrees.
    for (d, &v) in b5.iter().enumerate().take(CACHED_DIMENSIONS + 10) {
        let mut s = f.pixel(10, 20);
        s.start_sample(5);
        s.dimension = d as u32;
        assert_eq!(s.next_1d(), v, "dimension {d}");
    }
}

#[test]
fn sobol_dimension_one_is_the_pascal_matrix_sequence() {
    // The first points of Sobol's second dimension in index order (not Gray-code order).
    let expect = [0.0, 0.5, 0.75, 0.25, 0.625, 0.125, 0.375, 0.875];
    for (i, &e) in expect.iter().enumerate() {
        assert_eq!(f64::from(sobol1_rev(i as u32).reverse_bits()) / 2f64.powi(32), e, "index {i}");
    }
    // A block of 2^m consecutive indices is a (0, m, 2)-net with dimension 0.
    let pts: Vec<Vec2> = (64u32..128)
        .map(|i| Vec2::new(u32_to_f32_norm(i.reverse_bits()), u32_to_f32_norm(sobol1_rev(i).reverse_bits())))
        .collect();
    assert!(is_net(&pts));
}

#[test]
fn each_pixel_is_a_stratified_net() {
    for spp in [16u32, 32, 64] {
        let f = frame(spp);
        for (x, y) in [(0, 0), (37, 101), (255, 191)] {
            let mut s = f.pixel(x, y);
            let mut lens = Vec::new();
            let mut later = Vec::new();
            let mut one = Vec::new();
            for i in 0..spp {
                s.start_sample(i);
                let _jitter = s.next_2d();
                lens.push(s.next_2d());
                one.push(s.next_1d());
                later.push(s.next_2d());
            }
            assert!(is_net(&lens), "spp {spp} pixel {x},{y}: dims 2-3");
            assert!(is_net(&later), "spp {spp} pixel {x},{y}: dims 5-6");
            let mut seen = vec![false; spp as usize];
            assert!(one.iter().all(|u| !std::mem::replace(&mut seen[(u * spp as f32) as usize], true)));
        }
    }
}

#[test]
fn neighbouring_pixels_share_a_larger_net() {
    // The blue-noise property: the samples of an aligned 2x2 block of pixels are together
    // a net of 4 spp points, in every dimension pair, so their errors cancel.
    let spp = 16;
    let f = frame(spp);
    for (x0, y0) in [(0, 0), (10, 6), (128, 64)] {
        for dim_pair in 0..4 {
            let mut pts = Vec::new();
            for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                let mut s = f.pixel(x0 + dx, y0 + dy);
                for i in 0..spp {
                    s.start_sample(i);
                    s.dimension = 2 * dim_pair;
                    pts.push(s.next_2d());
                }
            }
            assert!(is_net(&pts), "block at {x0},{y0}, dimensions {}", 2 * dim_pair);
        }
    }
    // Not so across a block boundary: pixels (1, 0) and (2, 0) belong to different blocks.
    let first = |x| draw_1d(&f, x, 0, 0, 1)[0];
    assert_ne!(first(1), first(2));
}

#[test]
fn any_spp_gives_uniform_values() {
    // A non-power-of-two spp uses the first spp indices of the pixel's block: every value is
    // still a uniform point, so the mean over many pixels is 1/2.
    let f = FrameSampler::new(1, 0, 64, 64, 13);
    let mut sum = 0.0f64;
    let mut n = 0;
    for y in 0..64 {
        for x in 0..64 {
            let mut s = f.pixel(x, y);
            for i in 0..13 {
                s.start_sample(i);
                for _ in 0..4 {
                    let u = s.next_1d();
                    assert!((0.0..1.0).contains(&u));
                    sum += f64::from(u);
                    n += 1;
                }
            }
        }
    }
    let mean = sum / f64::from(n);
    assert!((mean - 0.5).abs() < 0.003, "{mean}");
}

#[test]
fn pixels_seeds_and_frames_decorrelate() {
    let first = |seed, frame, x, y| {
        let f = FrameSampler::new(seed, frame, 64, 64, 16);
        let mut s = f.pixel(x, y);
        s.start_sample(0);
        s.next_1d()
    };
    let base = first(1, 0, 0, 0);
    assert_ne!(base, first(1, 1, 0, 0));
    assert_ne!(base, first(1, 0, 1, 0));
    assert_ne!(base, first(1, 0, 0, 1));
    assert_ne!(base, first(2, 0, 0, 0));
}

#[test]
fn past_the_sobol_limits_values_are_hashed_and_uniform() {
    let f = FrameSampler::new(0, 0, 4, 4, SOBOL_MAX_SAMPLES + 1);
    assert!(!f.sobol);
    let mut s = f.pixel(1, 2);
    let n = 4096;
    let mut sum = 0.0;
    for i in 0..n {
        s.start_sample(i);
        sum += s.next_1d();
    }
    let mean = sum / n as f32;
    assert!((mean - 0.5).abs() < 0.02, "{mean}");
    // An image too wide for a 64-bit index falls back too.
    assert!(!FrameSampler::new(0, 0, 1 << 31, 1, 1 << 16).sobol);
    assert!(FrameSampler::new(0, 0, 1 << 24, 1, 1 << 16).sobol);
}

#[test]
fn eight_samples_at_once_are_the_samples_one_by_one() {
    // spp 1 (no sample bits), 13 (not a power of two), 64, 4096 (Sobol limit region) and a
    // count past the Sobol limits (hashed fallback); cached and uncached dimensions.
    for spp in [1, 13, 64, 4096, SOBOL_MAX_SAMPLES + 1] {
        let f = frame(spp);
        for (x, y) in [(0, 0), (17, 5), (255, 191)] {
            for dimension in [0, 1, 5, 62, 63, 64, 90] {
                for (start, len) in [(0, 8), (8, 8), (3, 5), (spp.saturating_sub(8), 8), (0, 1)] {
                    let mut s = f.pixel(x, y);
                    let mut got = [Vec2::ZERO; lanes::LANES];
                    s.next_2d_of_samples(dimension, start, &mut got[..len], Simd::Avx2);
                    let mut want = [Vec2::ZERO; lanes::LANES];
                    f.pixel(x, y).next_2d_of_samples(dimension, start, &mut want[..len], Simd::Baseline);
                    let bits = |v: &[Vec2]| v.iter().map(|p| (p.x.to_bits(), p.y.to_bits())).collect::<Vec<_>>();
                    assert_eq!(
                        bits(&got[..len]),
                        bits(&want[..len]),
                        "spp {spp} pixel {x},{y} dim {dimension} from {start}"
                    );
                    for (k, w) in want[..len].iter().enumerate() {
                        let mut one = f.pixel(x, y);
                        one.start_sample(start + k as u32);
                        one.skip(dimension);
                        assert_eq!(one.next_2d(), *w);
                    }
                    // The sampler stands at the start of sample `start` afterwards.
                    let mut again = f.pixel(x, y);
                    again.start_sample(start);
                    assert_eq!(s.next_1d(), again.next_1d());
                }
            }
        }
    }
}
