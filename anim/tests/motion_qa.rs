//! Motion QA on real motion (issue 26): the four checks ([`kinetrace_anim::motion`]) find
//! nothing on the clean sample clips (CMU 12_01 beyond its calibration T-pose on frame 0,
//! whose jump to the first captured pose is reported as a pop; 131_01; 131_03; the glTF
//! samples' own animations), and every defect the injector puts into a clean clip (a pop, a
//! slide, a sunk and a raised root, noise) is caught within a few frames of where it is,
//! with nothing flagged elsewhere. The lowest point here is the contacts' soles (the jobs
//! layer adds the skin; its calibration is `jobs/tests/motion_calibration.rs`).
//!
//! Assets: `$KINETRACE_ASSETS`, else `<repo>/../shared/assets`; missing assets skip with a
//! message, and fail under `CI`. Run with `--nocapture` for the detection figures.

use std::path::{Path, PathBuf};

use kinetrace_anim::motion::inject::{Defect, sample};
use kinetrace_anim::motion::{MotionAnalysis, MotionLimits, MotionSeries, MotionSubject, analyse};
use kinetrace_anim::{Clip, Rig, load_rig};

fn assets() -> Option<PathBuf> {
    test_support::require_asset(&[
        "bvh/cmu_12_01_walk.bvh",
        "bvh/cmu_131_01.bvh",
        "bvh/cmu_131_03.bvh",
        "gltf/Fox.glb",
        "gltf/CesiumMan-embedded-pre2020.gltf",
        "gltf/RiggedFigure.glb",
    ])
}

/// The defaults of the job spec's `checks` (kept equal by `jobs`' own test of them).
fn limits() -> MotionLimits {
    MotionLimits {
        foot_slide: Some(0.25),
        floor: Some(0.1),
        floor_height: None,
        hover_seconds: 0.25,
        pop: Some(12.0),
        jitter: Some(0.006),
    }
}

fn skin_joints(rig: &Rig) -> Option<Vec<bool>> {
    if rig.meshes.is_empty() || rig.source != kinetrace_anim::RigSource::Gltf {
        return None;
    }
    let mut mask = vec![false; rig.skeleton.len()];
    for m in &rig.meshes {
        for &j in &m.joints {
            mask[j] = true;
        }
    }
    Some(mask)
}

struct Case {
    label: String,
    rig: Rig,
    clip: Clip,
    fps: f64,
    frames: usize,
    subject: MotionSubject,
}

fn case(dir: &Path, file: &str, animation: Option<&str>, fps: f64) -> Case {
    let rig = load_rig(&dir.join(file)).unwrap();
    let clip = match animation {
        Some(a) => rig.animation(a).unwrap().clip.clone(),
        None => rig.default_clip(),
    };
    let (t0, t1) = clip.time_range();
    let frames = ((t1 - t0) * fps + 1e-6).floor() as usize + 1;
    let counted = skin_joints(&rig);
    let subject = MotionSubject::new(&rig.skeleton, counted.as_deref(), None, &[]);
    Case { label: format!("{file} {}", animation.unwrap_or("")), rig, clip, fps, frames, subject }
}

impl Case {
    fn series(&self, defects: &[Defect]) -> MotionSeries {
        let root = (0..self.rig.skeleton.len()).find(|&j| self.rig.skeleton.joint(j).parent.is_none()).unwrap();
        sample(&self.rig.skeleton, &self.clip, self.clip.time_range().0, self.fps, self.frames, root, defects)
    }

    fn joint(&self, name: &str) -> usize {
        self.rig.skeleton.find(name).unwrap_or_else(|| panic!("{}: no joint {name}", self.label))
    }
}

/// Every finding as (check, first frame, last frame, what).
fn findings(a: &MotionAnalysis) -> Vec<(&'static str, usize, usize, String)> {
    let mut out = Vec::new();
    for s in &a.slides {
        out.push(("foot_slide", s.start, s.end, format!("{} {:.3} at {:.2}/s", s.name, s.distance, s.speed)));
    }
    if let Some(f) = &a.floor {
        for p in &f.penetrations {
            out.push(("floor", p.start, p.end, format!("{} {:.3} below", p.subject, p.depth)));
        }
        for h in &f.hovers {
            out.push(("floor", h.start, h.end, format!("hover {:.3} fall {:.2}", h.height, h.fall)));
        }
    }
    for p in &a.pops {
        out.push(("pop", p.start, p.end, format!("{} {:.0} > {:.0}", p.name, p.acceleration, p.threshold)));
    }
    for j in &a.jitter {
        out.push(("jitter", j.start, j.end, format!("{} {:.4}", j.name, j.energy)));
    }
    out
}

/// The margins the clean clips keep: largest slide, deepest point, nearest pop and jitter.
fn margins(a: &MotionAnalysis) -> String {
    let slide = a.contacts.iter().flat_map(|t| &t.phases).map(|p| p.travel).fold(0.0, f64::max);
    let depth = a.floor.as_ref().map_or(0.0, |f| f.clearance.iter().map(|&c| -(c as f64)).fold(0.0, f64::max));
    let pop = a
        .pop_tracks
        .iter()
        .map(|t| t.acceleration.iter().map(|&v| v as f64).fold(0.0, f64::max) / t.threshold)
        .fold(0.0, f64::max);
    let jitter = a.jitter_tracks.iter().flat_map(|t| &t.energy).map(|&v| v as f64).fold(0.0, f64::max);
    format!(
        "contacts {}, phases {}, max slide {slide:.4}, max depth {depth:.4}, max pop ratio {pop:.2}, max jitter {jitter:.5}",
        a.contacts.len(),
        a.contacts.iter().map(|t| t.phases.len()).sum::<usize>()
    )
}

fn clean_cases(dir: &Path) -> Vec<Case> {
    vec![
        case(dir, "bvh/cmu_12_01_walk.bvh", None, 120.0),
        case(dir, "bvh/cmu_131_01.bvh", None, 120.0),
        case(dir, "bvh/cmu_131_03.bvh", None, 120.0),
        case(dir, "gltf/Fox.glb", Some("Survey"), 24.0),
        case(dir, "gltf/Fox.glb", Some("Walk"), 24.0),
        case(dir, "gltf/Fox.glb", Some("Run"), 24.0),
        case(dir, "gltf/CesiumMan-embedded-pre2020.gltf", None, 24.0),
        case(dir, "gltf/RiggedFigure.glb", None, 24.0),
    ]
}

#[test]
fn clean_clips_pass_and_the_cmu_12_t_pose_jump_is_a_pop() {
    let Some(dir) = assets() else { return };
    let mut failures = Vec::new();
    for c in clean_cases(&dir) {
        // Without a skin the lowest point is the contacts' soles, offset by their rest height:
        // the glTF samples' in-place loops do not stand on their rest soles, so their floor is
        // judged with the skin only (jobs/tests/motion_calibration.rs).
        let lim = if c.label.starts_with("gltf") { MotionLimits { floor: None, ..limits() } } else { limits() };
        let a = analyse(&c.series(&[]), &c.subject, &lim);
        let found = findings(&a);
        eprintln!(
            "{}: {} frames, size {:.3} ({}); {}",
            c.label,
            c.frames,
            c.subject.size,
            c.subject.size_source,
            margins(&a)
        );
        for f in &found {
            eprintln!("    {f:?}");
        }
        assert!(!c.subject.contacts.is_empty(), "{}: no contacts", c.label);
        // A defect of the captures themselves: 131_01's and 131_03's right thumb flips by
        // about 176 degrees on single frames (131_01: 178, 192, 237, 243, 751, 757, ...);
        // the pop check reports it.
        let found: Vec<_> = if c.label.contains("131_0") {
            assert!(found.iter().any(|f| f.0 == "pop" && f.3.starts_with("RThumb ")), "{}: the thumb flips", c.label);
            found
                .into_iter()
                .filter(|f| !(f.0 == "pop" && (f.3.starts_with("RThumb ") || f.3.starts_with("RightWrist "))))
                .collect()
        } else {
            found
        };
        if c.label.contains("12_01") {
            assert!(found.iter().any(|f| f.0 == "pop" && f.1 <= 1), "{}: the T-pose jump is a pop", c.label);
            failures.extend(found.into_iter().filter(|f| f.1 > 1).map(|f| (c.label.clone(), f)));
        } else {
            failures.extend(found.into_iter().map(|f| (c.label.clone(), f)));
        }
    }
    assert!(failures.is_empty(), "clean clips flagged: {failures:#?}");
}

#[test]
fn the_fox_stands_on_four_paws() {
    let Some(dir) = assets() else { return };
    let c = case(&dir, "gltf/Fox.glb", Some("Walk"), 24.0);
    let mut names: Vec<&str> = c.subject.contacts.iter().map(|&j| c.rig.skeleton.joint(j).name.as_str()).collect();
    names.sort();
    assert_eq!(names.len(), 4, "{names:?}");
    assert!(names.iter().all(|n| n.contains("Foot") || n.contains("Hand")), "{names:?}");
}

/// One defect into one clean clip: caught by `check` within `tolerance` frames of its
/// frames, and nothing flagged farther than `margin` frames from it.
fn detect(c: &Case, name: &str, defect: Defect, (first, last): (usize, usize), check: &str, margin: usize) {
    let clean = findings(&analyse(&c.series(&[]), &c.subject, &limits()));
    let a = analyse(&c.series(&[defect]), &c.subject, &limits());
    let found = findings(&a);
    let tolerance = 3;
    let near = |f: &(&str, usize, usize, String), m: usize| f.2 + m >= first && f.1 <= last + m;
    let hits: Vec<_> = found.iter().filter(|f| f.0 == check && near(f, tolerance)).collect();
    let elsewhere: Vec<_> = found.iter().filter(|f| !near(f, margin) && !clean.contains(f)).collect();
    eprintln!(
        "{} {name} at frames {first}-{last}: {} (elsewhere: {})",
        c.label,
        hits.iter().map(|f| format!("{} frames {}-{} {}", f.0, f.1, f.2, f.3)).collect::<Vec<_>>().join("; "),
        elsewhere.len()
    );
    assert!(!hits.is_empty(), "{} {name}: not caught; found {found:#?}", c.label);
    assert!(elsewhere.is_empty(), "{} {name}: flagged elsewhere: {elsewhere:#?}", c.label);
}

#[test]
fn injected_defects_are_caught_where_they_are_and_nowhere_else() {
    let Some(dir) = assets() else { return };
    let cases = [case(&dir, "bvh/cmu_131_01.bvh", None, 120.0), case(&dir, "gltf/Fox.glb", Some("Survey"), 24.0)];
    for c in &cases {
        let s = c.subject.size;
        let fps = c.fps;
        let duration = c.frames as f64 / fps;
        // Seconds into the clip, at `fraction` of its length.
        let at = |fraction: f64, plus: f64| ((fraction * duration + plus) * fps).round() as usize;
        let (knee, thigh) = if c.label.contains("Fox") {
            (c.joint("b_LeftLeg02_016"), c.joint("b_LeftLeg01_015"))
        } else {
            (c.joint("LeftKnee"), c.joint("LeftHip"))
        };
        let window = at(0.0, 0.5);
        let pop = at(0.5, 0.0);
        // At 24 fps a snap must exceed what fast motion does in a frame (see `pops`).
        let degrees = if fps >= 60.0 { 20.0 } else { 90.0 };
        detect(
            c,
            &format!("pop {degrees} deg"),
            Defect::Pop { joint: knee, frame: pop, degrees },
            (pop, pop),
            "pop",
            2,
        );
        let (a, b) = (at(0.2, 0.0), at(0.2, 1.0));
        detect(
            c,
            "slide 0.3 sizes in 1 s",
            Defect::Slide { start: a, end: b, distance: 0.3 * s },
            (a, b),
            "foot_slide",
            window,
        );
        let (a, b) = (at(0.6, 0.0), at(0.6, 0.5));
        let ramp = at(0.0, 0.1);
        detect(
            c,
            "sunk 0.15 sizes",
            Defect::Shift { start: a, end: b, offset: -0.15 * s, ramp },
            (a, b),
            "floor",
            window,
        );
        let (a, b) = (at(0.3, 0.0), at(0.3, 1.0));
        detect(
            c,
            "raised 0.25 sizes",
            Defect::Shift { start: a, end: b, offset: 0.25 * s, ramp },
            (a, b),
            "floor",
            window,
        );
        let (a, b) = (at(0.4, 0.0), at(0.4, 1.0));
        if !kinetrace_anim::motion::jitter::jitter_measurable(fps) {
            continue;
        }
        detect(
            c,
            "noise 1 deg",
            Defect::Noise { joint: thigh, start: a, end: b, degrees: 1.0 },
            (a, b),
            "jitter",
            window,
        );
    }
}
