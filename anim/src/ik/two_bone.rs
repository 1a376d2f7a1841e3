//! Analytic two-bone IK: the lecture's two-segment arm solved in closed form, made 3D.
//!
//! With root `A`, mid joint `B`, effector `C`, bone lengths `l1 = |B - A|`, `l2 = |C - B|`
//! and target distance `d = |T - A|` clamped to `[|l1 - l2|, l1 + l2]` (an unreachable target
//! is reached for as far as the chain stretches), the law of cosines gives the inner angle at
//! the mid joint, `cos(phi) = (l1^2 + l2^2 - d^2) / (2 l1 l2)` (the lecture's
//! `theta_2 = acos((p^2 - l1^2 - l2^2) / (2 l1 l2))` with `theta_2 = pi - phi`).
//!
//! 1. Mid joint. A ball (or free) mid joint turns about the normal of the current bend plane
//!    (or, when the chain is straight, of the plane holding the pole vector). A pin mid joint
//!    can only turn about its axis `k`; rotating `v = C - B` by `theta` about `k` gives
//!    `u . v(theta) = alpha + beta cos(theta) + gamma sin(theta)` with `u = A - B`,
//!    `alpha = (u.k)(v.k)`, `beta = u . (v - k (v.k))`, `gamma = u . (k x v)`, so
//!    `theta = atan2(gamma, beta) +- acos((l1 l2 cos(phi) - alpha) / sqrt(beta^2 + gamma^2))`:
//!    the two elbow solutions.
//! 2. Root. A ball root takes the shortest arc from `C - A` to `T - A`, then twists about
//!    `T - A` so that `B` lies on the pole vector's side (ozz-animation's `IKTwoBoneJob` does
//!    the same). A pin root turns about its axis to bring `C` closest to `T`; its target
//!    distance is measured to `T` moved along the axis to `C`'s height, which makes the
//!    solution exact for planar chains (parallel pin axes, bones normal to them).
//!
//! Of the two elbow solutions the one that reaches best within the joint limits wins; ties go
//! to the side of the pole vector when there is one, else to the smaller change from the
//! current pose, so a warm-started sequence never flips its elbow. Limits are applied to
//! every value. Where limits or a non-planar pin chain keep the closed form from being exact,
//! the step is repeated (up to `max_iterations`) while it still gets closer.

use glam::{DQuat, DVec3};

use super::chain::Chain;
use super::{SolveParams, SolveStats};
use crate::joint::{JointKind, JointValue};

/// The two rotating joints a two-bone chain needs, or why the chain does not fit.
pub fn bones(chain: &Chain) -> Result<(usize, usize), crate::Error> {
    let n = chain.len();
    let mut movable = Vec::new();
    for i in 0..n {
        match chain.kind(i) {
            JointKind::Fixed => {}
            JointKind::Prismatic { .. } => {
                return Err(crate::Error::new(
                    "the two_bone solver cannot move prismatic joints; use ccd, fabrik or dls",
                )
                .kind(crate::ErrorKind::Mismatch));
            }
            _ if i + 1 < n => movable.push(i),
            _ => {} // the effector's own rotation (orientation goals)
        }
    }
    match movable.as_slice() {
        [a, b] => Ok((*a, *b)),
        m => Err(crate::Error::new(format!(
            "the two_bone solver needs exactly two rotating joints above the effector, this chain has {}",
            m.len()
        ))
        .kind(crate::ErrorKind::Mismatch)),
    }
}

/// Solves the chain's two rotating joints in closed form, bending toward `params.pole` when given,
/// and repeats (up to `params.max_iterations`) while a solve still improves the residual; a chain
/// without exactly two rotating joints is left as it is, with 0 iterations.
pub fn solve(chain: &mut Chain, target: DVec3, params: &SolveParams, observer: &mut dyn FnMut(&Chain)) -> SolveStats {
    let Ok((a, b)) = bones(chain) else {
        return SolveStats { iterations: 0, residual: (chain.effector() - target).length() };
    };
    let mut residual = (chain.effector() - target).length();
    let mut iterations = 0;
    while iterations < params.max_iterations.max(1) {
        if iterations > 0 && residual <= params.tolerance {
            break;
        }
        let best = analytic_step(chain, a, b, target, params.pole);
        iterations += 1;
        let r = (best.effector() - target).length();
        if iterations > 1 && r >= residual - 1e-15 {
            break; // the closed form no longer improves: keep the better pose
        }
        *chain = best;
        residual = r;
        observer(chain);
    }
    SolveStats { iterations, residual }
}

/// One closed-form solve from the chain's current pose; returns the best candidate.
fn analytic_step(chain: &Chain, a: usize, b: usize, target: DVec3, pole: Option<DVec3>) -> Chain {
    let (pa, pb, pc) = (chain.origin(a), chain.origin(b), chain.effector());
    let (l1, l2) = ((pb - pa).length(), (pc - pb).length());
    // For a pin root the effector moves on a circle about its axis: aim at T at C's height.
    let aim = match chain.pin_axis(a) {
        Some(k) => target - k * ((target - pa).dot(k) - (pc - pa).dot(k)),
        None => target,
    };
    let d = (aim - pa).length().clamp((l1 - l2).abs(), l1 + l2);
    let cos_phi = if l1 * l2 > 1e-300 { ((l1 * l1 + l2 * l2 - d * d) / (2.0 * l1 * l2)).clamp(-1.0, 1.0) } else { 1.0 };

    let mut candidates: Vec<(Chain, f64)> = Vec::with_capacity(2);
    let (u, v) = (pa - pb, pc - pb);
    if let (Some(k), Some(JointValue::Angle(_))) = (chain.pin_axis(b), chain.values()[b]) {
        let alpha = u.dot(k) * v.dot(k);
        let beta = u.dot(v - k * v.dot(k));
        let gamma = u.dot(k.cross(v));
        let r = (beta * beta + gamma * gamma).sqrt();
        let psi = gamma.atan2(beta);
        let spread = if r > 1e-300 { ((l1 * l2 * cos_phi - alpha) / r).clamp(-1.0, 1.0).acos() } else { 0.0 };
        for theta in [psi + spread, psi - spread] {
            let theta = wrap(theta);
            let mut c = chain.clone();
            if let Some(JointValue::Angle(cur)) = c.values()[b] {
                c.set(b, JointValue::Angle(cur + theta));
            }
            candidates.push((c, theta.abs()));
        }
    } else {
        let mut c = chain.clone();
        let n = u.cross(v);
        let n = if n.length_squared() > 1e-24 * (u.length_squared() * v.length_squared()).max(1e-300) {
            n.normalize()
        } else {
            // Straight (or folded) chain: bend in the plane of the pole, else any plane.
            let side = pole.map(|p| u.cross(p)).filter(|x| x.length_squared() > 1e-24);
            side.map_or_else(|| u.any_orthonormal_vector(), |x| x.normalize())
        };
        let phi0 = u.angle_between(v);
        let turn = cos_phi.acos() - phi0;
        c.rotate_world(b, DQuat::from_axis_angle(n, turn));
        candidates.push((c, turn.abs()));
    }

    let mut best: Option<(Chain, (f64, f64, f64))> = None;
    for (mut c, change) in candidates {
        aim_root(&mut c, a, b, target, pole);
        let reach = (c.effector() - target).length();
        // Prefer the pole's side: penalise a mid joint on the far side of the line A-T.
        let side = pole.map_or(0.0, |p| {
            let axis = (c.effector() - c.origin(a)).normalize_or_zero();
            let off = c.origin(b) - c.origin(a);
            let off = off - axis * off.dot(axis);
            if off.dot(p) < 0.0 { 1.0 } else { 0.0 }
        });
        let key = ((reach * 1e9).round(), side, change);
        if best.as_ref().is_none_or(|(_, k)| key < *k) {
            best = Some((c, key));
        }
    }
    best.map_or_else(|| chain.clone(), |(c, _)| c)
}

/// Turns the root so the effector points at `target`, then (ball roots) twists the mid joint
/// toward the pole.
fn aim_root(c: &mut Chain, a: usize, b: usize, target: DVec3, pole: Option<DVec3>) {
    let pa = c.origin(a);
    let (u, v) = (c.effector() - pa, target - pa);
    if u.length_squared() < 1e-24 || v.length_squared() < 1e-24 {
        return;
    }
    if let Some(k) = c.pin_axis(a) {
        let (u, v) = (u - k * u.dot(k), v - k * v.dot(k));
        if u.length_squared() > 1e-24
            && v.length_squared() > 1e-24
            && let Some(JointValue::Angle(cur)) = c.values()[a]
        {
            c.set(a, JointValue::Angle(cur + k.dot(u.cross(v)).atan2(u.dot(v))));
        }
        return;
    }
    c.rotate_world(a, DQuat::from_rotation_arc(u.normalize(), v.normalize()));
    if let Some(p) = pole {
        let t = v.normalize();
        let off = c.origin(b) - pa;
        let (x, y) = (off - t * off.dot(t), p - t * p.dot(t));
        if x.length_squared() > 1e-24 && y.length_squared() > 1e-24 {
            let angle = t.dot(x.cross(y)).atan2(x.dot(y));
            c.rotate_world(a, DQuat::from_axis_angle(t, angle));
        }
    }
}

fn wrap(a: f64) -> f64 {
    let tau = std::f64::consts::TAU;
    let a = a.rem_euclid(tau);
    if a > std::f64::consts::PI { a - tau } else { a }
}
