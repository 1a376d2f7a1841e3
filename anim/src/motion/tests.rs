//! The four checks on synthetic series with known defects.

use glam::{DQuat, DVec3};

use super::*;

const FPS: f64 = 60.0;

/// Joint 0 the root (hips at height 1), joint 1 a foot: size 1, one contact, sole at 0.
fn subject() -> MotionSubject {
    MotionSubject {
        names: vec!["hips".into(), "foot".into()],
        size: 1.0,
        size_source: "leg length".into(),
        root: 0,
        contacts: vec![1],
        feet: vec![0],
        parents: Vec::new(),
        sole_offsets: vec![0.0],
    }
}

fn series(n: usize, frame: impl Fn(usize) -> ([DVec3; 2], [DQuat; 2])) -> MotionSeries {
    let mut s = MotionSeries::new(FPS, 2);
    for f in 0..n {
        let (p, r) = frame(f);
        s.positions.extend(p);
        s.rotations.extend(r);
    }
    s
}

fn limits() -> MotionLimits {
    MotionLimits {
        foot_slide: Some(0.1),
        floor: Some(0.03),
        floor_height: None,
        hover_seconds: 0.25,
        pop: Some(10.0),
        jitter: Some(0.004),
    }
}

/// A gentle swing of the foot joint's rotation, the same for every test.
fn swing(f: usize) -> DQuat {
    DQuat::from_rotation_x((f as f64 / FPS * 3.0).sin() * 0.4)
}

/// The foot: planted at x = 0 for frames 0-69, a step (up and forward 0.5) over 70-89,
/// planted at x = 0.5 from 90 on, moving along x at `slide` sizes per second.
fn stepping_foot(f: usize, slide: f64) -> DVec3 {
    match f {
        0..70 => DVec3::ZERO,
        70..90 => {
            let s = (f - 70) as f64 / 20.0;
            DVec3::new(0.5 * s, 0.3 * (std::f64::consts::PI * s).sin(), 0.0)
        }
        _ => DVec3::new(0.5 + slide * (f - 90) as f64 / FPS, 0.0, 0.0),
    }
}

#[test]
fn a_planted_foot_passes_and_a_sliding_one_is_named_with_its_distance_and_speed() {
    let clean = series(120, |f| ([DVec3::Y, stepping_foot(f, 0.0)], [DQuat::IDENTITY, swing(f)]));
    let a = analyse(&clean, &subject(), &limits());
    assert_eq!(a.contacts[0].phases.len(), 2, "{:?}", a.contacts[0].phases);
    assert!(a.slides.is_empty(), "{:?}", a.slides);
    let sliding = series(120, |f| ([DVec3::Y, stepping_foot(f, 0.4)], [DQuat::IDENTITY, swing(f)]));
    let a = analyse(&sliding, &subject(), &limits());
    assert_eq!(a.slides.len(), 1, "{:?}", a.slides);
    let s = &a.slides[0];
    assert_eq!(s.name, "foot");
    assert!((88..=94).contains(&s.start) && s.end == 119, "{s:?}");
    assert!((s.distance - 0.2).abs() < 0.04 && (s.speed - 0.4).abs() < 0.05, "{s:?}");
    // An in-place cycle: every planted frame moves back at 1.3 sizes/s (a treadmill) and
    // nothing slides, while a slide on top of it still does.
    let belt = |f: usize| DVec3::X * (-1.3 * f as f64 / FPS);
    let in_place = series(120, |f| ([DVec3::Y, stepping_foot(f, 0.0) + belt(f)], [DQuat::IDENTITY, swing(f)]));
    let a = analyse(&in_place, &subject(), &limits());
    assert!(a.slides.is_empty() && (a.treadmill[0] + 1.3).abs() < 0.05, "{:?} {:?}", a.slides, a.treadmill);
}

#[test]
fn the_floor_is_where_the_still_feet_are_and_a_sunk_stretch_is_below_it() {
    let sunk = |f: usize| if (100..=110).contains(&f) { -0.1 } else { 0.0 };
    let s = series(120, |f| ([DVec3::Y, stepping_foot(f, 0.0) + DVec3::Y * sunk(f)], [DQuat::IDENTITY, swing(f)]));
    let a = analyse(&s, &subject(), &limits());
    let floor = a.floor.as_ref().unwrap();
    assert!(floor.height.abs() < 1e-9, "{}", floor.height);
    assert_eq!(floor.source, floor::FloorSource::StillContacts);
    assert_eq!(floor.penetrations.len(), 1, "{:?}", floor.penetrations);
    let p = &floor.penetrations[0];
    assert_eq!((p.start, p.end, p.subject.as_str()), (100, 110, "foot"));
    assert!((p.depth - 0.1).abs() < 1e-9);
    // A given floor wins: 0.2 below, nothing penetrates.
    let given = MotionLimits { floor_height: Some(-0.2), ..limits() };
    assert!(analyse(&s, &subject(), &given).floor.unwrap().penetrations.is_empty());
}

#[test]
fn held_up_hovers_and_a_ballistic_flight_does_not() {
    // Frames 0-59 standing; 60-119 airborne; 120-179 standing.
    let flight = |f: usize, ballistic: bool| -> f64 {
        if !(60..120).contains(&f) {
            return 0.0;
        }
        let t = (f - 60) as f64 / FPS;
        if ballistic { 0.5 * floor::GRAVITY * t * (1.0 - t) } else { 0.2 }
    };
    for ballistic in [false, true] {
        let s = series(180, |f| {
            let up = DVec3::Y * flight(f, ballistic);
            ([DVec3::Y + up, up], [DQuat::IDENTITY, swing(f)])
        });
        let lim = MotionLimits { pop: None, ..limits() };
        let hovers = analyse(&s, &subject(), &lim).floor.unwrap().hovers;
        if ballistic {
            assert!(hovers.is_empty(), "{hovers:?}");
        } else {
            assert_eq!(hovers.len(), 1);
            assert!(hovers[0].start <= 62 && hovers[0].end >= 117 && hovers[0].fall.abs() < 0.05, "{hovers:?}");
        }
    }
}

#[test]
fn a_one_frame_snap_pops_on_its_frame_and_smooth_motion_does_not() {
    let s = series(200, |f| {
        let snap = if f == 120 { DQuat::from_rotation_z(0.3) } else { DQuat::IDENTITY };
        ([DVec3::Y, DVec3::new(0.0, 0.2, 0.0)], [DQuat::IDENTITY, swing(f) * snap])
    });
    let a = analyse(&s, &subject(), &MotionLimits { foot_slide: None, floor: None, ..limits() });
    assert_eq!(a.pops.len(), 1, "{:?}", a.pops);
    assert_eq!(a.pops[0].name, "foot");
    assert!((120..=121).contains(&a.pops[0].frame) && a.pops[0].start == 120, "{:?}", a.pops);
    assert!(a.pops[0].acceleration > a.pops[0].threshold);
    assert_eq!(a.pop_tracks[0].name, "foot", "the popping joint is plotted first");
    let clean = series(200, |f| ([DVec3::Y, DVec3::new(0.0, 0.2, 0.0)], [DQuat::IDENTITY, swing(f)]));
    assert!(analyse(&clean, &subject(), &limits()).pops.is_empty());
}

#[test]
fn a_root_that_jumps_in_position_pops_as_linear() {
    let s = series(100, |f| {
        let x = if f >= 50 { 0.2 } else { 0.0 } + f as f64 * 0.005;
        ([DVec3::new(x, 1.0, 0.0), DVec3::new(x, 0.0, 0.0)], [DQuat::IDENTITY; 2])
    });
    let a = analyse(&s, &subject(), &MotionLimits { foot_slide: None, floor: None, ..limits() });
    assert!(a.pops.iter().any(|p| p.linear && p.name == "hips" && (49..=50).contains(&p.frame)), "{:?}", a.pops);
}

#[test]
fn noise_is_jitter_where_it_is_and_a_single_spike_is_not() {
    let mut rng = 12345u64;
    let mut noise = move || {
        rng = rng.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (rng >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let mut jitter = vec![DVec3::ZERO; 300];
    for j in jitter.iter_mut().take(200).skip(100) {
        *j = DVec3::new(noise(), noise(), noise()) * 0.03;
    }
    jitter[40] = DVec3::X * 0.1;
    let s = series(300, |f| {
        let p = DVec3::new((f as f64 / FPS).sin(), 0.5, 0.0) + jitter[f];
        ([DVec3::Y, p], [DQuat::IDENTITY; 2])
    });
    let a = analyse(&s, &subject(), &MotionLimits { foot_slide: None, floor: None, pop: None, ..limits() });
    let spans: Vec<_> = a.jitter.iter().filter(|j| j.name == "foot").collect();
    assert_eq!(spans.len(), 1, "{:?}", a.jitter);
    assert!(spans[0].start >= 85 && spans[0].start <= 110 && spans[0].end >= 190 && spans[0].end <= 215, "{:?}", spans);
    assert!(a.jitter.iter().all(|j| j.name == "foot"));
}

#[test]
fn off_checks_find_nothing_and_tiny_series_are_safe() {
    let off =
        MotionLimits { foot_slide: None, floor: None, floor_height: None, hover_seconds: 0.2, pop: None, jitter: None };
    let s = series(50, |f| ([DVec3::Y, stepping_foot(f, 2.0)], [DQuat::IDENTITY, swing(f)]));
    let a = analyse(&s, &subject(), &off);
    assert!(a.contacts.is_empty() && a.floor.is_none() && a.pops.is_empty() && a.jitter.is_empty());
    for n in 0..4 {
        let s = series(n, |f| ([DVec3::Y, DVec3::ZERO], [DQuat::IDENTITY, swing(f)]));
        let a = analyse(&s, &subject(), &limits());
        assert_eq!(a.frames, n);
        assert!(a.pops.is_empty() && a.jitter.is_empty() && a.slides.is_empty());
    }
}

#[test]
fn runs_and_medians() {
    assert_eq!(runs([true, true, false, true]), vec![(0, 1), (3, 3)]);
    assert_eq!(runs([false, false]), vec![]);
    assert_eq!(median(&mut [3.0, 1.0, 2.0]), 2.0);
    assert!(median(&mut []).is_nan());
}
