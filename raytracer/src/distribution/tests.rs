use super::*;

#[test]
fn one_d_density_follows_the_function() {
    let d = Distribution1D::new(vec![1.0, 0.0, 3.0, 4.0]);
    assert!((d.integral() - 2.0).abs() < 1e-12);
    assert_eq!(d.pdf_bin(1), 0.0);
    assert!((d.pdf_bin(3) - 2.0).abs() < 1e-6);
    // 800 stratified samples: bin counts proportional to f (100, 0, 300, 400).
    let mut counts = [0usize; 4];
    for k in 0..800 {
        let (x, i) = d.sample((k as f32 + 0.5) / 800.0);
        assert!((0.0..1.0).contains(&x) && i == (x * 4.0) as usize, "{x} {i}");
        counts[i] += 1;
    }
    assert_eq!(counts, [100, 0, 300, 400]);
    assert_eq!(d.sample(0.0).1, 0);
    assert!(d.sample(0.999_999_9).0 < 1.0);
}

#[test]
fn all_zero_is_uniform() {
    let d = Distribution1D::new(vec![0.0; 5]);
    assert_eq!(d.pdf_bin(2), 1.0);
    let (x, i) = d.sample(0.5);
    assert_eq!(i, 2);
    assert!((x - 0.5).abs() < 1e-6);
}

#[test]
fn two_d_pdf_integrates_to_one_and_matches_sampling() {
    let (w, h) = (3, 2);
    let values = [1.0, 2.0, 0.0, 0.5, 0.5, 4.0];
    let d = Distribution2D::new(&values, w, h);
    let integral: f32 = (0..h).flat_map(|r| (0..w).map(move |c| (c, r))).map(|(c, r)| d.pdf_cell(c, r)).sum();
    assert!((integral / (w * h) as f32 - 1.0).abs() < 1e-6);
    // Each cell's share of n x n stratified samples is pdf / (w h), up to one stratum row
    // (n samples) where a row boundary of the marginal falls inside a stratum.
    let n = 240;
    let mut counts = vec![0usize; w * h];
    for j in 0..n {
        for i in 0..n {
            let u = Vec2::new((i as f32 + 0.5) / n as f32, (j as f32 + 0.5) / n as f32);
            let (p, (c, r), pdf) = d.sample(u);
            assert_eq!((c, r), ((p.x * w as f32) as usize, (p.y * h as f32) as usize));
            assert_eq!(pdf, d.pdf_cell(c, r));
            counts[r * w + c] += 1;
        }
    }
    for (k, &count) in counts.iter().enumerate() {
        let want = d.pdf_cell(k % w, k / w) / (w * h) as f32 * (n * n) as f32;
        assert!((count as f32 - want).abs() <= n as f32 + 1.0, "cell {k}: {count} vs {want}");
    }
}

#[test]
fn the_guide_table_finds_what_the_full_search_finds() {
    // Zero bins, a spike, runs of equal values, and an all-zero (uniform) function.
    let mut state = 9u32;
    let mut next = || {
        state ^= state << 13;
        state ^= state >> 17;
        state ^= state << 5;
        state
    };
    let funcs: Vec<Vec<f32>> = vec![
        vec![1.0, 0.0, 3.0, 4.0],
        vec![0.0; 7],
        vec![0.0, 0.0, 1e6, 0.0, 1e-6, 0.0],
        (0..256).map(|i| if i % 5 == 0 { 0.0 } else { (next() % 1000) as f32 }).collect(),
        (0..97).map(|i| (i as f32 * 0.3).sin().abs() * 100.0).collect(),
    ];
    for func in funcs {
        let d = Distribution1D::new(func);
        let n = d.func.len();
        let full = |u: f32| d.cdf.partition_point(|&c| c <= u);
        // Every CDF value and its neighbours, the guide's own cut points, and random u.
        let mut us: Vec<f32> = d.cdf.iter().flat_map(|&c| [c, c.next_down(), c.next_up()]).collect();
        us.extend((0..=n).flat_map(|k| {
            let c = k as f32 / n as f32;
            [c, c.next_down(), c.next_up()]
        }));
        us.extend((0..2000).map(|_| (next() >> 8) as f32 / (1u32 << 24) as f32));
        us.extend([0.0, -0.0, 1.0 - f32::EPSILON / 2.0, 1.0, -1.0, 2.0, f32::NAN]);
        for u in us {
            assert_eq!(d.first_above(u), full(u), "n = {n}, u = {u:e}");
        }
    }
}
