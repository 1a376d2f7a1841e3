//! Damped least squares (Wampler 1986; Nakamura & Hanafusa 1986; Buss 2004 §5):
//! `dtheta = J^T (J J^T + lambda^2 I)^-1 e`, with `e = T - E` the effector error. Near a
//! singularity (a straight chain) the damping keeps the step bounded where the plain
//! pseudo-inverse would explode.
//!
//! The damping adapts Levenberg-Marquardt style (Marquardt, SIAM J. Appl. Math. 11, 1963):
//! a step that lowers the residual is kept and `lambda` halves (toward Gauss-Newton speed
//! near the solution); a step that does not is undone and `lambda` triples. Every tried step
//! counts as an iteration. `lambda` starts at a tenth of the chain's length (its units are
//! those of `J`, lengths). The error is clamped to a quarter of the chain length so a far
//! target does not produce one huge, badly linearised step.

use glam::{DMat3, DVec3};

use super::chain::Chain;
use super::jacobian::{Dof, apply_step, jacobian};
use super::{SolveParams, SolveStats};

/// Runs damped least-squares steps until the effector is within `params.tolerance` of `target` or
/// `params.max_iterations` steps are done; `observer` sees the chain after each step.
pub fn solve(chain: &mut Chain, target: DVec3, params: &SolveParams, observer: &mut dyn FnMut(&Chain)) -> SolveStats {
    let mut residual = (chain.effector() - target).length();
    let mut iterations = 0;
    let scale = chain.length().max(1e-9);
    let mut lambda = 0.1 * scale;
    let (lambda_min, lambda_max) = (1e-6 * scale, 1e3 * scale);
    let mut dofs: Vec<Dof> = Vec::new();
    let mut cols: Vec<DVec3> = Vec::new();
    let mut delta: Vec<f64> = Vec::new();
    let mut saved = chain.values().to_vec();
    let mut need_jacobian = true;
    while residual > params.tolerance && iterations < params.max_iterations {
        if need_jacobian {
            jacobian(chain, &mut dofs, &mut cols);
            if dofs.is_empty() {
                break;
            }
        }
        let mut e = target - chain.effector();
        let max_e = 0.25 * scale;
        if e.length() > max_e {
            e = e.normalize() * max_e;
        }
        // J J^T is 3x3: sum of outer products of the columns.
        let mut jjt = DMat3::ZERO;
        for c in &cols {
            jjt += DMat3::from_cols(*c * c.x, *c * c.y, *c * c.z);
        }
        let y = (jjt + DMat3::from_diagonal(DVec3::splat(lambda * lambda))).inverse() * e;
        delta.clear();
        delta.extend(cols.iter().map(|c| c.dot(y)));
        saved.clear();
        saved.extend_from_slice(chain.values());
        apply_step(chain, &dofs, &delta);
        iterations += 1;
        let r = (chain.effector() - target).length();
        if r < residual {
            residual = r;
            lambda = (lambda * 0.5).max(lambda_min);
            need_jacobian = true;
        } else {
            chain.set_values(&saved);
            lambda = (lambda * 3.0).min(lambda_max);
            need_jacobian = false;
            if lambda >= lambda_max {
                observer(chain);
                break; // no step helps: a local minimum or a limit holds the chain
            }
        }
        observer(chain);
    }
    SolveStats { iterations, residual }
}
