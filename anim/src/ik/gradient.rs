//! Plain gradient descent on `f(theta) = |E(theta) - T|^2`, the lecture's "simple inverse
//! kinematics algorithm": `theta <- theta - tau * grad f`, with `grad f = -2 J^T e`.
//!
//! Kept as a baseline. The step size is the one that minimises the linearised objective
//! along the gradient (Buss 2004 §4, the Jacobian-transpose method):
//! `alpha = (e . J J^T e) / |J J^T e|^2`, so the step is `alpha J^T e`; no line search, no
//! damping; as in the DLS solver the error is clamped to a quarter of the chain's length and
//! no joint moves by more than 0.2 per step, so far targets do not make it oscillate. It converges, slowly, in the way the lecture warns about (many small, zig-zag
//! steps).

use glam::DVec3;

const MAX_STEP: f64 = 0.2;

use super::chain::Chain;
use super::jacobian::{Dof, apply_step, jacobian};
use super::{SolveParams, SolveStats};

/// Runs gradient steps until the effector is within `params.tolerance` of `target` or
/// `params.max_iterations` steps are done; `observer` sees the chain after each step.
pub fn solve(chain: &mut Chain, target: DVec3, params: &SolveParams, observer: &mut dyn FnMut(&Chain)) -> SolveStats {
    let mut residual = (chain.effector() - target).length();
    let mut iterations = 0;
    let mut dofs: Vec<Dof> = Vec::new();
    let mut cols: Vec<DVec3> = Vec::new();
    let mut delta: Vec<f64> = Vec::new();
    let max_e = 0.25 * chain.length().max(1e-9);
    while residual > params.tolerance && iterations < params.max_iterations {
        jacobian(chain, &mut dofs, &mut cols);
        if dofs.is_empty() {
            break;
        }
        let mut e = target - chain.effector();
        if e.length() > max_e {
            e = e.normalize() * max_e;
        }
        // g = J^T e, and J J^T e = J g.
        delta.clear();
        delta.extend(cols.iter().map(|c| c.dot(e)));
        let jg: DVec3 = cols.iter().zip(&delta).map(|(c, g)| *c * *g).sum();
        let denom = jg.length_squared();
        if denom < 1e-300 {
            break; // zero gradient: stationary point
        }
        // Cap the largest joint change (radians or rig units) so a step cannot jump over the
        // valley and fall into a two-cycle.
        let largest = delta.iter().fold(0.0f64, |m, g| m.max(g.abs()));
        let alpha = (e.dot(jg) / denom).min(MAX_STEP / largest.max(1e-300));
        for g in &mut delta {
            *g *= alpha;
        }
        apply_step(chain, &dofs, &delta);
        iterations += 1;
        residual = (chain.effector() - target).length();
        observer(chain);
    }
    SolveStats { iterations, residual }
}
