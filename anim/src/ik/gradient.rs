//! Plain gradient descent on `f(theta) = |E(theta) - T|^2`, the lecture's "simple inverse
//! kinematics algorithm": `theta <- theta - tau * grad f`, with `grad f = -2 J^T e`.
//!
//! Kept as a baseline. The step size is the one that minimises the linearised objective
//! along the gradient (Buss 2004 §4, the Jacobian-transpose method):
//! `alpha = (e . J J^T e) / |J J^T e|^2`, so the step is `alpha J^T e`; no line search, no
//! damping. It converges, slowly, in the way the lecture warns about (many small, zig-zag
//! steps).

use glam::DVec3;

use super::chain::Chain;
use super::jacobian::{Dof, apply_step, jacobian};
use super::{SolveParams, SolveStats};

pub fn solve(chain: &mut Chain, target: DVec3, params: &SolveParams, observer: &mut dyn FnMut(&Chain)) -> SolveStats {
    let mut residual = (chain.effector() - target).length();
    let mut iterations = 0;
    let mut dofs: Vec<Dof> = Vec::new();
    let mut cols: Vec<DVec3> = Vec::new();
    let mut delta: Vec<f64> = Vec::new();
    while residual > params.tolerance && iterations < params.max_iterations {
        jacobian(chain, &mut dofs, &mut cols);
        if dofs.is_empty() {
            break;
        }
        let e = target - chain.effector();
        // g = J^T e, and J J^T e = J g.
        delta.clear();
        delta.extend(cols.iter().map(|c| c.dot(e)));
        let jg: DVec3 = cols.iter().zip(&delta).map(|(c, g)| *c * *g).sum();
        let denom = jg.length_squared();
        if denom < 1e-300 {
            break; // zero gradient: stationary point
        }
        let alpha = e.dot(jg) / denom;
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
