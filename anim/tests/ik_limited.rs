//! IK on limited chains (issue 14 §3): randomised chains of pins, ball joints and both, of
//! several lengths, with targets taken from random poses *within the limits* (so every target
//! is reachable by construction), one target a frame, warm-started from the previous frame's
//! solution as the IK clip does. Every solver but `gradient` must reach every target;
//! `fabrik` and `dls` within 20 iterations at the 90th percentile; `gradient` all but the few
//! that are local minima at a joint limit (measured and bounded below). Solves are deterministic.

use std::f64::consts::PI;

use glam::{DAffine3, DQuat, DVec3};
use kinetrace_anim::ik::{Chain, SolveParams, Solver, chain_path, solve};
use kinetrace_anim::{Joint, JointKind, JointValue, Skeleton, Transform, forward_kinematics};

use test_support::Rng;

#[derive(Debug, Clone, Copy)]
enum Mix {
    Pin,
    Ball,
    Mixed,
}

fn ball() -> JointKind {
    JointKind::Ball { twist_axis: DVec3::Y, swing_limit: Some(45f64.to_radians()), twist_limits: Some((-0.35, 0.35)) }
}

fn pin(i: usize) -> JointKind {
    let axis = if i.is_multiple_of(2) { DVec3::Z } else { DVec3::X };
    JointKind::Pin { axis, limits: Some((-70f64.to_radians(), 70f64.to_radians())) }
}

/// `links` joints along +Y, total length 1 m, then a fixed effector.
fn chain_skeleton(mix: Mix, links: usize) -> Skeleton {
    let len = 1.0 / links as f64;
    let mut joints = Vec::new();
    for i in 0..links {
        let kind = match (mix, i % 2) {
            (Mix::Pin, _) | (Mix::Mixed, 1) => pin(i),
            (Mix::Ball, _) | (Mix::Mixed, _) => ball(),
        };
        let offset = if i == 0 { DVec3::ZERO } else { DVec3::Y * len };
        joints.push(Joint {
            name: format!("j{i}"),
            parent: i.checked_sub(1),
            rest: Transform::from_translation(offset),
            kind,
        });
    }
    joints.push(Joint {
        name: "tip".into(),
        parent: Some(links - 1),
        rest: Transform::from_translation(DVec3::Y * len),
        kind: JointKind::Fixed,
    });
    Skeleton::new(joints).unwrap()
}

/// A random value inside the joint's limits.
fn random_value(kind: &JointKind, rng: &mut Rng) -> Option<JointValue> {
    match kind {
        JointKind::Pin { limits: Some((lo, hi)), .. } => Some(JointValue::Angle(rng.range(*lo, *hi))),
        JointKind::Ball { twist_axis, swing_limit: Some(s), twist_limits: Some((lo, hi)) } => {
            let phi = rng.range(0.0, 2.0 * PI);
            let swing_axis = DVec3::new(phi.cos(), 0.0, phi.sin());
            let swing = DQuat::from_axis_angle(swing_axis, rng.range(0.0, *s * 0.98));
            let twist = DQuat::from_axis_angle(*twist_axis, rng.range(*lo, *hi));
            Some(JointValue::Rotation(swing * twist))
        }
        _ => None,
    }
}

fn pose_of(s: &Skeleton, values: &[Option<JointValue>]) -> Vec<Transform> {
    s.joints()
        .iter()
        .zip(values)
        .map(|(j, v)| match v {
            Some(v) => j.kind.local_transform(&j.rest, &[*v]).unwrap(),
            None => j.rest,
        })
        .collect()
}

fn world(s: &Skeleton, local: &[Transform]) -> Vec<DAffine3> {
    let mut w = Vec::new();
    forward_kinematics(s, local, DAffine3::IDENTITY, &mut w);
    w
}

struct Run {
    reached: usize,
    total: usize,
    iterations: Vec<u32>,
    worst: f64,
    /// Per target missed: its index, its residual, and its residual after the extra steps.
    continued: Vec<(usize, f64, f64)>,
}

/// 40 reachable targets, one a frame, warm-started from the previous solution.
fn run(solver: Solver, mix: Mix, links: usize, seed: u64) -> Run {
    run_with(solver, mix, links, seed, solver.default_max_iterations(), 0)
}

/// [`run`] with an iteration limit of `max_iterations`; a target missed is then solved on
/// for `extra` more steps from where the solve left it (the warm start of the next target
/// stays the first solve's), and its residual after them goes into [`Run::continued`].
fn run_with(solver: Solver, mix: Mix, links: usize, seed: u64, max_iterations: u32, extra: u32) -> Run {
    let s = chain_skeleton(mix, links);
    let path = chain_path(&s, 0, links).unwrap();
    let mut rng = Rng(seed);
    let rest = s.rest_pose();
    let mut previous: Option<Vec<Option<JointValue>>> = None;
    let mut out = Run { reached: 0, total: 0, iterations: Vec::new(), worst: 0.0, continued: Vec::new() };
    let params = SolveParams { tolerance: 1e-4, max_iterations, pole: None };
    for _ in 0..40 {
        let values: Vec<Option<JointValue>> = s.joints().iter().map(|j| random_value(&j.kind, &mut rng)).collect();
        let target = world(&s, &pose_of(&s, &values))[links].translation;
        let mut chain = Chain::new(&s, &path, &rest, &world(&s, &rest));
        if let Some(p) = &previous {
            chain.set_values(p);
        }
        let mut excess: f64 = 0.0;
        let stats = solve(solver, &mut chain, target, &params, &mut |c: &Chain| {
            for (i, v) in c.values().iter().enumerate() {
                excess = excess.max(v.map_or(0.0, |v| c.kind(i).limit_excess(&v)));
            }
        });
        assert!(excess < 1e-9, "{solver:?} {mix:?} {links}: a value left its limits by {excess:e}");
        // Deterministic: the same start gives the same bits.
        let mut again = Chain::new(&s, &path, &rest, &world(&s, &rest));
        if let Some(p) = &previous {
            again.set_values(p);
        }
        let st2 = solve(solver, &mut again, target, &params, &mut |_| {});
        assert_eq!((st2.iterations, st2.residual.to_bits()), (stats.iterations, stats.residual.to_bits()));
        out.total += 1;
        out.worst = out.worst.max(stats.residual);
        if stats.residual <= params.tolerance {
            out.reached += 1;
        }
        out.iterations.push(stats.iterations);
        previous = Some(chain.values().to_vec());
        if stats.residual > params.tolerance && extra > 0 {
            let more = SolveParams { max_iterations: extra, ..params };
            let after = solve(solver, &mut chain, target, &more, &mut |_| {});
            out.continued.push((out.total - 1, stats.residual, after.residual));
        }
    }
    out
}

fn p90(v: &[u32]) -> u32 {
    let mut s = v.to_vec();
    s.sort_unstable();
    s[((s.len() as f64 - 1.0) * 0.9).round() as usize]
}

/// The chains measured: (joint mix, links).
const CASES: [(Mix, usize); 7] =
    [(Mix::Pin, 3), (Mix::Pin, 6), (Mix::Ball, 2), (Mix::Ball, 5), (Mix::Ball, 10), (Mix::Mixed, 4), (Mix::Mixed, 8)];

#[test]
fn every_solver_but_gradient_reaches_every_reachable_target_of_limited_chains() {
    let mut failures = Vec::new();
    for solver in [Solver::Ccd, Solver::Fabrik, Solver::Dls] {
        let (mut reached, mut total, mut iterations) = (0, 0, Vec::new());
        for (mix, links) in CASES {
            let r = run(solver, mix, links, 17 + links as u64);
            if r.reached < r.total {
                failures.push(format!(
                    "{}: {mix:?} x{links}: reached {}/{}, worst residual {:.4}",
                    solver.name(),
                    r.reached,
                    r.total,
                    r.worst
                ));
            }
            reached += r.reached;
            total += r.total;
            iterations.extend(r.iterations);
        }
        let p = p90(&iterations);
        println!("limited chains {:>8}: reached {reached}/{total}, p90 iterations {p}", solver.name());
        if matches!(solver, Solver::Fabrik | Solver::Dls) && p > 20 {
            failures.push(format!("{}: p90 {p} iterations (goal: 20)", solver.name()));
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

/// `gradient` has no limit fallback (the other solvers retry with DLS from spread starts), so
/// on limited chains it can stop short of a reachable target: a joint rests on its limit and
/// the projected gradient vanishes there (a local minimum of the distance within the
/// limits). What it does reach, measured on the same 280 targets (deterministic):
///
/// * its default budget (500 steps) reaches 249/280;
/// * 10 000 steps reach 277/280; the three it misses (two on the 6-pin chain, residuals
///   0.715 and 0.008; one on the 8-link mixed chain, 0.427) are local minima, not slowness:
///   40 000 more steps from where it stopped move the effector less than 1e-4 nearer.
///
/// The assertions keep a margin under the measured counts (a change in rounding must not
/// flip the test, a real regression of the solver must). The job schema's doc of the solver
/// says the same.
#[test]
fn gradient_reaches_every_reachable_target_of_limited_chains_but_limit_bound_local_minima() {
    let (mut reached_default, mut reached_long, mut total) = (0, 0, 0);
    let mut stuck = Vec::new();
    for (mix, links) in CASES {
        let seed = 17 + links as u64;
        let by_default = run(Solver::Gradient, mix, links, seed);
        let long = run_with(Solver::Gradient, mix, links, seed, 10_000, 40_000);
        reached_default += by_default.reached;
        reached_long += long.reached;
        total += long.total;
        assert!(long.reached >= by_default.reached, "{mix:?} x{links}: more steps lost a target");
        // A target missed after 10 000 steps is a local minimum: 40 000 more do not get nearer.
        for (k, before, after) in long.continued {
            assert!(after > 1e-4 && before - after < 1e-4, "{mix:?} x{links} target {k}: {before} then {after}");
            stuck.push(format!("{mix:?} x{links} target {k}: residual {before:.4}"));
        }
    }
    println!(
        "gradient on limited chains: {reached_default}/{total} in 500 steps, {reached_long}/{total} in 10 000; stuck: {stuck:?}"
    );
    assert_eq!(total, 280);
    assert!(reached_default >= 245, "gradient's default budget reached {reached_default}/280 (measured 249)");
    assert!(reached_long >= 276, "10 000 gradient steps reached {reached_long}/280 (measured 277)");
}

/// The analytic solver on the limited two-bone chain it is made for: a ball shoulder and a
/// pin elbow, both limited.
#[test]
fn two_bone_reaches_every_reachable_target_of_a_limited_arm() {
    let elbow = JointKind::Pin { axis: DVec3::Z, limits: Some((0.0, 2.4)) };
    let s = Skeleton::new(vec![
        Joint {
            name: "shoulder".into(),
            parent: None,
            rest: Transform::IDENTITY,
            kind: JointKind::Ball { twist_axis: DVec3::Y, swing_limit: Some(1.2), twist_limits: Some((-0.6, 0.6)) },
        },
        Joint {
            name: "elbow".into(),
            parent: Some(0),
            rest: Transform::from_translation(DVec3::Y * 0.55),
            kind: elbow,
        },
        Joint {
            name: "wrist".into(),
            parent: Some(1),
            rest: Transform::from_translation(DVec3::Y * 0.45),
            kind: JointKind::Fixed,
        },
    ])
    .unwrap();
    let path = chain_path(&s, 0, 2).unwrap();
    let mut rng = Rng(5);
    let rest = s.rest_pose();
    let mut reached = 0;
    for _ in 0..40 {
        let values: Vec<Option<JointValue>> = s.joints().iter().map(|j| random_value(&j.kind, &mut rng)).collect();
        let target = world(&s, &pose_of(&s, &values))[2].translation;
        let mut chain = Chain::new(&s, &path, &rest, &world(&s, &rest));
        let params =
            SolveParams { tolerance: 1e-4, max_iterations: Solver::TwoBone.default_max_iterations(), pole: None };
        let st = solve(Solver::TwoBone, &mut chain, target, &params, &mut |_| {});
        reached += usize::from(st.residual <= 1e-4);
    }
    println!("limited two-bone arm: two_bone reached {reached}/40");
    assert_eq!(reached, 40);
}
