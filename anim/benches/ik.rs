//! IK solve time per frame: a full-body rig (25 joints) with four limb goals (hands from the
//! shoulders, feet from the hips) following keyed paths, sampled frame after frame the way the
//! render pipeline does (each frame warm-starts from the cached previous one). Goal: well
//! under 1 ms per frame. Also the 10-link chain of the accuracy test, one solve per target.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use glam::{DAffine3, DQuat, DVec3};
use kinetrace_anim::clip::IkClip;
use kinetrace_anim::ik::{Chain, IkDesc, SolveParams, Solver, chain_path, solve};
use kinetrace_anim::{Clip, Pose};
use kinetrace_anim::{Joint, JointKind, Skeleton, Transform, forward_kinematics};

fn ball(twist_axis: DVec3, swing_deg: f64) -> JointKind {
    JointKind::Ball {
        twist_axis,
        swing_limit: Some(swing_deg.to_radians()),
        twist_limits: Some((-60f64.to_radians(), 60f64.to_radians())),
    }
}

fn pin(axis: DVec3, lo: f64, hi: f64) -> JointKind {
    JointKind::Pin { axis, limits: Some((lo.to_radians(), hi.to_radians())) }
}

/// A humanoid: pelvis (free), three spine joints, neck, head; per side a clavicle, shoulder,
/// elbow, wrist, hand; hip, knee, ankle, toe. Y up, facing +z, metres.
fn humanoid() -> Skeleton {
    let mut j: Vec<Joint> = Vec::new();
    let mut add = |name: &str, parent: Option<usize>, offset: DVec3, kind: JointKind| {
        j.push(Joint { name: name.into(), parent, rest: Transform::from_translation(offset), kind });
        j.len() - 1
    };
    let pelvis = add("pelvis", None, DVec3::new(0.0, 0.95, 0.0), JointKind::Free);
    let s1 = add("spine1", Some(pelvis), DVec3::Y * 0.1, ball(DVec3::Y, 30.0));
    let s2 = add("spine2", Some(s1), DVec3::Y * 0.15, ball(DVec3::Y, 30.0));
    let s3 = add("spine3", Some(s2), DVec3::Y * 0.15, ball(DVec3::Y, 30.0));
    let neck = add("neck", Some(s3), DVec3::Y * 0.12, ball(DVec3::Y, 40.0));
    add("head", Some(neck), DVec3::Y * 0.12, JointKind::Fixed);
    for (side, x) in [("l", 1.0), ("r", -1.0)] {
        let clav = add(&format!("{side}_clavicle"), Some(s3), DVec3::new(0.05 * x, 0.08, 0.0), JointKind::Fixed);
        let sh = add(&format!("{side}_shoulder"), Some(clav), DVec3::X * (0.15 * x), ball(DVec3::X * x, 120.0));
        let el = add(
            &format!("{side}_elbow"),
            Some(sh),
            DVec3::X * (0.3 * x),
            pin(DVec3::Y, -150.0 * x.max(0.0), 150.0 * (-x).max(0.0)),
        );
        let wr = add(&format!("{side}_wrist"), Some(el), DVec3::X * (0.27 * x), ball(DVec3::X * x, 70.0));
        add(&format!("{side}_hand"), Some(wr), DVec3::X * (0.08 * x), JointKind::Fixed);
        let hip = add(&format!("{side}_hip"), Some(pelvis), DVec3::new(0.1 * x, -0.05, 0.0), ball(-DVec3::Y, 110.0));
        let knee = add(&format!("{side}_knee"), Some(hip), DVec3::Y * -0.44, pin(DVec3::X, 0.0, 150.0));
        let ankle = add(&format!("{side}_ankle"), Some(knee), DVec3::Y * -0.42, ball(DVec3::Z, 45.0));
        add(&format!("{side}_toe"), Some(ankle), DVec3::new(0.0, -0.05, 0.14), JointKind::Fixed);
    }
    Skeleton::new(j).unwrap()
}

/// Four goals moving on loops over two seconds.
fn limb_goals(solver: &str) -> String {
    let path = |c: [f64; 3], r: f64| {
        let keys: Vec<String> = (0..=8)
            .map(|k| {
                let a = k as f64 / 8.0 * std::f64::consts::TAU;
                let p = [c[0], c[1] + r * a.sin(), c[2] + r * a.cos()];
                format!(r#"{{"time": {}, "value": [{}, {}, {}]}}"#, k as f64 * 0.25, p[0], p[1], p[2])
            })
            .collect();
        format!(r#"{{"interpolation": "smooth", "keys": [{}]}}"#, keys.join(", "))
    };
    let goal = |eff: &str, root: &str, c: [f64; 3], r: f64| {
        format!(r#"{{"effector": "{eff}", "root": "{root}", "target": {}}}"#, path(c, r))
    };
    format!(
        r#"{{"solver": "{solver}", "goals": [{}, {}, {}, {}]}}"#,
        goal("l_wrist", "l_shoulder", [0.45, 1.2, 0.25], 0.15),
        goal("r_wrist", "r_shoulder", [-0.45, 1.25, 0.2], 0.15),
        goal("l_ankle", "l_hip", [0.12, 0.2, 0.1], 0.1),
        goal("r_ankle", "r_hip", [-0.12, 0.2, -0.05], 0.1),
    )
}

fn full_body(c: &mut Criterion) {
    let s = humanoid();
    let mut group = c.benchmark_group("ik_full_body_4_goals");
    for solver in Solver::ALL {
        let desc: IkDesc = serde_json::from_str(&limb_goals(solver.name())).unwrap();
        let clip = IkClip::bind(&desc, Clip::Rest, &s).unwrap();
        let mut pose = Pose::rest(&s);
        // Fill the warm-start cache for the 48 frames the bench cycles through.
        let mut reached = 0;
        let mut iterations = 0;
        for f in 1..=48 {
            let r = clip.sample(&s, f as f64 / 24.0, &mut pose);
            reached += r.iter().filter(|g| g.reached).count();
            iterations += r.iter().map(|g| g.iterations).sum::<u32>();
        }
        eprintln!("{}: {reached}/192 goals reached over 48 frames, {iterations} iterations", solver.name());
        let mut f = 0u32;
        group.bench_function(solver.name(), |b| {
            b.iter(|| {
                f = f % 48 + 1;
                black_box(clip.sample(&s, f as f64 / 24.0, &mut pose))
            })
        });
    }
    group.finish();
}

fn ten_link(c: &mut Criterion) {
    let mut joints = vec![Joint {
        name: "j0".into(),
        parent: None,
        rest: Transform::IDENTITY,
        kind: JointKind::Ball { twist_axis: DVec3::Y, swing_limit: None, twist_limits: None },
    }];
    for i in 1..=10 {
        let kind = if i < 10 { joints[0].kind } else { JointKind::Fixed };
        joints.push(Joint {
            name: format!("j{i}"),
            parent: Some(i - 1),
            rest: Transform::from_translation(DVec3::Y),
            kind,
        });
    }
    let s = Skeleton::new(joints).unwrap();
    let mut start = s.rest_pose();
    for t in start.iter_mut().take(10) {
        t.rotation = DQuat::from_rotation_z(0.05);
    }
    let mut world = Vec::new();
    forward_kinematics(&s, &start, DAffine3::IDENTITY, &mut world);
    let path = chain_path(&s, 0, 10).unwrap();
    let base = Chain::new(&s, &path, &start, &world);
    let target = DVec3::new(3.0, 5.0, -2.0);
    let mut group = c.benchmark_group("ik_10_link_one_solve");
    for solver in [Solver::Ccd, Solver::Fabrik, Solver::Dls, Solver::Gradient] {
        let params = SolveParams { tolerance: 1e-4, max_iterations: 2000, pole: None };
        group.bench_function(solver.name(), |b| {
            b.iter(|| {
                let mut chain = base.clone();
                black_box(solve(solver, &mut chain, target, &params, &mut |_| {}))
            })
        });
    }
    group.finish();
}

criterion_group!(benches, full_body, ten_link);
criterion_main!(benches);
