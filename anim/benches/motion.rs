//! Motion QA speed (issue 26): the four motion checks over a 10,000-frame clip of a
//! 38-joint skeleton (the CMU skeleton's size, End Sites included) at 120 fps, four contacts,
//! every check on. Goal: well under a second. The series is generated (smooth per-joint
//! motion with a little noise), so the bench needs no assets.

use criterion::{Criterion, criterion_group, criterion_main};
use glam::{DQuat, DVec3};
use kinetrace_anim::motion::{MotionLimits, MotionSeries, MotionSubject, analyse};

const FRAMES: usize = 10_000;
const JOINTS: usize = 38;

fn series() -> MotionSeries {
    let mut s = MotionSeries::new(120.0, JOINTS);
    let mut rng = 7u64;
    let mut noise = move || {
        rng = rng.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((rng >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 1e-4
    };
    for f in 0..FRAMES {
        let t = f as f64 / 120.0;
        for j in 0..JOINTS {
            let phase = j as f64 * 0.37;
            let lift = ((t * 6.0 + phase).sin()).max(0.0) * 0.2;
            s.positions.push(DVec3::new(t * 1.2 + noise(), lift + j as f64 * 0.04, noise()));
            s.rotations.push(DQuat::from_rotation_x((t * 5.0 + phase).sin() * 0.6));
        }
    }
    s
}

fn motion_checks(c: &mut Criterion) {
    let s = series();
    let subject = MotionSubject {
        names: (0..JOINTS).map(|j| format!("joint{j}")).collect(),
        size: 0.9,
        size_source: "leg length".into(),
        root: 0,
        contacts: vec![3, 4, 8, 9],
        feet: vec![0, 0, 1, 1],
        parents: Vec::new(),
        sole_offsets: vec![0.0; 4],
    };
    let limits = MotionLimits {
        foot_slide: Some(0.25),
        floor: Some(0.1),
        floor_height: None,
        hover_seconds: 0.25,
        pop: Some(12.0),
        jitter: Some(0.006),
    };
    let mut group = c.benchmark_group("motion_checks");
    group.sample_size(10);
    group.bench_function(format!("{FRAMES}_frames_{JOINTS}_joints"), |b| b.iter(|| analyse(&s, &subject, &limits)));
    group.finish();
}

criterion_group!(benches, motion_checks);
criterion_main!(benches);
