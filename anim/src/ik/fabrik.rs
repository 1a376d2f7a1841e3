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

/// Runs FABRIK iterations until the effector is within `params.tolerance` of `target` or
/// `params.max_iterations` iterations are done; `observer` sees the chain after each iteration.
pub fn solve(chain: &mut Chain, target: DVec3, params: &SolveParams, observer: &mut dyn FnMut(&Chain)) -> SolveStats {
    let n = chain.len();
    let mut residual = (chain.effector() - target).length();
    let mut iterations = 0;
    let mut p: Vec<DVec3> = Vec::with_capacity(n);
    let mut q: Vec<DVec3> = Vec::with_capacity(n);
    let mut full: Vec<DVec3> = Vec::with_capacity(n);
    let mut d: Vec<f64> = Vec::with_capacity(n);
    let mut slow = false;
    // The points FABRIK moves: the root, every joint that rotates, the effector. A fixed or
    // sliding joint in between is carried rigidly by the rotating joint above it.
    let is_point: Vec<bool> = (0..n).map(|i| i == 0 || i == n - 1 || rotates(chain, i)).collect();
    let pts: Vec<usize> = (0..n).filter(|&i| is_point[i]).collect();
    let m = pts.len();
    let sliders: Vec<usize> = (0..n).filter(|&i| chain.slide_direction(i).is_some()).collect();
    let limited = super::has_limits(chain);
    let mut stalled = 0;
    while residual > params.tolerance && iterations < params.max_iterations {
        p.clear();
        p.extend(pts.iter().map(|&i| chain.origin(i)));
        d.clear();
        d.extend((1..m).map(|i| (p[i] - p[i - 1]).length()));
        q.clear();
        q.extend_from_slice(&p);
        // Backward reaching: from the target to the root.
        q[m - 1] = if slow { aim(target, p[m - 1], p[0], d.iter().sum()) } else { target };
        for i in (0..m - 1).rev() {
            let dir = q[i] - q[i + 1];
            let dir = if dir.length_squared() > EPS * EPS { dir } else { p[i] - p[i + 1] };
            q[i] = q[i + 1] + dir.normalize_or_zero() * d[i];
        }
        // Forward reaching: from the fixed root back to the tip.
        q[0] = p[0];
        for i in 0..m - 1 {
            let dir = q[i + 1] - q[i];
            let dir = if dir.length_squared() > EPS * EPS { dir } else { p[i + 1] - p[i] };
            q[i + 1] = q[i] + dir.normalize_or_zero() * d[i];
        }
        // Goal positions per chain joint (joints that are not points keep theirs).
        full.clear();
        full.extend((0..n).map(|i| chain.origin(i)));
        for (k, &i) in pts.iter().enumerate() {
            full[i] = q[k];
        }
        apply_positions(chain, &full, &is_point);
        // Sliders change segment lengths, which FABRIK keeps: they take the least-squares
        // step along their axis toward the target instead (as in CCD).
        for &i in &sliders {
            super::ccd::step_joint(chain, i, target);
        }
        iterations += 1;
        let previous = residual;
        residual = (chain.effector() - target).length();
        slow = residual > SLOW * previous;
        observer(chain);
        // On a limited chain, reprojection onto the limits can leave FABRIK creeping (or
        // cycling) short of a reachable target: after STALL iterations that each cut the error
        // by less than STALL_RATIO, hand over to the fallback of [`super::solve`].
        stalled = if residual > STALL_RATIO * previous { stalled + 1 } else { 0 };
        if limited && stalled >= STALL {
            break;
        }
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
const STALL: u32 = 2;
const STALL_RATIO: f64 = 0.7;
const SLOW: f64 = 0.6;

/// Turns ball (or free) joint `i` so joint `j` points at `at_j`, then about that bone so
/// joint `k` points at `at_k` as well as it can.
fn align(chain: &mut Chain, i: usize, j: usize, k: Option<usize>, at_j: DVec3, at_k: Option<DVec3>) {
    let o = chain.origin(i);
    let (u, v) = (chain.origin(j) - o, at_j - o);
    if u.length_squared() < EPS * EPS || v.length_squared() < EPS * EPS {
        return;
    }
    chain.rotate_world(i, DQuat::from_rotation_arc(u.normalize(), v.normalize()));
    let (Some(k), Some(at_k)) = (k, at_k) else { return };
    let axis = (chain.origin(j) - o).normalize_or_zero();
    let (x, y) = (chain.origin(k) - o, at_k - o);
    let (x, y) = (x - axis * x.dot(axis), y - axis * y.dot(axis));
    if x.length_squared() > EPS * EPS && y.length_squared() > EPS * EPS {
        chain.rotate_world(i, DQuat::from_axis_angle(axis, axis.dot(x.cross(y)).atan2(x.dot(y))));
    }
}

/// For a pin joint `j`: how far (radians) outside its limits the turn that points the point
/// `next` at `goal` would take it (0 when inside); `None` when `j` is not a pin.
fn hinge_miss(chain: &Chain, j: usize, next: usize, goal: DVec3) -> Option<f64> {
    let k = chain.pin_axis(j)?;
    let JointValue::Angle(a) = chain.values()[j]? else { return None };
    let o = chain.origin(j);
    let (u, v) = (chain.origin(next) - o, goal - o);
    let (u, v) = (u - k * u.dot(k), v - k * v.dot(k));
    if u.length_squared() < EPS * EPS || v.length_squared() < EPS * EPS {
        return None;
    }
    let want = JointValue::Angle(a + k.dot(u.cross(v)).atan2(u.dot(v)));
    Some(chain.kind(j).limit_excess(&want))
}

/// Whether chain joint `i` has a rotation of its own that moves the effector.
fn rotates(chain: &Chain, i: usize) -> bool {
    chain.moves_effector(i) && matches!(chain.values()[i], Some(JointValue::Angle(_) | JointValue::Rotation(_)))
}

/// Turns each joint, root first, so the chain follows the positions `q` as closely as the
/// joints allow.
fn apply_positions(chain: &mut Chain, q: &[DVec3], is_point: &[bool]) {
    let n = chain.len();
    for i in 0..n {
        if !chain.moves_effector(i) {
            continue;
        }
        let o = chain.origin(i);
        if !rotates(chain, i) {
            continue; // sliders move after the reach, see `solve`
        }
        let Some(j) = (i + 1..n).find(|&j| is_point[j] && (chain.origin(j) - o).length_squared() > EPS * EPS) else {
            continue;
        };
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
            // Aim the bone at the next point, then twist about it so the point after next
            // turns toward its place too: a ball joint is the only one that can turn a hinge
            // below it into the right plane. For a chain of ball joints this changes no
            // position (the next joint aligns its own bone anyway): plain FABRIK there.
            let k =
                (j + 1..n).find(|&k| is_point[k] && (chain.origin(k) - chain.origin(j)).length_squared() > EPS * EPS);
            let saved = chain.values()[i];
            align(chain, i, j, k, q[j], k.map(|k| q[k]));
            // A limited hinge next may only bend one way. If it cannot bend to its place from
            // here, mirror its position across the line from this joint to the point after
            // next (same ends, knee on the other side) and keep whichever bends better.
            if let Some(k) = k
                && let Some(miss) = hinge_miss(chain, j, k, q[k]).filter(|m| *m > 0.0)
            {
                let line = (q[k] - o).normalize_or_zero();
                let mirrored = o + DQuat::from_axis_angle(line, std::f64::consts::PI) * (q[j] - o);
                let first = chain.values()[i];
                if let Some(v) = saved {
                    chain.set(i, v);
                }
                align(chain, i, j, Some(k), mirrored, Some(q[k]));
                if hinge_miss(chain, j, k, q[k]).is_none_or(|m| m >= miss)
                    && let Some(v) = first
                {
                    chain.set(i, v);
                }
            }
        }
    }
}
