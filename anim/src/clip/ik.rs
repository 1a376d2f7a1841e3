//! [`IkClip`]: goals layered on a base clip, solved frame by frame with a warm start.
//!
//! Sampling at time `t`:
//! 1. the base clip (rest pose, keyframes, mocap, ...) is sampled and run through FK;
//! 2. each goal, in priority order (and `passes` times round), builds its chain from the
//!    current pose, starts from the warm-start values, solves, turns the effector toward its
//!    orientation target, and writes the chain back into the pose;
//! 3. goals with `weight < 1` blend their solved values with the base clip's;
//! 4. the per-goal residuals are measured on the final pose.
//!
//! # Warm start, deterministically
//! Each frame starts from the solution of the previous frame, so smoothly moving targets give
//! smoothly moving joints and the two-bone elbow never flips. "Previous frame" is a fixed
//! grid, not whatever the caller rendered last: grid frame `k` is at `k / rate` seconds
//! (`rate` is the job's fps). Grid frame 0 starts from the base clip's pose; grid frame `k`
//! from the solution of grid frame `k - 1`, replayed from the start of its segment and cached.
//! A time on the grid warm-starts from the grid frame before it, a time between grid frames
//! from the one before it; times <= 0 start from the base pose. So the result at a time
//! depends only on the clip and that time, never on which frames were rendered before, in what
//! order or in which chunk of a farm: a subset renders bit-identical frames. Replays restart
//! from the base pose every [`SEGMENT`] grid frames (about 14 minutes at 24 fps), which bounds
//! the cost of rendering a single late frame and the cache's memory.

use std::sync::Mutex;

use glam::DAffine3;

use crate::clip::Clip;
use crate::error::Result;
use crate::fk::forward_kinematics;
use crate::ik::chain::Chain;
use crate::ik::goal::{Goal, IkDesc, LayerSettings, bind_goals};
use crate::ik::limits::blend;
use crate::ik::{GoalResult, solve};
use crate::joint::JointValue;
use crate::pose::Pose;
use crate::skeleton::Skeleton;
use crate::transform::{Transform, rotation_of};

/// Grid frames per warm-start replay segment.
pub const SEGMENT: usize = 20_000;

/// Solved chain values: per goal, per chain joint.
type Solution = Vec<Vec<Option<JointValue>>>;

#[derive(Debug, Default)]
struct WarmCache {
    segment: usize,
    solutions: Vec<Solution>,
}

/// IK goals on top of a base clip, bound to a skeleton.
#[derive(Debug)]
pub struct IkClip {
    base: Clip,
    goals: Vec<Goal>,
    settings: LayerSettings,
    rate: f64,
    cache: Mutex<WarmCache>,
}

impl Clone for IkClip {
    fn clone(&self) -> Self {
        let cache = self.cache.lock().unwrap_or_else(|e| e.into_inner());
        IkClip {
            base: self.base.clone(),
            goals: self.goals.clone(),
            settings: self.settings,
            rate: self.rate,
            cache: Mutex::new(WarmCache { segment: cache.segment, solutions: cache.solutions.clone() }),
        }
    }
}

impl IkClip {
    /// Binds `desc`'s goals to `skeleton`, on top of `base` (bound to the same skeleton).
    /// The warm-start grid defaults to 24 frames per second; see [`IkClip::set_rate`].
    pub fn bind(desc: &IkDesc, base: Clip, skeleton: &Skeleton) -> Result<IkClip> {
        let (goals, settings) = bind_goals(desc, skeleton)?;
        Ok(IkClip { base, goals, settings, rate: 24.0, cache: Mutex::new(WarmCache::default()) })
    }

    /// Sets the warm-start grid to `fps` frames per second (the job's rate), clearing the cache.
    pub fn set_rate(&mut self, fps: f64) {
        if fps.is_finite() && fps > 0.0 {
            self.rate = fps;
            *self.cache.get_mut().unwrap_or_else(|e| e.into_inner()) = WarmCache::default();
        }
    }

    /// The clip the goals are solved on top of.
    pub fn base(&self) -> &Clip {
        &self.base
    }

    /// The bound goals, in the order the file lists them.
    pub fn goals(&self) -> &[Goal] {
        &self.goals
    }

    /// The layer's settings after binding: passes over the goals and the residual limits.
    pub fn settings(&self) -> &LayerSettings {
        &self.settings
    }

    /// The base clip's range joined with the goals' key ranges.
    pub fn time_range(&self) -> (f64, f64) {
        let (mut lo, mut hi) = self.base.time_range();
        for g in &self.goals {
            lo = lo.min(g.target.start());
            hi = hi.max(g.target.end());
        }
        (lo, hi)
    }

    /// Samples the clip at `time` into `pose` and returns, per goal, how close it came.
    pub fn sample(&self, skeleton: &Skeleton, time: f64, pose: &mut Pose) -> Vec<GoalResult> {
        let init = self.warm_start(skeleton, time);
        self.solve_frame(skeleton, time, init.as_ref(), pose).1
    }

    /// The solution the frame at `time` starts from (see the module docs).
    fn warm_start(&self, skeleton: &Skeleton, time: f64) -> Option<Solution> {
        let g = time * self.rate;
        if !g.is_finite() || g <= 0.0 {
            return None;
        }
        let nearest = g.round();
        let from = if (g - nearest).abs() <= 1e-9 * g.max(1.0) {
            if (nearest as usize).is_multiple_of(SEGMENT) {
                return None; // a segment's first grid frame starts from the base pose
            }
            nearest as usize - 1
        } else {
            g.floor() as usize
        };
        Some(self.grid_solution(skeleton, from))
    }

    /// The solution of grid frame `k`, replaying (and caching) from its segment's start.
    fn grid_solution(&self, skeleton: &Skeleton, k: usize) -> Solution {
        let (segment, index) = (k / SEGMENT, k % SEGMENT);
        let mut cache = self.cache.lock().unwrap_or_else(|e| e.into_inner());
        if cache.segment != segment {
            cache.segment = segment;
            cache.solutions.clear();
        }
        let mut pose = Pose::rest(skeleton);
        while cache.solutions.len() <= index {
            let i = cache.solutions.len();
            let t = (segment * SEGMENT + i) as f64 / self.rate;
            let init = if i == 0 { None } else { cache.solutions.last().cloned() };
            let (solution, _) = self.solve_frame(skeleton, t, init.as_ref(), &mut pose);
            cache.solutions.push(solution);
        }
        cache.solutions[index].clone()
    }

    /// Samples the base, solves every goal from `init` (or the base pose) and blends.
    fn solve_frame(
        &self,
        skeleton: &Skeleton,
        time: f64,
        init: Option<&Solution>,
        pose: &mut Pose,
    ) -> (Solution, Vec<GoalResult>) {
        self.base.sample(skeleton, time, pose);
        let mut world = Vec::with_capacity(skeleton.len());
        forward_kinematics(skeleton, &pose.local, DAffine3::IDENTITY, &mut world);
        let any_partial = self.goals.iter().any(|g| g.weight < 1.0);
        let base_local: Vec<Transform> = if any_partial { pose.local.clone() } else { Vec::new() };
        let base_world = if any_partial { world.clone() } else { Vec::new() };

        let mut iterations = vec![0u32; self.goals.len()];
        for pass in 0..self.settings.passes {
            for (gi, goal) in self.goals.iter().enumerate() {
                let mut chain = Chain::new(skeleton, &goal.chain, &pose.local, &world);
                if pass == 0
                    && let Some(init) = init.and_then(|s| s.get(gi))
                {
                    chain.set_values(init);
                }
                let mut params = goal.params;
                params.pole = goal.pole.as_ref().map(|p| p.sample(time).normalize_or_zero());
                let stats = solve(goal.solver, &mut chain, goal.target.sample(time), &params, &mut |_| {});
                iterations[gi] += stats.iterations;
                if let Some(o) = &goal.orientation {
                    chain.orient_effector(o.sample(time));
                }
                write_chain(&chain, pose);
                forward_kinematics(skeleton, &pose.local, DAffine3::IDENTITY, &mut world);
            }
        }
        // The unblended solution, read from the final pose (later goals may share joints).
        let solution: Solution =
            self.goals.iter().map(|g| Chain::new(skeleton, &g.chain, &pose.local, &world).values().to_vec()).collect();

        if any_partial {
            for goal in self.goals.iter().filter(|g| g.weight < 1.0) {
                let base = Chain::new(skeleton, &goal.chain, &base_local, &base_world);
                let mut solved = Chain::new(skeleton, &goal.chain, &pose.local, &world);
                let blended: Vec<Option<JointValue>> = base
                    .values()
                    .iter()
                    .zip(solved.values())
                    .map(|(b, s)| match (b, s) {
                        (Some(b), Some(s)) => Some(blend(*b, *s, goal.weight)),
                        _ => *s,
                    })
                    .collect();
                solved.set_values(&blended);
                write_chain(&solved, pose);
            }
            forward_kinematics(skeleton, &pose.local, DAffine3::IDENTITY, &mut world);
        }

        // Report the values IK set, for the joint-limit check.
        for goal in &self.goals {
            let chain = Chain::new(skeleton, &goal.chain, &pose.local, &world);
            for (&j, v) in chain.joints().iter().zip(chain.values()) {
                if let Some(v) = v {
                    pose.joint_values.retain(|(k, _)| *k != j);
                    pose.joint_values.push((j, *v));
                }
            }
        }

        let results = self
            .goals
            .iter()
            .zip(&iterations)
            .map(|(goal, &iters)| {
                let effector = *goal.chain.last().expect("chains are never empty");
                let target = goal.target.sample(time);
                let residual = (world[effector].translation - target).length();
                let angle =
                    goal.orientation.as_ref().map(|o| rotation_of(&world[effector]).angle_between(o.sample(time)));
                let reached = residual <= goal.params.tolerance && angle.is_none_or(|a| a <= goal.angle_tolerance);
                GoalResult {
                    goal: goal.name.clone(),
                    solver: goal.solver,
                    target: target.to_array(),
                    residual,
                    angle_residual_deg: angle.map(f64::to_degrees),
                    iterations: iters,
                    reached,
                }
            })
            .collect();
        (solution, results)
    }
}

fn write_chain(chain: &Chain, pose: &mut Pose) {
    for (i, &j) in chain.joints().iter().enumerate() {
        pose.local[j] = chain.local(i);
    }
}
