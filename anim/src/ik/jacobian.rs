//! The positional Jacobian of a chain's effector, and applying a step in joint space.
//!
//! Columns (Buss, "Introduction to Inverse Kinematics with Jacobian Transpose, Pseudoinverse
//! and Damped Least Squares methods", 2004, §2): a revolute degree of freedom about the unit
//! world axis `k` through the joint origin `o` has column `k x (E - o)`; a slider with world
//! displacement `a` per unit offset has column `a`. A ball (or free) joint contributes three
//! revolute columns about its frame's x, y and z axes, so its step is a small rotation vector
//! in its own frame, applied as `q' = exp(w) * q`.
//!
//! A step is computed for all joints from one linearisation and then applied, root first,
//! each value projected onto its limits.

use glam::{DQuat, DVec3};

use super::chain::Chain;
use crate::joint::JointValue;

/// Which degree of freedom a column belongs to.
#[derive(Debug, Clone, Copy)]
pub enum Dof {
    /// The angle of the pin joint at chain index `i`.
    Angle(usize),
    /// The offset of the prismatic joint at chain index `i`.
    Offset(usize),
    /// Component `c` (0, 1, 2) of joint `i`'s rotation vector, in its frame.
    Rotation(usize, usize),
}

/// The Jacobian columns (3 x m, one `DVec3` per column) of the chain's effector position.
pub fn jacobian(chain: &Chain, dofs: &mut Vec<Dof>, columns: &mut Vec<DVec3>) {
    dofs.clear();
    columns.clear();
    let e = chain.effector();
    for i in 0..chain.len() {
        if !chain.moves_effector(i) {
            continue;
        }
        if let Some(a) = chain.slide_direction(i) {
            dofs.push(Dof::Offset(i));
            columns.push(a);
        } else if let Some(k) = chain.pin_axis(i) {
            dofs.push(Dof::Angle(i));
            columns.push(k.cross(e - chain.origin(i)));
        } else if matches!(chain.values()[i], Some(JointValue::Rotation(_))) {
            let f = chain.frame_rotation(i);
            let r = e - chain.origin(i);
            for (c, axis) in [DVec3::X, DVec3::Y, DVec3::Z].into_iter().enumerate() {
                dofs.push(Dof::Rotation(i, c));
                columns.push((f * axis).cross(r));
            }
        }
    }
}

/// Adds the joint-space step `delta` (one entry per column) to the chain's values.
pub fn apply_step(chain: &mut Chain, dofs: &[Dof], delta: &[f64]) {
    let mut k = 0;
    while k < dofs.len() {
        match dofs[k] {
            Dof::Angle(i) => {
                if let Some(JointValue::Angle(a)) = chain.values()[i] {
                    chain.set(i, JointValue::Angle(a + delta[k]));
                }
                k += 1;
            }
            Dof::Offset(i) => {
                if let Some(JointValue::Offset(d)) = chain.values()[i] {
                    chain.set(i, JointValue::Offset(d + delta[k]));
                }
                k += 1;
            }
            Dof::Rotation(i, _) => {
                let w = DVec3::new(delta[k], delta[k + 1], delta[k + 2]);
                if let Some(JointValue::Rotation(q)) = chain.values()[i] {
                    chain.set(i, JointValue::Rotation((DQuat::from_scaled_axis(w) * q).normalize()));
                }
                k += 3;
            }
        }
    }
}
