//! Comparing a frame with its golden frame, channel group by channel group ("AOV"), each
//! with its own rule:
//!
//! | AOV | channels | exact mode | tolerant mode |
//! |---|---|---|---|
//! | beauty | `R G B` | equal samples | on sRGB-encoded values: at most `fail_percent` % of pixels over `fail`, none over `hard_fail`; mean FLIP <= `flip_mean` |
//! | alpha, albedo | `A`, `albedo.*` | equal | like the beauty, on the stored values |
//! | depth | `Z` | equal (misses stay infinite) | `abs(dz) / z <= depth_relative` for all but `fail_percent` %; a hit may not become a miss beyond that share either |
//! | normal | `N.*` | equal | angle <= `normal_deg` for all but `fail_percent` % |
//! | ids, masks | `id.*`, `check.*` | equal | at most `id_percent` % of pixels differ |
//! | anything else | | equal | like the albedo |
//!
//! A pixel's error over several channels is its largest channel error. Before any of that:
//! a NaN anywhere, or an infinity anywhere but a miss in `Z`, fails the frame; so do a
//! different size or channel set, with the reason.

use serde::{Deserialize, Serialize};

use super::case::{CompareMode, ImageTolerances};
use super::flip;
use super::image::{FrameImage, encode_srgb};

/// One AOV's verdict and numbers.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct AovComparison {
    /// The AOV (`beauty`, `albedo`, `depth`, `normal`, an id or mask layer).
    pub aov: String,
    /// The EXR channels compared for it.
    pub channels: Vec<String>,
    /// The rule applied, in words.
    pub rule: String,
    /// The AOV is within its rule.
    pub passed: bool,
    /// Largest per-pixel error (in the rule's unit) and where, `[x, y]`.
    pub max_error: f64,
    /// The pixel of `max_error`; `None` when no pixel differs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_at: Option<[usize; 2]>,
    /// Mean per-pixel error over the finite errors, in the rule's unit.
    pub mean_error: f64,
    /// Pixels over the rule's threshold (any difference in exact mode).
    pub pixels_over: usize,
    /// `pixels_over` as a percentage (0 to 100) of the image's pixels.
    pub percent_over: f64,
    /// The verdict in words, for the report.
    pub message: String,
}

/// A frame against its golden frame.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct ImageComparison {
    /// No problem and every AOV within its rule (and the FLIP mean within its limit).
    pub passed: bool,
    /// The mode the frames were compared in (`exact` or `tolerant`).
    pub mode: CompareMode,
    /// Width of the new frame, pixels.
    pub width: usize,
    /// Height of the new frame, pixels.
    pub height: usize,
    /// Why the frames could not be compared or are invalid (size, channels, NaN/Inf).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub problems: Vec<String>,
    /// One verdict per AOV compared.
    pub aovs: Vec<AovComparison>,
    /// Mean and largest LDR-FLIP of the beauty (tolerant mode, or exact mode when the
    /// beauty differs).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub flip_mean: Option<f64>,
    /// Largest per-pixel LDR-FLIP of the beauty, when computed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub flip_max: Option<f64>,
}

impl ImageComparison {
    /// One line per failed AOV or problem.
    pub fn failures(&self) -> Vec<String> {
        let mut out = self.problems.clone();
        out.extend(self.aovs.iter().filter(|a| !a.passed).map(|a| format!("{}: {}", a.aov, a.message)));
        out
    }
}

/// What kind of rule a channel group gets.
#[derive(Clone, Copy, PartialEq)]
enum Rule {
    Beauty,
    Value,
    Depth,
    Normal,
    Id,
}

/// The channel groups of a frame, in report order.
fn groups(names: &[&String]) -> Vec<(String, Vec<String>, Rule)> {
    let has = |n: &str| names.iter().any(|c| c.as_str() == n);
    let mut out: Vec<(String, Vec<String>, Rule)> = Vec::new();
    let mut used: Vec<String> = Vec::new();
    let mut take = |aov: &str, chans: Vec<String>, rule: Rule, out: &mut Vec<_>| {
        if !chans.is_empty() {
            used.extend(chans.iter().cloned());
            out.push((aov.to_string(), chans, rule));
        }
    };
    let pick = |list: &[&str]| list.iter().filter(|c| has(c)).map(|c| c.to_string()).collect::<Vec<_>>();
    take("beauty", pick(&["R", "G", "B"]), Rule::Beauty, &mut out);
    take("alpha", pick(&["A"]), Rule::Value, &mut out);
    take("depth", pick(&["Z"]), Rule::Depth, &mut out);
    take("normal", pick(&["N.X", "N.Y", "N.Z"]), Rule::Normal, &mut out);
    take("albedo", pick(&["albedo.R", "albedo.G", "albedo.B"]), Rule::Value, &mut out);
    for n in names {
        if n.starts_with("id.") || n.starts_with("check.") {
            take(n, vec![n.to_string()], Rule::Id, &mut out);
        }
    }
    let rest: Vec<String> = names.iter().filter(|n| !used.contains(n)).map(|n| n.to_string()).collect();
    for n in rest {
        out.push((n.clone(), vec![n], Rule::Value));
    }
    out
}

/// NaN and infinities (an infinite `Z` is a miss, and allowed).
fn nonfinite_problems(which: &str, img: &FrameImage) -> Vec<String> {
    let mut out = Vec::new();
    for (name, v) in &img.channels {
        let bad: Vec<usize> = v
            .iter()
            .enumerate()
            .filter(|(_, x)| x.is_nan() || (x.is_infinite() && !(name == "Z" && **x > 0.0)))
            .map(|(i, _)| i)
            .collect();
        if let Some(&first) = bad.first() {
            out.push(format!(
                "the {which} frame's channel {name} has {} NaN or infinite sample(s), the first at ({}, {})",
                bad.len(),
                first % img.width.max(1),
                first / img.width.max(1)
            ));
        }
    }
    out
}

/// Compares `new` against `golden`; also returns the FLIP map when one was computed.
pub fn compare_frames(
    golden: &FrameImage,
    new: &FrameImage,
    tol: &ImageTolerances,
) -> (ImageComparison, Option<Vec<f32>>) {
    let mut result = ImageComparison {
        passed: false,
        mode: tol.mode,
        width: new.width,
        height: new.height,
        problems: Vec::new(),
        aovs: Vec::new(),
        flip_mean: None,
        flip_max: None,
    };
    if (golden.width, golden.height) != (new.width, new.height) {
        result
            .problems
            .push(format!("size differs: golden {}x{}, new {}x{}", golden.width, golden.height, new.width, new.height));
        return (result, None);
    }
    let missing: Vec<&String> = golden.channels.keys().filter(|k| !new.channels.contains_key(*k)).collect();
    let extra: Vec<&String> = new.channels.keys().filter(|k| !golden.channels.contains_key(*k)).collect();
    if !missing.is_empty() || !extra.is_empty() {
        let list = |v: &[&String]| {
            if v.is_empty() { "none".to_string() } else { v.iter().map(|s| s.as_str()).collect::<Vec<_>>().join(", ") }
        };
        result.problems.push(format!(
            "channel set differs: missing from the new frame: {}; not in the golden frame: {}",
            list(&missing),
            list(&extra)
        ));
        return (result, None);
    }
    result.problems.extend(nonfinite_problems("golden", golden));
    result.problems.extend(nonfinite_problems("new", new));
    let names: Vec<&String> = new.channels.keys().collect();
    let (w, n) = (new.width, new.width * new.height);
    for (aov, chans, rule) in groups(&names) {
        let g: Vec<&[f64]> = chans.iter().map(|c| golden.channel(c).expect("same channel set")).collect();
        let t: Vec<&[f64]> = chans.iter().map(|c| new.channel(c).expect("same channel set")).collect();
        // `auto` unresolved (a caller that did not call `check::resolve_mode`) is exact: the strict side.
        let exact = tol.mode != CompareMode::Tolerant;
        // Per-pixel error in the rule's unit, and whether it is over the threshold.
        let mut errors = vec![0.0f64; n];
        let mut over = vec![false; n];
        let mut hard = 0usize;
        for i in 0..n {
            let same = (0..chans.len()).all(|c| g[c][i] == t[c][i] || (g[c][i].is_nan() && t[c][i].is_nan()));
            let e = match rule {
                Rule::Beauty => (0..chans.len())
                    .map(|c| (encode_srgb(g[c][i]) as f64 - encode_srgb(t[c][i]) as f64).abs())
                    .fold(0.0, f64::max),
                Rule::Value => (0..chans.len()).map(|c| (g[c][i] - t[c][i]).abs()).fold(0.0, f64::max),
                Rule::Depth => {
                    let (a, b) = (g[0][i], t[0][i]);
                    if a == b {
                        0.0
                    } else if a.is_infinite() || b.is_infinite() {
                        f64::INFINITY
                    } else {
                        (a - b).abs() / a.abs().max(1e-12)
                    }
                }
                Rule::Normal => {
                    let dot: f64 = (0..chans.len()).map(|c| g[c][i] * t[c][i]).sum();
                    let la: f64 = (0..chans.len()).map(|c| g[c][i] * g[c][i]).sum::<f64>().sqrt();
                    let lb: f64 = (0..chans.len()).map(|c| t[c][i] * t[c][i]).sum::<f64>().sqrt();
                    if same {
                        0.0
                    } else if la == 0.0 || lb == 0.0 {
                        180.0
                    } else {
                        (dot / (la * lb)).clamp(-1.0, 1.0).acos().to_degrees()
                    }
                }
                Rule::Id => {
                    if same {
                        0.0
                    } else {
                        1.0
                    }
                }
            };
            errors[i] = if same { 0.0 } else { e };
            over[i] = if exact {
                !same
            } else {
                match rule {
                    Rule::Beauty | Rule::Value => e > tol.fail,
                    Rule::Depth => e > tol.depth_relative,
                    Rule::Normal => e > tol.normal_deg,
                    Rule::Id => !same,
                }
            };
            if !exact && matches!(rule, Rule::Beauty | Rule::Value) && e > tol.hard_fail {
                hard += 1;
            }
        }
        let pixels_over = over.iter().filter(|o| **o).count();
        let percent_over = if n == 0 { 0.0 } else { 100.0 * pixels_over as f64 / n as f64 };
        let (mut max_error, mut max_at) = (0.0, None);
        for (i, &e) in errors.iter().enumerate() {
            if e > max_error {
                max_error = e;
                max_at = Some([i % w, i / w]);
            }
        }
        let finite: Vec<f64> = errors.iter().copied().filter(|e| e.is_finite()).collect();
        let mean_error = if finite.is_empty() { 0.0 } else { finite.iter().sum::<f64>() / finite.len() as f64 };
        let (allowed, rule_text) = if exact {
            (0.0, "exact: every sample equal".to_string())
        } else {
            match rule {
                Rule::Beauty => (
                    tol.fail_percent,
                    format!(
                        "sRGB difference <= {} for all but {}% of pixels, none over {}; mean FLIP <= {}",
                        tol.fail, tol.fail_percent, tol.hard_fail, tol.flip_mean
                    ),
                ),
                Rule::Value => (
                    tol.fail_percent,
                    format!(
                        "difference <= {} for all but {}% of pixels, none over {}",
                        tol.fail, tol.fail_percent, tol.hard_fail
                    ),
                ),
                Rule::Depth => (
                    tol.fail_percent,
                    format!(
                        "relative depth difference <= {} for all but {}% of pixels",
                        tol.depth_relative, tol.fail_percent
                    ),
                ),
                Rule::Normal => (
                    tol.fail_percent,
                    format!("normals within {} degrees for all but {}% of pixels", tol.normal_deg, tol.fail_percent),
                ),
                Rule::Id => (tol.id_percent, format!("at most {}% of pixels differ", tol.id_percent)),
            }
        };
        let passed = if exact { pixels_over == 0 } else { percent_over <= allowed && hard == 0 };
        let at = max_at.map_or(String::new(), |[x, y]| format!(", largest {max_error:.4} at ({x}, {y})"));
        let message = if pixels_over == 0 && hard == 0 {
            if max_error == 0.0 { "identical".to_string() } else { format!("within tolerance{at}") }
        } else if hard > 0 {
            format!("{hard} pixel(s) over the hard limit {}{at}", tol.hard_fail)
        } else {
            format!("{pixels_over} pixel(s) ({percent_over:.2}%) differ beyond the rule (allowed {allowed}%){at}")
        };
        result.aovs.push(AovComparison {
            aov,
            channels: chans,
            rule: rule_text,
            passed,
            max_error,
            max_at,
            mean_error,
            pixels_over,
            percent_over,
            message,
        });
    }
    // FLIP on the beauty: always in tolerant mode; in exact mode only when the beauty differs.
    let beauty_differs = result.aovs.iter().any(|a| a.aov == "beauty" && a.pixels_over > 0);
    let has_rgb = ["R", "G", "B"].iter().all(|c| new.channels.contains_key(*c));
    let mut map = None;
    if has_rgb && (tol.mode == CompareMode::Tolerant || beauty_differs) {
        let m = flip::flip_map(&golden.srgb(), &new.srgb(), new.width, new.height, flip::PIXELS_PER_DEGREE);
        let mean = flip::mean(&m);
        result.flip_mean = Some(mean);
        result.flip_max = Some(m.iter().copied().fold(0.0f32, f32::max) as f64);
        if tol.mode == CompareMode::Tolerant
            && mean > tol.flip_mean
            && let Some(b) = result.aovs.iter_mut().find(|a| a.aov == "beauty")
        {
            b.passed = false;
            b.message = format!("mean FLIP {mean:.4} over {}; {}", tol.flip_mean, b.message);
        }
        map = Some(m);
    }
    result.passed = result.problems.is_empty() && result.aovs.iter().all(|a| a.passed);
    (result, map)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap;

    fn frame(w: usize, h: usize, f: impl Fn(&str, usize) -> f64) -> FrameImage {
        let mut channels = BTreeMap::new();
        for c in ["R", "G", "B", "A", "Z", "N.X", "N.Y", "N.Z", "id.mesh"] {
            channels.insert(c.to_string(), (0..w * h).map(|i| f(c, i)).collect());
        }
        FrameImage { width: w, height: h, channels }
    }

    fn base(c: &str, i: usize) -> f64 {
        match c {
            "Z" => {
                if i.is_multiple_of(7) {
                    f64::INFINITY
                } else {
                    2.0 + i as f64 * 0.01
                }
            }
            "N.Z" => 1.0,
            "N.X" | "N.Y" => 0.0,
            "id.mesh" => {
                if i.is_multiple_of(7) {
                    u32::MAX as f64
                } else {
                    0.0
                }
            }
            "A" => 1.0,
            _ => 0.25 + (i % 5) as f64 * 0.1,
        }
    }

    fn aov<'a>(c: &'a ImageComparison, name: &str) -> &'a AovComparison {
        c.aovs.iter().find(|a| a.aov == name).unwrap()
    }

    #[test]
    fn identical_frames_pass_in_both_modes() {
        let a = frame(24, 16, base);
        for mode in [CompareMode::Exact, CompareMode::Tolerant] {
            let (c, _) = compare_frames(&a, &a.clone(), &ImageTolerances { mode, ..Default::default() });
            assert!(c.passed, "{c:#?}");
            assert!(c.aovs.iter().all(|a| a.max_error == 0.0));
        }
    }

    #[test]
    fn one_changed_pixel_fails_exact_and_passes_tolerant_unless_over_the_hard_cap() {
        let a = frame(24, 16, base);
        let b = frame(24, 16, |c, i| if c == "R" && i == 30 { base(c, i) + 0.002 } else { base(c, i) });
        let (c, map) = compare_frames(&a, &b, &ImageTolerances::default());
        assert!(!c.passed && aov(&c, "beauty").pixels_over == 1 && aov(&c, "beauty").max_at == Some([6, 1]));
        assert!(map.is_some() && c.flip_mean.unwrap() > 0.0);
        let tolerant = ImageTolerances { mode: CompareMode::Tolerant, ..Default::default() };
        assert!(compare_frames(&a, &b, &tolerant).0.passed);
        let c2 = frame(24, 16, |c, i| if c == "G" && i == 30 { 5.0 } else { base(c, i) });
        let (c, _) = compare_frames(&a, &c2, &tolerant);
        assert!(!aov(&c, "beauty").passed && aov(&c, "beauty").message.contains("hard limit"), "{c:#?}");
    }

    #[test]
    fn each_aov_has_its_rule() {
        let a = frame(24, 16, base);
        let tolerant = ImageTolerances { mode: CompareMode::Tolerant, ..Default::default() };
        // Depth 0.1% off everywhere: within 1% relative.
        let b = frame(24, 16, |c, i| if c == "Z" { base(c, i) * 1.001 } else { base(c, i) });
        assert!(compare_frames(&a, &b, &tolerant).0.passed);
        // A hit turned into a miss on 10% of pixels fails the depth.
        let b = frame(24, 16, |c, i| if c == "Z" && i % 10 == 1 { f64::INFINITY } else { base(c, i) });
        assert!(!aov(&compare_frames(&a, &b, &tolerant).0, "depth").passed);
        // Normals tilted by 10 degrees everywhere fail; by 1 degree pass.
        for (deg, ok) in [(10.0f64, false), (1.0, true)] {
            let r = deg.to_radians();
            let b = frame(24, 16, |c, i| match c {
                "N.X" => r.sin(),
                "N.Z" => r.cos(),
                _ => base(c, i),
            });
            let c = compare_frames(&a, &b, &tolerant).0;
            assert_eq!(aov(&c, "normal").passed, ok, "{deg}: {c:#?}");
        }
        // Ids: a few pixels may differ in tolerant mode, none in exact mode.
        let b = frame(24, 16, |c, i| if c == "id.mesh" && i == 3 { 1.0 } else { base(c, i) });
        assert!(compare_frames(&a, &b, &tolerant).0.passed);
        assert!(!aov(&compare_frames(&a, &b, &ImageTolerances::default()).0, "id.mesh").passed);
    }

    #[test]
    fn nan_size_and_channels_fail_with_a_reason() {
        let a = frame(24, 16, base);
        let b = frame(24, 16, |c, i| if c == "B" && i == 17 { f64::NAN } else { base(c, i) });
        let tolerant = ImageTolerances { mode: CompareMode::Tolerant, ..Default::default() };
        let c = compare_frames(&a, &b, &tolerant).0;
        assert!(
            !c.passed && c.problems[0].contains("channel B has 1 NaN") && c.problems[0].contains("(17, 0)"),
            "{c:?}"
        );
        let b = frame(24, 16, |c, i| if c == "R" && i == 2 { f64::INFINITY } else { base(c, i) });
        assert!(!compare_frames(&a, &b, &tolerant).0.passed);
        let small = frame(20, 16, base);
        let c = compare_frames(&a, &small, &tolerant).0;
        assert!(!c.passed && c.problems[0].contains("golden 24x16, new 20x16"));
        let mut fewer = a.clone();
        fewer.channels.remove("Z");
        fewer.channels.insert("extra".into(), vec![0.0; 24 * 16]);
        let c = compare_frames(&a, &fewer, &tolerant).0;
        assert!(
            c.problems[0].contains("missing from the new frame: Z") && c.problems[0].contains("golden frame: extra")
        );
    }
}
