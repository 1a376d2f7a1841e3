//! Cyclic coordinate descent (Wang & Chen, IEEE Trans. Robotics and Automation 7(4), 1991;
//! the "rotate each joint so the effector points at the target" sweep of the notes §4.1).
//!
//! One iteration sweeps from the joint nearest the effector up to the root. Each joint takes
//! the motion that brings the effector closest to the target with every other joint held:
//! * pin, axis `k`: project `u = E - o` and `v = T - o` onto the plane normal to `k` and turn
//!   by the signed angle `atan2(k . (u x v), u . v)` between them;
//! * ball / free: the shortest-arc rotation taking `u` onto `v`;
//! * prismatic, world slide direction `a` per unit offset: `d += (T - E) . a / |a|^2`
//!   (the least-squares step along the axis).
//!
//! Each update is projected onto the joint's limits before the next joint moves.

use glam::{DQuat, DVec3};

use super::chain::Chain;
use super::{SolveParams, SolveStats};
use crate::joint::JointValue;

/// Runs CCD sweeps until the effector is within `params.tolerance` of `target` or
/// `params.max_iterations` sweeps are done; `observer` sees the chain after each sweep.
pub fn solve(chain: &mut Chain, target: DVec3, params: &SolveParams, observer: &mut dyn FnMut(&Chain)) -> SolveStats {
    let mut residual = (chain.effector() - target).length();
    let mut iterations = 0;
    while residual > params.tolerance && iterations < params.max_iterations {
        for i in (0..chain.len()).rev() {
            if !chain.moves_effector(i) {
                continue;
            }
            step_joint(chain, i, target);
        }
        iterations += 1;
        residual = (chain.effector() - target).length();
        observer(chain);
    }
    SolveStats { iterations, residual }
}

/// Moves joint `i` alone to bring the effector as close to `target` as it can.
pub(super) fn step_joint(chain: &mut Chain, i: usize, target: DVec3) {
    let o = chain.origin(i);
    let e = chain.effector();
    let (u, v) = (e - o, target - o);
    if let Some(a) = chain.slide_direction(i) {
        let len2 = a.length_squared();
        if let (Some(JointValue::Offset(d)), true) = (chain.values()[i], len2 > 1e-24) {
            chain.set(i, JointValue::Offset(d + (target - e).dot(a) / len2));
        }
        return;
    }
    if let Some(k) = chain.pin_axis(i) {
        let (u, v) = (u - k * u.dot(k), v - k * v.dot(k));
        if u.length_squared() < 1e-24 || v.length_squared() < 1e-24 {
            return;
        }
        let angle = k.dot(u.cross(v)).atan2(u.dot(v));
        if let Some(JointValue::Angle(a)) = chain.values()[i] {
            chain.set(i, JointValue::Angle(a + angle));
        }
        return;
    }
    if u.length_squared() < 1e-24 || v.length_squared() < 1e-24 {
        return;
    }
    chain.rotate_world(i, DQuat::from_rotation_arc(u.normalize(), v.normalize()));
}
