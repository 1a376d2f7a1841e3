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
//! its new position (a ball joint also twists so the joint after next turns toward its
//! position, which is what lets a hinge below it bend in the right plane), as the constrained FABRIK of Aristidou, Chrysanthou & Lasenby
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
    let mut slow = false;
    while residual > params.tolerance && iterations < params.max_iterations {
        p.clear();
        p.extend((0..n).map(|i| chain.origin(i)));
        d.clear();
        d.extend((1..n).map(|i| (p[i] - p[i - 1]).length()));
        q.copy_from_slice(&p);
        // Backward reaching: from the target to the root.
        q[n - 1] = if slow { aim(target, p[n - 1], p[0], d.iter().sum()) } else { target };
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
        let previous = residual;
        residual = (chain.effector() - target).length();
        slow = residual > SLOW * previous;
        observer(chain);
    }
    SolveStats { iterations, residual }
}

/// Where the backward pass starts when convergence is slow: the target, over-relaxed by
/// `RELAX` times the remaining error, if that point is still within reach. FABRIK's error
/// shrinks roughly geometrically, with a ratio that approaches 1 in folded poses (the long
/// tail of the notes' §4.2 table); when the last iteration cut the error by less than the
/// factor `SLOW`, reaching a little past the target (successive over-relaxation) shortens that
/// tail. Fast iterations aim at the target itself, so the usual case is plain FABRIK.
fn aim(target: DVec3, effector: DVec3, root: DVec3, length: f64) -> DVec3 {
    let over = target + (target - effector) * RELAX;
    if (over - root).length() < length * 0.999 { over } else { target }
}

const RELAX: f64 = 0.5;
const SLOW: f64 = 0.6;

/// For a pin joint `j`: how far (radians) outside its limits the turn that points its next
/// joint at `goal` would take it (0 when inside); `None` when `j` is not a limited pin.
fn hinge_miss(chain: &Chain, j: usize, goal: DVec3) -> Option<f64> {
    let k = chain.pin_axis(j)?;
    let JointValue::Angle(a) = chain.values()[j]? else { return None };
    let o = chain.origin(j);
    let next = (j + 1..chain.len()).find(|&n| (chain.origin(n) - o).length_squared() > EPS * EPS)?;
    let (u, v) = (chain.origin(next) - o, goal - o);
    let (u, v) = (u - k * u.dot(k), v - k * v.dot(k));
    if u.length_squared() < EPS * EPS || v.length_squared() < EPS * EPS {
        return None;
    }
    let want = JointValue::Angle(a + k.dot(u.cross(v)).atan2(u.dot(v)));
    Some(chain.kind(j).limit_excess(&want))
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
            // Then twist about the new bone direction so the point after next turns toward
            // its place too: a ball joint is the only one that can turn a hinge below it into
            // the right plane. For a chain of ball joints this changes no position (the next
            // joint aligns its own bone anyway), so plain FABRIK is unchanged there.
            let pj = chain.origin(j);
            let axis = (pj - o).normalize_or_zero();
            if let Some(k) = (j + 1..n).find(|&k| (chain.origin(k) - pj).length_squared() > EPS * EPS) {
                let (x, y) = (chain.origin(k) - o, q[k] - o);
                let (x, y) = (x - axis * x.dot(axis), y - axis * y.dot(axis));
                if x.length_squared() > EPS * EPS && y.length_squared() > EPS * EPS {
                    let twist = axis.dot(x.cross(y)).atan2(x.dot(y));
                    chain.rotate_world(i, DQuat::from_axis_angle(axis, twist));
                    // A limited hinge next may only bend one way: if it cannot reach its
                    // bend from here, the half-turned twist mirrors the bend onto its side.
                    if let Some(miss) = hinge_miss(chain, j, q[k]) {
                        if miss > 0.0 {
                            let before = chain.values()[i];
                            chain.rotate_world(i, DQuat::from_axis_angle(axis, std::f64::consts::PI));
                            if hinge_miss(chain, j, q[k]).is_none_or(|m| m >= miss) {
                                if let Some(v) = before {
                                    chain.set(i, v);
                                }
                            }
                        }
                    }
                }
            }
        }
    }
}
