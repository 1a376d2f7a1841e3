//! FABRIK, forward and backward reaching IK (Aristidou & Lasenby, "FABRIK: A fast, iterative
//! solver for the Inverse Kinematics problem", Graphical Models 73(5), 2011, Algorithm 1).
//!
//! One iteration works on the joint positions `p_0 .. p_n` (root first, effector last) with
//! segment lengths `d_i = |p_(i+1) - p_i|`:
//! * backward: `q_n = T`, then `q_i = q_(i+1) + d_i * unit(p_i - q_(i+1))` toward the root;
//! * forward: `q_0 = p_0`, then `q_(i+1) = q_i + d_i * unit(q_(i+1) - q_i)` toward the tip.
//!
//! The positions are then turned back into joint values, root first: each joint turns (as its
//! kind allows, projected onto its limits) so the next joint at a non-zero distance points at
//! its new position, exactly as the constrained FABRIK of Aristidou, Chrysanthou & Lasenby
//! (CAVW 27, 2016) reprojects after each reach. For unlimited ball joints this reproduces the
//! plain positions exactly; with pins or limits the next iteration starts from the nearest
//! pose the joints allow. So every iteration's output is a pose the rig can take.

use glam::{DQuat, DVec3};

use super::chain::Chain;
use super::{SolveParams, SolveStats};
use crate::joint::JointValue;

const EPS: f64 = 1e-12;

pub fn solve(chain: &mut Chain, target: DVec3, params: &SolveParams, observer: &mut dyn FnMut(&Chain)) -> SolveStats {
    let n = chain.len();
    let mut residual = (chain.effector() - target).length();
    let mut iterations = 0;
    let mut p: Vec<DVec3> = Vec::with_capacity(n);
    let mut q: Vec<DVec3> = vec![DVec3::ZERO; n];
    let mut d: Vec<f64> = Vec::with_capacity(n);
    while residual > params.tolerance && iterations < params.max_iterations {
        p.clear();
        p.extend((0..n).map(|i| chain.origin(i)));
        d.clear();
        d.extend((1..n).map(|i| (p[i] - p[i - 1]).length()));
        q.copy_from_slice(&p);
        // Backward reaching: from the target to the root.
        q[n - 1] = target;
        for i in (0..n - 1).rev() {
            let dir = q[i] - q[i + 1];
            let dir = if dir.length_squared() > EPS * EPS { dir } else { p[i] - p[i + 1] };
            q[i] = q[i + 1] + dir.normalize_or_zero() * d[i];
        }
        // Forward reaching: from the fixed root back to the tip.
        q[0] = p[0];
        for i in 0..n - 1 {
            let dir = q[i + 1] - q[i];
            let dir = if dir.length_squared() > EPS * EPS { dir } else { p[i + 1] - p[i] };
            q[i + 1] = q[i] + dir.normalize_or_zero() * d[i];
        }
        apply_positions(chain, &q);
        iterations += 1;
        residual = (chain.effector() - target).length();
        observer(chain);
    }
    SolveStats { iterations, residual }
}

/// Turns each joint, root first, so the chain follows the positions `q` as closely as the
/// joints allow.
fn apply_positions(chain: &mut Chain, q: &[DVec3]) {
    let n = chain.len();
    for i in 0..n {
        if !chain.moves_effector(i) {
            continue;
        }
        let o = chain.origin(i);
        if let Some(a) = chain.slide_direction(i) {
            // A slider moves its own origin toward where FABRIK put it.
            let len2 = a.length_squared();
            if let (Some(JointValue::Offset(dv)), true) = (chain.values()[i], len2 > 1e-24) {
                chain.set(i, JointValue::Offset(dv + (q[i] - o).dot(a) / len2));
            }
            continue;
        }
        let Some(j) = (i + 1..n).find(|&j| (chain.origin(j) - o).length_squared() > EPS * EPS) else { continue };
        let (u, v) = (chain.origin(j) - o, q[j] - o);
        if v.length_squared() < EPS * EPS {
            continue;
        }
        if let Some(k) = chain.pin_axis(i) {
            let (u, v) = (u - k * u.dot(k), v - k * v.dot(k));
            if u.length_squared() < EPS * EPS || v.length_squared() < EPS * EPS {
                continue;
            }
            if let Some(JointValue::Angle(a)) = chain.values()[i] {
                chain.set(i, JointValue::Angle(a + k.dot(u.cross(v)).atan2(u.dot(v))));
            }
        } else {
            chain.rotate_world(i, DQuat::from_rotation_arc(u.normalize(), v.normalize()));
        }
    }
}
