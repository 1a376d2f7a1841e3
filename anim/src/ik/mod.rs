//! Inverse kinematics: joint values solved from goals for end effectors (the lecture's
//! "computer solves for joint angles based on high-level goal").
//!
//! * [`chain`]: a joint chain from a root joint down to an effector, with its own FK.
//! * [`limits`]: projecting values onto joint limits (every solver, every iteration).
//! * Solvers: [`two_bone`] (analytic), [`ccd`], [`fabrik`], [`dls`] (damped least squares)
//!   and [`gradient`] (plain gradient descent, the baseline); [`solve`] dispatches.
//! * [`goal`]: goals as JSON (effector, chain root, keyed target, orientation, pole, weight,
//!   priority) bound to a skeleton.
//! * [`clip::ik`](crate::clip::ik): [`IkClip`](crate::clip::IkClip), goals layered on a base
//!   clip (rest, keyframes, mocap), with a deterministic warm start from the previous frame.
//!
//! Positions are world (model-space) positions in rig units. The effector point is the
//! origin of the effector joint; an orientation goal turns the effector joint itself after the
//! position solve (its rotation does not move its origin), so it works the same with every
//! solver.

pub mod ccd;
pub mod chain;
pub mod dls;
pub mod fabrik;
pub mod goal;
pub mod gradient;
pub mod jacobian;
pub mod limits;
pub mod two_bone;

use glam::{DQuat, DVec3};
use serde::{Deserialize, Serialize};

use crate::joint::{JointKind, JointValue};

pub use chain::{Chain, chain_path};
pub use goal::{GoalDesc, IkDesc};

/// Which algorithm solves a goal.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Solver {
    /// Closed form for a root and a mid joint (pin or ball) above the effector; exact.
    TwoBone,
    /// Cyclic coordinate descent.
    Ccd,
    /// Forward and backward reaching (the default).
    Fabrik,
    /// Jacobian damped least squares.
    Dls,
    /// Gradient descent on the squared distance (baseline). Slow (hundreds of steps), and
    /// with no limit fallback: on a chain with joint limits it may stop short of a reachable
    /// target, at a local minimum where a joint rests on its limit.
    Gradient,
}

impl Solver {
    /// Every solver, in the order reports and benchmarks list them.
    pub const ALL: [Solver; 5] = [Solver::TwoBone, Solver::Ccd, Solver::Fabrik, Solver::Dls, Solver::Gradient];

    /// The solver's name in job files and reports (`two_bone`, `ccd`, `fabrik`, `dls`, `gradient`).
    pub fn name(&self) -> &'static str {
        match self {
            Solver::TwoBone => "two_bone",
            Solver::Ccd => "ccd",
            Solver::Fabrik => "fabrik",
            Solver::Dls => "dls",
            Solver::Gradient => "gradient",
        }
    }

    /// Default iteration limit: enough for the 10-link benchmark's slow tail (notes §4.2),
    /// small enough that an unreachable target costs well under a millisecond.
    pub fn default_max_iterations(&self) -> u32 {
        match self {
            Solver::TwoBone => 4,
            Solver::Ccd => 100,
            Solver::Fabrik => 50,
            Solver::Dls => 50,
            Solver::Gradient => 500,
        }
    }
}

/// Default position tolerance, rig units (0.1 mm for a rig in metres).
pub const DEFAULT_TOLERANCE: f64 = 1e-4;

/// Stopping rules and hints of one solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolveParams {
    /// Stop when the effector is this close to the target (rig units).
    pub tolerance: f64,
    /// Stop after this many iterations even when the tolerance is not met.
    pub max_iterations: u32,
    /// Direction (world) the mid joint should bend toward; used by `two_bone`.
    pub pole: Option<DVec3>,
}

impl Default for SolveParams {
    fn default() -> Self {
        SolveParams { tolerance: DEFAULT_TOLERANCE, max_iterations: 50, pole: None }
    }
}

/// What one solve did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolveStats {
    /// Iterations the solver ran.
    pub iterations: u32,
    /// Distance from the effector to the target afterwards.
    pub residual: f64,
}

/// Moves `chain` so its effector reaches for `target`. `observer` sees the chain after every
/// iteration (tests use it to check that no iteration leaves the joint limits).
///
/// # Limited chains do not stall
/// Joint limits make the reachable set non-convex for every iterative solver: FABRIK's
/// reprojection onto the limits can cycle short of a target the chain can reach, CCD can lock
/// a joint at its limit, and DLS can settle in a local minimum against one. So when `ccd`,
/// `fabrik`, `dls` or `two_bone` (whose closed form cannot see limits) stops short of the
/// tolerance on a chain with limits (FABRIK gives up as
/// soon as it stalls, see [`fabrik`]), the solve goes on, deterministically:
/// 1. damped least squares from where the solver stopped (Gauss-Newton converges fast once
///    close, which also cuts FABRIK's slow tail);
/// 2. if still short, damped least squares restarted from each of [`RESTARTS`] fixed start
///    poses (the rest pose, the middle of every joint's range), keeping the closest result.
///
/// Each stage has the full `max_iterations`; the reported iterations are the sum. Nothing
/// depends on anything but the inputs, so an IK frame stays a function of its time.
/// `gradient` (the baseline) is left as it is.
pub fn solve(
    solver: Solver,
    chain: &mut Chain,
    target: DVec3,
    params: &SolveParams,
    observer: &mut dyn FnMut(&Chain),
) -> SolveStats {
    let first = match solver {
        Solver::TwoBone => two_bone::solve(chain, target, params, observer),
        Solver::Ccd => ccd::solve(chain, target, params, observer),
        Solver::Fabrik => fabrik::solve(chain, target, params, observer),
        Solver::Dls => dls::solve(chain, target, params, observer),
        Solver::Gradient => gradient::solve(chain, target, params, observer),
    };
    if first.residual <= params.tolerance || solver == Solver::Gradient || !has_limits(chain) {
        return first;
    }
    let mut iterations = first.iterations;
    // The fallback has at least DLS's own budget (two_bone's default is a handful).
    let params =
        &SolveParams { max_iterations: params.max_iterations.max(Solver::Dls.default_max_iterations()), ..*params };
    let stats = dls::solve(chain, target, params, observer);
    iterations += stats.iterations;
    if stats.residual <= params.tolerance {
        return SolveStats { iterations, residual: stats.residual };
    }
    let mut best = (stats.residual, chain.values().to_vec());
    for start in 0..RESTARTS {
        let values: Vec<Option<JointValue>> =
            (0..chain.len()).map(|i| chain.values()[i].map(|v| restart_value(chain.kind(i), v, start))).collect();
        chain.set_values(&values);
        let stats = dls::solve(chain, target, params, observer);
        iterations += stats.iterations;
        if stats.residual < best.0 {
            best = (stats.residual, chain.values().to_vec());
        }
        if best.0 <= params.tolerance {
            break;
        }
    }
    chain.set_values(&best.1);
    SolveStats { iterations, residual: (chain.effector() - target).length() }
}

/// Fixed start poses tried when a limited chain stalls.
pub const RESTARTS: usize = 2;

/// Start pose `k` for one joint value: 0 the rest pose, 1 the middle of the joint's range.
fn restart_value(kind: &JointKind, v: JointValue, k: usize) -> JointValue {
    let mid = |l: Option<(f64, f64)>| l.map_or(0.0, |(lo, hi)| 0.5 * (lo + hi));
    match (kind, v, k) {
        (JointKind::Pin { limits, .. }, JointValue::Angle(_), 1) => JointValue::Angle(mid(*limits)),
        (JointKind::Prismatic { limits, .. }, JointValue::Offset(_), 1) => JointValue::Offset(mid(*limits)),
        (JointKind::Ball { twist_axis, twist_limits, .. }, JointValue::Rotation(_), 1) => {
            JointValue::Rotation(DQuat::from_axis_angle(*twist_axis, mid(*twist_limits)))
        }
        (_, JointValue::Angle(_), _) => JointValue::Angle(0.0),
        (_, JointValue::Offset(_), _) => JointValue::Offset(0.0),
        (_, JointValue::Rotation(_), _) => JointValue::Rotation(DQuat::IDENTITY),
        (_, v, _) => v,
    }
}

/// Whether any joint of the chain has limits.
pub fn has_limits(chain: &Chain) -> bool {
    (0..chain.len()).any(|i| match chain.kind(i) {
        JointKind::Pin { limits, .. } | JointKind::Prismatic { limits, .. } => limits.is_some(),
        JointKind::Ball { swing_limit, twist_limits, .. } => swing_limit.is_some() || twist_limits.is_some(),
        _ => false,
    })
}

/// Per goal, per frame: how close the effector came, for the frame's report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GoalResult {
    /// The goal's name (default: its effector joint).
    pub goal: String,
    /// The solver that moved the chain.
    pub solver: Solver,
    /// The target position at this time.
    pub target: [f64; 3],
    /// Distance from the effector to the target in the final pose (after weighting).
    pub residual: f64,
    /// Angle (degrees) between the effector's and the target's orientation, for goals with one.
    pub angle_residual_deg: Option<f64>,
    /// Iterations the solver ran (summed over passes).
    pub iterations: u32,
    /// Residual within the tolerance (and angle within its tolerance, if any).
    pub reached: bool,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fk::forward_kinematics;
    use crate::joint::JointKind;
    use crate::skeleton::{Joint, Skeleton};
    use crate::transform::Transform;
    use glam::DAffine3;

    /// A planar 3-link arm of pins about z (lengths 1, 0.8, 0.5) and a prismatic variant.
    fn arm(slider: bool) -> (Skeleton, Chain) {
        let pin = JointKind::Pin { axis: DVec3::Z, limits: None };
        let third = if slider { JointKind::Prismatic { axis: DVec3::X, limits: Some((0.0, 0.4)) } } else { pin };
        let j = |name: &str, parent: Option<usize>, x: f64, kind| Joint {
            name: name.into(),
            parent,
            rest: Transform::from_translation(DVec3::X * x),
            kind,
        };
        let s = Skeleton::new(vec![
            j("a", None, 0.0, pin),
            j("b", Some(0), 1.0, pin),
            j("c", Some(1), 0.8, third),
            j("tip", Some(2), 0.5, JointKind::Fixed),
        ])
        .unwrap();
        let mut local = s.rest_pose();
        local[1].rotation = glam::DQuat::from_rotation_z(0.3);
        let mut world = Vec::new();
        forward_kinematics(&s, &local, DAffine3::IDENTITY, &mut world);
        let chain = Chain::new(&s, &chain_path(&s, 0, 3).unwrap(), &local, &world);
        (s, chain)
    }

    #[test]
    fn every_iterative_solver_reaches_a_planar_target() {
        for slider in [false, true] {
            for solver in [Solver::Ccd, Solver::Fabrik, Solver::Dls, Solver::Gradient] {
                let (_, mut chain) = arm(slider);
                let target = DVec3::new(0.9, 1.2, 0.0);
                let params = SolveParams { tolerance: 1e-6, max_iterations: 5000, pole: None };
                let st = solve(solver, &mut chain, target, &params, &mut |_| {});
                assert!(st.residual <= 1e-6, "{solver:?} slider={slider}: {st:?}");
                assert!(st.iterations >= 1);
            }
        }
    }

    #[test]
    fn two_bone_rejects_chains_it_cannot_solve() {
        let (_, chain) = arm(false);
        assert!(
            two_bone::bones(&chain)
                .unwrap_err()
                .message
                .contains("exactly two rotating joints above the effector, this chain has 3")
        );
        let (_, chain) = arm(true);
        assert!(two_bone::bones(&chain).unwrap_err().message.contains("prismatic"));
    }

    #[test]
    fn a_reached_target_costs_no_iterations() {
        let (_, mut chain) = arm(false);
        let here = chain.effector();
        for solver in [Solver::Ccd, Solver::Fabrik, Solver::Dls, Solver::Gradient] {
            let st = solve(solver, &mut chain, here, &SolveParams::default(), &mut |_| {});
            assert_eq!(st.iterations, 0, "{solver:?}");
        }
    }
}
