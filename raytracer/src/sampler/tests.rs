use super::*;

#[test]
fn values_depend_only_on_the_key() {
    let mut a = PixelSampler::new(7, 3, 10, 20);
    let mut b = PixelSampler::new(7, 3, 10, 20);
    // Draw b's samples in a different order: values must still match.
    b.start_sample(5);
    let b5: Vec<f32> = (0..300).map(|_| b.next_1d()).collect();
    b.start_sample(2);
    let b2: Vec<f32> = (0..300).map(|_| b.next_1d()).collect();
    a.start_sample(2);
    let a2: Vec<f32> = (0..300).map(|_| a.next_1d()).collect();
    a.start_sample(5);
    let a5: Vec<f32> = (0..300).map(|_| a.next_1d()).collect();
    assert_eq!(a2, b2);
    assert_eq!(a5, b5);
    assert!(a2.iter().chain(&a5).all(|v| (0.0..1.0).contains(v)));
}

#[test]
fn buffered_values_equal_one_at_a_time_sobol() {
    let mut s = PixelSampler::new(3, 9, 17, 5);
    for i in [0u32, 1, 63, 1000] {
        s.start_sample(i);
        for d in 0..40 {
            assert_eq!(s.next_1d(), sobol_burley::sample(i, d, s.scramble), "sample {i} dim {d}");
        }
    }
}

#[test]
fn pixels_and_frames_decorrelate() {
    let first = |seed, frame, x, y| {
        let mut s = PixelSampler::new(seed, frame, x, y);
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
fn first_dimension_is_stratified() {
    // 64 Sobol points put exactly one point in each interval [k/64, (k+1)/64).
    let mut s = PixelSampler::new(11, 0, 3, 4);
    let mut seen = [false; 64];
    for i in 0..64 {
        s.start_sample(i);
        seen[(s.next_1d() * 64.0) as usize] = true;
    }
    assert!(seen.iter().all(|&b| b));
}

#[test]
fn fallback_is_uniform_enough() {
    let mut s = PixelSampler::new(0, 0, 0, 0);
    let n = 4096;
    let mut sum = 0.0;
    for i in 0..n {
        s.start_sample(i);
        s.dimension = sobol_burley::NUM_DIMENSIONS + 5;
        sum += s.next_1d();
    }
    let mean = sum / n as f32;
    assert!((mean - 0.5).abs() < 0.02, "{mean}");
}
