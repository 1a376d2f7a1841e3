//! IK accuracy, limits, smoothness and warm-start determinism.

use glam::{DAffine3, DQuat, DVec3};
use kinetrace_anim::clip::IkClip;
use kinetrace_anim::ik::{Chain, IkDesc, SolveParams, Solver, chain_path, solve};
use kinetrace_anim::{Clip, Pose};
use kinetrace_anim::{Joint, JointKind, JointValue, Skeleton, Transform, forward_kinematics};

use test_support::Rng;

fn joint(name: &str, parent: Option<usize>, offset: DVec3, kind: JointKind) -> Joint {
    Joint { name: name.into(), parent, rest: Transform::from_translation(offset), kind }
}

const BALL: JointKind = JointKind::Ball { twist_axis: DVec3::X, swing_limit: None, twist_limits: None };

/// Shoulder (ball) at (0, 1, 0), elbow (pin about z), wrist: bones 0.6 and 0.45 along +x.
fn arm(elbow_kind: JointKind) -> Skeleton {
    Skeleton::new(vec![
        joint("torso", None, DVec3::Y, JointKind::Fixed),
        joint("shoulder", Some(0), DVec3::ZERO, BALL),
        joint("elbow", Some(1), DVec3::X * 0.6, elbow_kind),
        joint("wrist", Some(2), DVec3::X * 0.45, BALL),
    ])
    .unwrap()
}

/// A chain of `n` unit links of ball joints along +y.
fn links(n: usize) -> Skeleton {
    let mut joints = vec![joint("j0", None, DVec3::ZERO, BALL)];
    for i in 1..=n {
        let kind = if i < n { BALL } else { JointKind::Fixed };
        joints.push(joint(&format!("j{i}"), Some(i - 1), DVec3::Y, kind));
    }
    Skeleton::new(joints).unwrap()
}

fn chain_at(s: &Skeleton, root: &str, effector: &str, local: &[Transform]) -> Chain {
    let path = chain_path(s, s.find(root).unwrap(), s.find(effector).unwrap()).unwrap();
    let mut world = Vec::new();
    forward_kinematics(s, local, DAffine3::IDENTITY, &mut world);
    Chain::new(s, &path, local, &world)
}

fn world_of(s: &Skeleton, local: &[Transform]) -> Vec<DAffine3> {
    let mut world = Vec::new();
    forward_kinematics(s, local, DAffine3::IDENTITY, &mut world);
    world
}

fn random_rotation(rng: &mut Rng, max: f64) -> DQuat {
    DQuat::from_euler(glam::EulerRot::XYZ, rng.range(-max, max), rng.range(-max, max), rng.range(-max, max))
}

fn params(tolerance: f64, max_iterations: u32) -> SolveParams {
    SolveParams { tolerance, max_iterations, pole: None }
}

#[test]
fn two_bone_is_exact_for_every_reachable_target() {
    let s = arm(JointKind::Pin { axis: DVec3::Z, limits: None });
    let mut rng = Rng(1);
    let mut worst: f64 = 0.0;
    for _ in 0..200 {
        // A reachable target: the wrist of a random pose.
        let mut pose = s.rest_pose();
        pose[1].rotation = random_rotation(&mut rng, 3.0);
        pose[2].rotation = DQuat::from_rotation_z(rng.range(-3.1, 3.1));
        let target = world_of(&s, &pose)[3].translation;
        // Start from another random pose.
        let mut start = s.rest_pose();
        start[1].rotation = random_rotation(&mut rng, 1.0);
        start[2].rotation = DQuat::from_rotation_z(rng.range(-2.0, 2.0));
        let mut chain = chain_at(&s, "shoulder", "wrist", &start);
        let stats = solve(Solver::TwoBone, &mut chain, target, &params(1e-9, 1), &mut |_| {});
        assert_eq!(stats.iterations, 1);
        worst = worst.max(stats.residual);
    }
    assert!(worst < 1e-6, "worst two_bone residual {worst:e}");

    // The lecture's planar case: two pins with parallel axes, targets in their plane.
    let pin = JointKind::Pin { axis: DVec3::Z, limits: None };
    let leg = Skeleton::new(vec![
        joint("hip", None, DVec3::ZERO, pin),
        joint("knee", Some(0), DVec3::new(0.0, -0.5, 0.0), pin),
        joint("ankle", Some(1), DVec3::new(0.0, -0.4, 0.0), JointKind::Fixed),
    ])
    .unwrap();
    let mut worst: f64 = 0.0;
    for _ in 0..200 {
        let (t1, t2) = (rng.range(-3.1, 3.1), rng.range(-3.1, 3.1));
        let p = DVec3::new(0.5 * t1.sin() + 0.4 * (t1 + t2).sin(), -0.5 * t1.cos() - 0.4 * (t1 + t2).cos(), 0.0);
        let mut chain = chain_at(&leg, "hip", "ankle", &leg.rest_pose());
        worst = worst.max(solve(Solver::TwoBone, &mut chain, p, &params(1e-9, 1), &mut |_| {}).residual);
    }
    assert!(worst < 1e-6, "worst planar two_bone residual {worst:e}");
}

#[test]
fn two_bone_pole_chooses_the_elbow_side() {
    let s = arm(BALL);
    let target = DVec3::new(0.7, 1.3, 0.0);
    for pole in [DVec3::Z, -DVec3::Z, DVec3::Y] {
        let mut chain = chain_at(&s, "shoulder", "wrist", &s.rest_pose());
        let p = SolveParams { pole: Some(pole), ..params(1e-9, 1) };
        let stats = solve(Solver::TwoBone, &mut chain, target, &p, &mut |_| {});
        assert!(stats.residual < 1e-6);
        // The elbow sits on the pole's side of the shoulder-target line.
        let axis = (target - chain.origin(0)).normalize();
        let off = chain.origin(1) - chain.origin(0);
        let off = off - axis * off.dot(axis);
        let pp = pole - axis * pole.dot(axis);
        assert!(off.normalize().dot(pp.normalize()) > 1.0 - 1e-9, "pole {pole}: elbow offset {off}");
    }
}

#[test]
fn analytic_cases_boundary_root_behind_and_unreachable() {
    let s = arm(JointKind::Pin { axis: DVec3::Z, limits: None });
    let shoulder = DVec3::Y;
    for solver in Solver::ALL {
        let tol = 1e-6;
        let run = |target: DVec3| {
            let mut start = s.rest_pose();
            start[2].rotation = DQuat::from_rotation_z(0.4); // slightly bent
            let mut chain = chain_at(&s, "shoulder", "wrist", &start);
            let stats = solve(solver, &mut chain, target, &params(tol, 2000), &mut |_| {});
            (stats, chain.effector())
        };
        // On the workspace boundary (fully stretched), straight up. The stretched chain is
        // singular: CCD and gradient descent only creep toward it (error ~ 1/iterations).
        let (st, _) = run(shoulder + DVec3::Y * 1.05);
        let bound = if matches!(solver, Solver::Ccd | Solver::Gradient) { 1e-3 } else { 1e-4 };
        assert!(st.residual < bound, "{solver:?} boundary: {}", st.residual);
        // Behind the chain (the chain points along +x; the target is at -x).
        let (st, _) = run(shoulder + DVec3::new(-0.8, -0.1, 0.2));
        assert!(st.residual < 1e-4, "{solver:?} behind: {}", st.residual);
        // Beyond reach: stretch toward the target.
        let far = shoulder + DVec3::new(1.0, 2.0, -0.5);
        let (st, e) = run(far);
        let want = shoulder + (far - shoulder).normalize() * 1.05;
        assert!((e - want).length() < 1e-2, "{solver:?} unreachable: effector {e}, want {want}");
        assert!((st.residual - ((far - shoulder).length() - 1.05)).abs() < 1e-2);
    }
    // At the root: as close as the bones allow (|l1 - l2| = 0.15), for the analytic solver.
    let mut chain = chain_at(&s, "shoulder", "wrist", &s.rest_pose());
    let st = solve(Solver::TwoBone, &mut chain, shoulder, &params(1e-9, 4), &mut |_| {});
    assert!((st.residual - 0.15).abs() < 1e-6, "at the root: {}", st.residual);
}

/// A chain with every joint type and tight limits.
fn limited() -> Skeleton {
    Skeleton::new(vec![
        joint("base", None, DVec3::ZERO, JointKind::Pin { axis: DVec3::Y, limits: Some((-0.5, 0.8)) }),
        joint("slide", Some(0), DVec3::Y * 0.3, JointKind::Prismatic { axis: DVec3::Y, limits: Some((-0.1, 0.2)) }),
        joint(
            "ball",
            Some(1),
            DVec3::Y * 0.2,
            JointKind::Ball { twist_axis: DVec3::Y, swing_limit: Some(0.6), twist_limits: Some((-0.3, 0.3)) },
        ),
        joint("hinge", Some(2), DVec3::Y * 0.5, JointKind::Pin { axis: DVec3::Z, limits: Some((-1.2, 0.0)) }),
        joint("tip", Some(3), DVec3::Y * 0.4, JointKind::Fixed),
    ])
    .unwrap()
}

#[test]
fn no_solver_ever_leaves_the_joint_limits() {
    let s = limited();
    let mut rng = Rng(7);
    let mut max_excess: f64 = 0.0;
    let mut seen = 0usize;
    for solver in [Solver::Ccd, Solver::Fabrik, Solver::Dls, Solver::Gradient] {
        for _ in 0..40 {
            let target = DVec3::new(rng.range(-1.5, 1.5), rng.range(-0.5, 2.0), rng.range(-1.5, 1.5));
            let mut chain = chain_at(&s, "base", "tip", &s.rest_pose());
            solve(solver, &mut chain, target, &params(1e-5, 60), &mut |c: &Chain| {
                for (i, v) in c.values().iter().enumerate() {
                    if let Some(v) = v {
                        max_excess = max_excess.max(c.kind(i).limit_excess(v));
                        seen += 1;
                    }
                }
            });
        }
    }
    assert!(seen > 1000, "the observer saw only {seen} values");
    assert!(max_excess < 1e-9, "a value left its limits by {max_excess:e}");

    // two_bone with a limited ball shoulder and a limited pin elbow.
    let s = arm(JointKind::Pin { axis: DVec3::Z, limits: Some((0.0, 2.0)) });
    let mut joints = s.joints().to_vec();
    joints[1].kind = JointKind::Ball { twist_axis: DVec3::X, swing_limit: Some(0.7), twist_limits: Some((-0.2, 0.2)) };
    let s = Skeleton::new(joints).unwrap();
    let mut max_excess: f64 = 0.0;
    for _ in 0..100 {
        let target = DVec3::new(rng.range(-1.0, 1.0), rng.range(0.0, 2.0), rng.range(-1.0, 1.0));
        let mut chain = chain_at(&s, "shoulder", "wrist", &s.rest_pose());
        solve(Solver::TwoBone, &mut chain, target, &params(1e-9, 4), &mut |c: &Chain| {
            for (i, v) in c.values().iter().enumerate() {
                max_excess = max_excess.max(v.map_or(0.0, |v| c.kind(i).limit_excess(&v)));
            }
        });
    }
    assert!(max_excess < 1e-9, "two_bone left a limit by {max_excess:e}");
}

/// Iterations each solver needs on the notes' 10-link benchmark (§4.2).
fn ten_link_iterations(solver: Solver, max_iterations: u32) -> Vec<Option<u32>> {
    let s = links(10);
    let mut rng = Rng(2026);
    let mut start = s.rest_pose();
    for (i, t) in start.iter_mut().enumerate().take(10) {
        t.rotation = DQuat::from_rotation_z(if i % 2 == 0 { 0.05 } else { -0.03 }); // slightly bent
    }
    (0..200)
        .map(|_| {
            let mut pose = s.rest_pose();
            for t in pose.iter_mut().take(10) {
                t.rotation = random_rotation(&mut rng, 1.0);
            }
            let target = world_of(&s, &pose)[10].translation;
            let mut chain = chain_at(&s, "j0", "j10", &start);
            let st = solve(solver, &mut chain, target, &params(1e-4, max_iterations), &mut |_| {});
            (st.residual <= 1e-4).then_some(st.iterations)
        })
        .collect()
}

fn percentile(sorted: &[u32], p: f64) -> u32 {
    sorted[((sorted.len() as f64 - 1.0) * p).round() as usize]
}

/// Every solver reaches all 200 targets of the 10-link benchmark within 2000 iterations;
/// `fabrik` and `dls` at least 180 of them within 20 (the notes' goal), `gradient`, the
/// baseline, within its default budget of 500 steps. Measured (deterministic): ccd median 17,
/// p90 76, 111/200 within 20; fabrik median 8, p90 16, 196/200; dls median 7, p90 9, 200/200;
/// gradient median 32, p90 56, 7/200 within 20.
#[test]
fn ten_link_chain_fabrik_and_dls_reach_within_20_iterations() {
    let mut failures = Vec::new();
    for solver in [Solver::Ccd, Solver::Fabrik, Solver::Dls, Solver::Gradient] {
        let runs = ten_link_iterations(solver, 2000);
        let mut its: Vec<u32> = runs.iter().map(|r| r.unwrap_or(u32::MAX)).collect();
        its.sort_unstable();
        let within20 = its.iter().filter(|&&n| n <= 20).count();
        let converged = runs.iter().filter(|r| r.is_some()).count();
        println!(
            "10-link {:>8}: converged {converged}/200, within 20 iterations {within20}/200, median {}, p90 {}, max {}",
            solver.name(),
            percentile(&its, 0.5),
            percentile(&its, 0.9),
            its[its.len() - 1]
        );
        if converged < 200 {
            failures.push(format!("{}: reached {converged}/200 targets within 2000 iterations", solver.name()));
        }
        if matches!(solver, Solver::Fabrik | Solver::Dls) && within20 < 180 {
            failures.push(format!("{}: only {within20}/200 reached 1e-4 within 20 iterations", solver.name()));
        }
        let budget = solver.default_max_iterations();
        if solver == Solver::Gradient && its[its.len() - 1] > budget {
            failures
                .push(format!("gradient needed {} iterations, over its default budget {budget}", its[its.len() - 1]));
        }
    }
    assert!(failures.is_empty(), "{failures:?}");
}

fn ik_clip(json: &str, s: &Skeleton, base: Clip) -> Result<IkClip, String> {
    let de = &mut serde_json::Deserializer::from_str(json);
    let desc: IkDesc = serde_path_to_error::deserialize(de).map_err(|e| e.to_string())?;
    IkClip::bind(&desc, base, s).map_err(|e| e.to_string())
}

fn leg() -> Skeleton {
    Skeleton::new(vec![
        joint("pelvis", None, DVec3::Y, JointKind::Fixed),
        joint("hip", Some(0), DVec3::ZERO, JointKind::Pin { axis: DVec3::Z, limits: Some((-0.8, 1.2)) }),
        joint(
            "knee",
            Some(1),
            DVec3::new(0.0, -0.45, 0.0),
            JointKind::Pin { axis: DVec3::Z, limits: Some((-2.4, 0.0)) },
        ),
        joint("ankle", Some(2), DVec3::new(0.0, -0.42, 0.0), JointKind::Fixed),
    ])
    .unwrap()
}

/// A foot tracing a step: forward, up and down again, over two seconds.
const STEP: &str = r#"{"solver": "two_bone", "goals": [{"effector": "ankle", "root": "hip",
  "target": {"interpolation": "smooth", "keys": [
    {"time": 0, "value": [-0.25, 0.2, 0]}, {"time": 0.5, "value": [0.0, 0.35, 0]},
    {"time": 1, "value": [0.3, 0.25, 0]}, {"time": 1.5, "value": [0.1, 0.15, 0]}, {"time": 2, "value": [-0.25, 0.2, 0]}]}}]}"#;

#[test]
fn moving_target_gives_smooth_joint_values() {
    let s = leg();
    for solver in ["two_bone", "fabrik", "dls", "ccd"] {
        let clip = ik_clip(&STEP.replace("two_bone", solver), &s, Clip::Rest).unwrap();
        let mut pose = Pose::rest(&s);
        let mut prev: Option<Vec<f64>> = None;
        for f in 0..=96 {
            let results = clip.sample(&s, f as f64 / 48.0, &mut pose);
            assert!(results[0].residual < 1e-3, "{solver} frame {f}: {:?}", results[0]);
            if solver != "ccd" {
                assert!(results[0].reached, "{solver} frame {f}: {:?}", results[0]);
            }
            let mut angles = vec![0.0; 2];
            for (j, v) in &pose.joint_values {
                if let JointValue::Angle(a) = v {
                    angles[j - 1] = *a;
                }
            }
            assert!(angles[1] <= 0.0, "{solver} frame {f}: the knee bent backwards ({})", angles[1]);
            if let Some(p) = &prev {
                for (a, b) in p.iter().zip(&angles) {
                    assert!((a - b).abs() < 0.1, "{solver} frame {f}: a joint jumped {} rad", (a - b).abs());
                }
            }
            prev = Some(angles);
        }
    }
}

#[test]
fn warm_start_does_not_depend_on_what_was_sampled_before() {
    let s = links(6);
    let json = r#"{"solver": "fabrik", "tolerance": 1e-3, "goals": [{"effector": "j6", "root": "j0",
      "target": {"interpolation": "linear", "keys": [{"time": 0, "value": [2, 3, 1]}, {"time": 2, "value": [-2, 2.5, 2]}]}}]}"#;
    let in_order = ik_clip(json, &s, Clip::Rest).unwrap();
    let mut pose = Pose::rest(&s);
    let mut sequence = Vec::new();
    for f in 0..30 {
        in_order.sample(&s, f as f64 / 24.0, &mut pose);
        sequence.push(pose.local.clone());
    }
    // A fresh clip asked for frame 29 only, then 7, then a time between frames.
    let fresh = ik_clip(json, &s, Clip::Rest).unwrap();
    let mut alone = Pose::rest(&s);
    fresh.sample(&s, 29.0 / 24.0, &mut alone);
    assert_eq!(alone.local, sequence[29]);
    fresh.sample(&s, 7.0 / 24.0, &mut alone);
    assert_eq!(alone.local, sequence[7]);
    let (mut a, mut b) = (Pose::rest(&s), Pose::rest(&s));
    fresh.sample(&s, 0.3, &mut a);
    in_order.sample(&s, 0.3, &mut b);
    assert_eq!(a.local, b.local);
}

#[test]
fn weight_blends_with_the_base_and_reports_say_unreachable() {
    let s = leg();
    let json = r#"{"goals": [{"effector": "ankle", "root": "hip", "solver": "two_bone", "weight": 0,
      "target": {"value": [0.3, 0.4, 0]}}]}"#;
    let clip = ik_clip(json, &s, Clip::Rest).unwrap();
    let mut pose = Pose::rest(&s);
    let r = clip.sample(&s, 0.5, &mut pose);
    assert_eq!(
        pose.local,
        s.rest_pose().iter().map(|t| Transform { rotation: t.rotation.normalize(), ..*t }).collect::<Vec<_>>()
    );
    assert!(!r[0].reached && r[0].residual > 0.1);
    let far = json.replace("\"weight\": 0,", "").replace("[0.3, 0.4, 0]", "[1.43827, -1.63275, 0]");
    let r = ik_clip(&far, &s, Clip::Rest).unwrap().sample(&s, 0.0, &mut pose);
    assert!(!r[0].reached);
    assert!((r[0].residual - (3.0 - 0.87)).abs() < 1e-3, "{:?}", r[0]);
}

#[test]
fn orientation_goals_turn_the_effector() {
    let s = arm(JointKind::Pin { axis: DVec3::Z, limits: None });
    let json = r#"{"solver": "dls", "goals": [{"effector": "wrist", "root": "shoulder",
      "target": {"value": [0.5, 1.6, 0.3]}, "orientation": {"value": [0, 90, 30]}}]}"#;
    let clip = ik_clip(json, &s, Clip::Rest).unwrap();
    let mut pose = Pose::rest(&s);
    let r = clip.sample(&s, 0.0, &mut pose);
    assert!(r[0].reached, "{:?}", r[0]);
    assert!(r[0].angle_residual_deg.unwrap() < 1e-6);
}

#[test]
fn bad_goals_name_the_field() {
    let s = leg();
    let err = |json: &str| ik_clip(json, &s, Clip::Rest).unwrap_err();
    let good = r#"{"goals": [{"effector": "ankle", "root": "hip", "target": {"keys": [{"time": 0, "value": [0, 0, 0]}, {"time": 1, "value": [0, 1, 0]}]}}]}"#;
    assert!(ik_clip(good, &s, Clip::Rest).is_ok());
    assert_eq!(
        err(&good.replace("\"time\": 0,", "\"time\": -1,")),
        "goals[0].target.keys[0].time: must be >= 0, got -1"
    );
    assert_eq!(err(&good.replace("\"ankle\"", "\"foot\"")), "goals[0].effector: the rig has no joint named 'foot'");
    assert!(err(&good.replace("\"root\": \"hip\"", "\"root\": \"knee\", \"x\": 1")).contains("unknown field `x`"));
    assert!(err(&good.replace("[0, 1, 0]", "[0, 1]")).starts_with("goals[0].target.keys[1].value: must be [x, y, z]"));
    assert!(
        err(&good.replace("\"root\": \"hip\"", "\"root\": \"hip\", \"pole\": {\"value\": [0, 0, 1]}"))
            .starts_with("goals[0].pole: only the two_bone solver")
    );
    // A fixed joint above the hip does not count as a bone.
    let fixed_root = good.replace("\"root\": \"hip\"", "\"root\": \"pelvis\", \"solver\": \"two_bone\"");
    assert!(ik_clip(&fixed_root, &s, Clip::Rest).is_ok());
    assert!(err(&good.replace("\"root\": \"hip\"", "\"root\": \"hip\", \"weight\": 2")).starts_with("goals[0].weight"));
    assert!(err(r#"{"goals": []}"#).starts_with("goals: must list at least one goal"));
    let s6 = links(6);
    let e = ik_clip(
        r#"{"goals": [{"effector": "j6", "root": "j0", "solver": "two_bone", "target": {"value": [0, 1, 0]}}]}"#,
        &s6,
        Clip::Rest,
    )
    .unwrap_err();
    assert!(e.starts_with("goals[0].solver: the two_bone solver needs exactly two rotating joints"), "{e}");
    assert_eq!(
        ik_clip(
            &good.replace("\"effector\": \"ankle\", \"root\": \"hip\"", "\"effector\": \"hip\", \"root\": \"ankle\""),
            &s,
            Clip::Rest
        )
        .unwrap_err(),
        "goals[0].root: joint 'ankle' is not an ancestor of 'hip'"
    );
}
