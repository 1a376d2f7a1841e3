//! LDR-FLIP, the perceptual difference of Andersson, Nilsson, Akenine-Möller, Oskarsson,
//! Åström and Fairchild, "FLIP: A Difference Evaluator for Alternating Images", HPG 2020,
//! following NVIDIA's reference code (NVlabs/flip, `flip.py` and the C++ `FLIP.h`).
//!
//! Written here rather than taken from the `nv-flip` crate: that crate binds the C++ library
//! through a C++ build of its own (not available on every CI box) and its last release is
//! years old; the algorithm is ~200 lines. `tests/peers/flip/run.sh` checks this
//! implementation against NVIDIA's own (PyPI `flip-evaluator`) on kinetrace frames.
//!
//! Per pixel, for a reference and a test image in sRGB [0, 1]:
//!
//! 1. **Colour.** Both go to the opponent space YCxCz (linear sRGB -> CIE XYZ -> YCxCz,
//!    D65 white), are filtered per channel by contrast-sensitivity functions (sums of
//!    Gaussians in visual degrees, [`PIXELS_PER_DEGREE`] pixels to the degree), back to
//!    linear RGB clamped to the RGB cube, then to CIELAB with the Hunt adjustment
//!    (`a, b *= L / 100`). Their HyAB distance `|dL| + ||(da, db)||`, raised to `qc = 0.7`,
//!    is remapped so that `pc = 0.4` of the largest possible difference (green vs blue)
//!    maps to `pt = 0.95`: `dE_c` in [0, 1].
//! 2. **Features.** On the normalised achromatic channel `(Y + 16) / 116`, edges (first
//!    derivative of a Gaussian of 0.082 degrees) and points (second derivative) are
//!    detected in x and y; `dE_f = (max(|‖e_t‖ - ‖e_r‖|, |‖p_t‖ - ‖p_r‖|) / sqrt 2)^qf`,
//!    `qf = 0.5`.
//! 3. **FLIP** `= dE_c ^ (1 - dE_f)`: feature differences amplify colour differences.
//!
//! Image borders repeat the edge pixel (as the C++ code does).

use std::f64::consts::PI;

/// The reference viewing condition: a 0.7 m wide 4K display seen from 0.7 m
/// (`flip.py`'s default): `0.7 * 3840 / 0.7 * pi / 180` pixels per degree.
pub const PIXELS_PER_DEGREE: f64 = 0.7 * (3840.0 / 0.7) * (PI / 180.0);

const QC: f64 = 0.7;
const QF: f64 = 0.5;
const PC: f64 = 0.4;
const PT: f64 = 0.95;

/// Linear sRGB -> XYZ (the exact rationals of `flip.py`).
const RGB_TO_XYZ: [[f64; 3]; 3] = [
    [10135552.0 / 24577794.0, 8788810.0 / 24577794.0, 4435075.0 / 24577794.0],
    [2613072.0 / 12288897.0, 8788810.0 / 12288897.0, 887015.0 / 12288897.0],
    [1425312.0 / 73733382.0, 8788810.0 / 73733382.0, 70074185.0 / 73733382.0],
];
const XYZ_TO_RGB: [[f64; 3]; 3] = [
    [3.241003275, -1.537398934, -0.498615861],
    [-0.969224334, 1.875930071, 0.041554224],
    [0.055639423, -0.204011202, 1.057148933],
];

fn mul(m: &[[f64; 3]; 3], v: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|r| m[r][0] * v[0] + m[r][1] * v[1] + m[r][2] * v[2])
}

fn white() -> [f64; 3] {
    mul(&RGB_TO_XYZ, [1.0, 1.0, 1.0])
}

fn linear_to_ycxcz(rgb: [f64; 3]) -> [f64; 3] {
    let w = white();
    let xyz = mul(&RGB_TO_XYZ, rgb);
    let (x, y, z) = (xyz[0] / w[0], xyz[1] / w[1], xyz[2] / w[2]);
    [116.0 * y - 16.0, 500.0 * (x - y), 200.0 * (y - z)]
}

fn ycxcz_to_linear(c: [f64; 3]) -> [f64; 3] {
    let w = white();
    let y = (c[0] + 16.0) / 116.0;
    let x = c[1] / 500.0 + y;
    let z = y - c[2] / 200.0;
    mul(&XYZ_TO_RGB, [x * w[0], y * w[1], z * w[2]])
}

fn linear_to_hunt_lab(rgb: [f64; 3]) -> [f64; 3] {
    let w = white();
    let xyz = mul(&RGB_TO_XYZ, rgb);
    let delta: f64 = 6.0 / 29.0;
    let f = |t: f64| if t > delta.powi(3) { t.cbrt() } else { t / (3.0 * delta * delta) + 4.0 / 29.0 };
    let (fx, fy, fz) = (f(xyz[0] / w[0]), f(xyz[1] / w[1]), f(xyz[2] / w[2]));
    let l = 116.0 * fy - 16.0;
    [l, 0.01 * l * 500.0 * (fx - fy), 0.01 * l * 200.0 * (fy - fz)]
}

fn hyab(a: [f64; 3], b: [f64; 3]) -> f64 {
    (a[0] - b[0]).abs() + ((a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// A square kernel of radius `r` (row-major, `(2r+1)^2` weights).
struct Kernel {
    r: i64,
    w: Vec<f64>,
}

/// The contrast-sensitivity filters of the three opponent channels (Y, Cx, Cz): sums of
/// two Gaussians `a1 sqrt(pi/b1) exp(-pi^2 d^2 / b1) + a2 ...` in degrees, normalised.
fn csf_kernels(ppd: f64) -> [Kernel; 3] {
    const P: [[f64; 4]; 3] = [[1.0, 0.0047, 0.0, 1e-5], [1.0, 0.0053, 0.0, 1e-5], [34.1, 0.04, 13.5, 0.025]];
    let max_b = 0.04f64;
    let r = (3.0 * (max_b / (2.0 * PI * PI)).sqrt() * ppd).ceil() as i64;
    P.map(|[a1, b1, a2, b2]| {
        let mut w = Vec::with_capacity(((2 * r + 1) * (2 * r + 1)) as usize);
        for y in -r..=r {
            for x in -r..=r {
                let d2 = ((x * x + y * y) as f64) / (ppd * ppd);
                w.push(
                    a1 * (PI / b1).sqrt() * (-PI * PI * d2 / b1).exp()
                        + a2 * (PI / b2).sqrt() * (-PI * PI * d2 / b2).exp(),
                );
            }
        }
        let sum: f64 = w.iter().sum();
        w.iter_mut().for_each(|v| *v /= sum);
        Kernel { r, w }
    })
}

/// Edge (first derivative of a Gaussian) or point (second derivative) detector along x;
/// positive and negative weights each normalised to sum to 1 in magnitude.
fn feature_kernel(ppd: f64, points: bool) -> Kernel {
    let sd = 0.5 * 0.082 * ppd;
    let r = (3.0 * sd).ceil() as i64;
    let mut w = Vec::new();
    for y in -r..=r {
        for x in -r..=r {
            let g = (-((x * x + y * y) as f64) / (2.0 * sd * sd)).exp();
            let xf = x as f64;
            w.push(if points { (xf * xf / (sd * sd) - 1.0) * g } else { -xf * g });
        }
    }
    let pos: f64 = w.iter().filter(|v| **v > 0.0).sum();
    let neg: f64 = -w.iter().filter(|v| **v < 0.0).sum::<f64>();
    for v in &mut w {
        if *v > 0.0 {
            *v /= pos
        } else if *v < 0.0 {
            *v /= neg
        }
    }
    Kernel { r, w }
}

/// `img` convolved with `k` (transposed when `transpose`), borders clamped.
fn convolve(img: &[f64], width: usize, height: usize, k: &Kernel, transpose: bool) -> Vec<f64> {
    let (w, h, r) = (width as i64, height as i64, k.r);
    let side = 2 * r + 1;
    let mut out = vec![0.0; img.len()];
    for y in 0..h {
        for x in 0..w {
            let mut acc = 0.0;
            for dy in -r..=r {
                let sy = (y + dy).clamp(0, h - 1);
                for dx in -r..=r {
                    let sx = (x + dx).clamp(0, w - 1);
                    let (kx, ky) = if transpose { (dy, dx) } else { (dx, dy) };
                    acc += k.w[((ky + r) * side + kx + r) as usize] * img[(sy * w + sx) as usize];
                }
            }
            out[(y * w + x) as usize] = acc;
        }
    }
    out
}

/// The per-pixel FLIP error map (values in [0, 1]) of two sRGB images of the same size.
pub fn flip_map(reference: &[[f32; 3]], test: &[[f32; 3]], width: usize, height: usize, ppd: f64) -> Vec<f32> {
    assert_eq!(reference.len(), width * height);
    assert_eq!(test.len(), width * height);
    let csf = csf_kernels(ppd);
    let (edge, point) = (feature_kernel(ppd, false), feature_kernel(ppd, true));
    // Colour pipeline: filtered, Hunt-adjusted CIELAB per image.
    let prepare = |img: &[[f32; 3]]| {
        let opp: Vec<[f64; 3]> = img.iter().map(|p| linear_to_ycxcz(p.map(|c| jobs::srgb::decode(c as f64)))).collect();
        let filtered: Vec<Vec<f64>> = (0..3)
            .map(|c| convolve(&opp.iter().map(|p| p[c]).collect::<Vec<_>>(), width, height, &csf[c], false))
            .collect();
        let lab: Vec<[f64; 3]> = (0..opp.len())
            .map(|i| {
                let rgb = ycxcz_to_linear([filtered[0][i], filtered[1][i], filtered[2][i]]).map(|c| c.clamp(0.0, 1.0));
                linear_to_hunt_lab(rgb)
            })
            .collect();
        // Feature pipeline: edges and points on the normalised achromatic channel.
        let y: Vec<f64> = opp.iter().map(|p| (p[0] + 16.0) / 116.0).collect();
        let norm = |k: &Kernel| {
            let (gx, gy) = (convolve(&y, width, height, k, false), convolve(&y, width, height, k, true));
            gx.iter().zip(&gy).map(|(a, b)| a.hypot(*b)).collect::<Vec<f64>>()
        };
        (lab, norm(&edge), norm(&point))
    };
    let (lab_r, edge_r, point_r) = prepare(reference);
    let (lab_t, edge_t, point_t) = prepare(test);
    let cmax = hyab(linear_to_hunt_lab([0.0, 1.0, 0.0]), linear_to_hunt_lab([0.0, 0.0, 1.0])).powf(QC);
    let pccmax = PC * cmax;
    (0..width * height)
        .map(|i| {
            let de = hyab(lab_r[i], lab_t[i]).powf(QC);
            let de_c =
                if de < pccmax { (PT / pccmax) * de } else { PT + ((de - pccmax) / (cmax - pccmax)) * (1.0 - PT) };
            let fd = (edge_t[i] - edge_r[i]).abs().max((point_t[i] - point_r[i]).abs());
            let de_f = (fd / 2f64.sqrt()).powf(QF);
            de_c.powf(1.0 - de_f) as f32
        })
        .collect()
}

/// The mean of a FLIP map (0 for an empty image).
pub fn mean(map: &[f32]) -> f64 {
    if map.is_empty() { 0.0 } else { map.iter().map(|&v| v as f64).sum::<f64>() / map.len() as f64 }
}

/// The magma colour map (matplotlib's, as FLIP's heat maps use), sampled at 9 stops and
/// interpolated linearly: `t` in [0, 1] -> sRGB8.
pub fn magma(t: f32) -> [u8; 3] {
    const STOPS: [[f32; 3]; 9] = [
        [0.0015, 0.0005, 0.0139],
        [0.0862, 0.0474, 0.2384],
        [0.2796, 0.0557, 0.4513],
        [0.4522, 0.1213, 0.5028],
        [0.6340, 0.1938, 0.4916],
        [0.8138, 0.2602, 0.4419],
        [0.9571, 0.4009, 0.3735],
        [0.9950, 0.6356, 0.4322],
        [0.9870, 0.9914, 0.7495],
    ];
    let x = t.clamp(0.0, 1.0) * 8.0;
    let i = (x.floor() as usize).min(7);
    let f = x - i as f32;
    [0, 1, 2].map(|c| ((STOPS[i][c] * (1.0 - f) + STOPS[i + 1][c] * f) * 255.0).round() as u8)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn image(w: usize, h: usize, f: impl Fn(usize, usize) -> [f32; 3]) -> Vec<[f32; 3]> {
        (0..w * h).map(|i| f(i % w, i / w)).collect()
    }

    #[test]
    fn equal_images_have_zero_error() {
        let a = image(20, 12, |x, y| [x as f32 / 20.0, y as f32 / 12.0, 0.3]);
        let m = flip_map(&a, &a, 20, 12, PIXELS_PER_DEGREE);
        assert!(m.iter().all(|&v| v == 0.0));
    }

    #[test]
    fn green_against_blue_is_near_the_maximum_and_errors_grow_with_the_difference() {
        let g = image(16, 16, |_, _| [0.0, 1.0, 0.0]);
        let b = image(16, 16, |_, _| [0.0, 0.0, 1.0]);
        let m = mean(&flip_map(&g, &b, 16, 16, PIXELS_PER_DEGREE));
        assert!((m - 1.0).abs() < 1e-6, "{m}");
        let grey = |v: f32| image(16, 16, move |_, _| [v, v, v]);
        let small = mean(&flip_map(&grey(0.5), &grey(0.52), 16, 16, PIXELS_PER_DEGREE));
        let large = mean(&flip_map(&grey(0.5), &grey(0.7), 16, 16, PIXELS_PER_DEGREE));
        assert!(0.0 < small && small < large && large < 1.0, "{small} {large}");
    }

    #[test]
    fn a_moved_edge_is_a_feature_difference() {
        let a = image(32, 8, |x, _| if x < 16 { [0.2; 3] } else { [0.8; 3] });
        let b = image(32, 8, |x, _| if x < 18 { [0.2; 3] } else { [0.8; 3] });
        let m = flip_map(&a, &b, 32, 8, PIXELS_PER_DEGREE);
        assert!(m[16] > 0.5 && m[0] < 1e-3 && m[31] < 1e-3, "{:?}", &m[..32]);
    }

    #[test]
    fn colour_space_round_trip() {
        for rgb in [[0.2, 0.5, 0.9], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]] {
            let back = ycxcz_to_linear(linear_to_ycxcz(rgb));
            for c in 0..3 {
                assert!((back[c] - rgb[c]).abs() < 1e-6, "{rgb:?} -> {back:?}");
            }
        }
        assert_eq!(magma(0.0), [0, 0, 4]);
        assert_eq!(magma(1.0), [252, 253, 191]);
    }
}
