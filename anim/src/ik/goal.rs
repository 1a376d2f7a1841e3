//! IK goals as JSON, and binding them to a skeleton. Format (positions in rig units, world
//! space; times in seconds; angles in degrees):
//!
//! ```json
//! { "solver": "fabrik", "tolerance": 1e-4, "max_iterations": 50, "passes": 1,
//!   "goals": [
//!     { "name": "left_foot", "effector": "l_ankle", "root": "l_hip", "solver": "two_bone",
//!       "target": { "interpolation": "smooth",
//!                   "keys": [ { "time": 0, "value": [0.1, 0.05, 0.2] }, { "time": 1, "value": [0.1, 0.3, 0.5] } ] },
//!       "orientation": { "value": [0, 0, 0] },
//!       "pole": { "value": [0, 0, 1] },
//!       "weight": 1.0, "priority": 0 } ] }
//! ```
//! A track is either `{"value": v}` (constant) or `{"interpolation": ..., "keys": [...]}`
//! with the interpolations of keyframe clips (`step`, `linear`, `smooth`). Orientations are
//! intrinsic XYZ Euler angles in degrees or quaternions `[x, y, z, w]`; the pole is a world
//! direction toward which the mid joint (knee, elbow) bends, used by `two_bone`.
//! `weight` blends the solved values with the base clip's (0: base only, 1: IK only);
//! goals are solved in increasing `priority` (ties in listed order), so the highest priority
//! is solved last and wins where chains share joints; `passes` repeats the round.

use glam::{DQuat, DVec3, DVec4, EulerRot};
use serde::{Deserialize, Serialize};

use super::chain::{Chain, chain_path};
use super::{DEFAULT_TOLERANCE, SolveParams, Solver, two_bone};
use crate::error::{Error, Result};
use crate::joint::JointKind;
use crate::skeleton::Skeleton;
use crate::track::keys::{KeyDesc, KeyInterpolation, KeyValue, key_times};
use crate::track::{Interpolation, Track, catmull_rom_tangents};

/// The IK layer of a clip: goals and the settings they default to.
#[derive(Debug, Clone, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct IkDesc {
    /// The goals, each solved on every frame: at least one, no two sharing an effector.
    pub goals: Vec<GoalDesc>,
    /// Default solver of every goal: `two_bone`, `ccd`, `fabrik` (default), `dls`, `gradient`
    /// (a slow baseline that may stop short of a reachable target on a limited chain).
    #[serde(default)]
    pub solver: Option<Solver>,
    /// Default position tolerance, rig units (default 1e-4).
    #[serde(default)]
    pub tolerance: Option<f64>,
    /// Default iteration limit (default per solver: two_bone 4, ccd 100, fabrik 50, dls 50, gradient 500).
    #[serde(default)]
    pub max_iterations: Option<u32>,
    /// Rounds over all goals, for chains that share joints (default 1).
    #[serde(default)]
    pub passes: Option<u32>,
    /// Orientation goals count as reached within this angle, degrees (default 0.1).
    #[serde(default)]
    pub angle_tolerance_deg: Option<f64>,
    /// Fail a frame (check `ik`) when a goal ends farther than this from its target, rig units.
    #[serde(default)]
    pub max_residual: Option<f64>,
    /// Fail a frame (check `ik`) when a goal's orientation is off by more than this, degrees.
    #[serde(default)]
    pub max_angle_residual_deg: Option<f64>,
}

/// One goal: an effector, the chain that moves it, and where it should be.
#[derive(Debug, Clone, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct GoalDesc {
    /// Name in reports (default: the effector's name).
    #[serde(default)]
    pub name: Option<String>,
    /// The joint whose origin should reach the target.
    pub effector: String,
    /// The topmost joint the goal may move; the chain runs from it down to the effector.
    pub root: String,
    /// Target position over time (world space, rig units).
    pub target: TrackDesc,
    /// Target world orientation of the effector joint over time.
    #[serde(default)]
    pub orientation: Option<TrackDesc>,
    /// World direction the mid joint bends toward (two_bone only).
    #[serde(default)]
    pub pole: Option<TrackDesc>,
    /// Solver of this goal (default: the layer's `solver`, else `fabrik`).
    #[serde(default)]
    pub solver: Option<Solver>,
    /// Position tolerance of this goal, rig units, > 0 (default: the layer's `tolerance`, else
    /// 1e-4).
    #[serde(default)]
    pub tolerance: Option<f64>,
    /// Iteration limit of this goal, 1 to 100000 (default: the layer's `max_iterations`, else the
    /// solver's own).
    #[serde(default)]
    pub max_iterations: Option<u32>,
    /// 0 to 1: how much of the IK solution replaces the base clip's values (default 1).
    #[serde(default)]
    pub weight: Option<f64>,
    /// Goals solve in increasing priority; the highest wins shared joints (default 0).
    #[serde(default)]
    pub priority: i32,
}

/// A constant (`value`) or keyed (`keys`) value over time.
#[derive(Debug, Clone, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TrackDesc {
    /// Constant value: `[x, y, z]` for positions and directions, Euler degrees `[x, y, z]` or a
    /// quaternion `[x, y, z, w]` for orientations. Give either this or `keys`.
    #[serde(default)]
    pub value: Option<Vec<f64>>,
    /// How keyed values are interpolated: `step`, `linear` (default) or `smooth`; ignored for a
    /// constant `value`.
    #[serde(default)]
    pub interpolation: KeyInterpolation,
    /// Keyed values over time (seconds, strictly increasing), each of the shape `value` takes. Give
    /// either this or `value`.
    #[serde(default)]
    pub keys: Option<Vec<KeyDesc>>,
}

/// A goal bound to a skeleton.
#[derive(Debug, Clone)]
pub struct Goal {
    /// Name in reports: the file's `name`, else the effector joint's.
    pub name: String,
    /// Skeleton joints from the root down to the effector.
    pub chain: Vec<usize>,
    /// The solver that moves the chain.
    pub solver: Solver,
    /// Tolerance and iteration limit, after the layer's defaults; `pole` is filled per frame.
    pub params: SolveParams,
    /// Target position of the effector over time, world space, rig units.
    pub target: Track<DVec3>,
    /// Target world orientation of the effector over time; None: position only.
    pub orientation: Option<Track<DQuat>>,
    /// World direction the mid joint bends toward over time (two_bone only); None: the chain's
    /// current bend plane.
    pub pole: Option<Track<DVec3>>,
    /// Blend of the solved values over the base clip's, in [0, 1] (1: IK only).
    pub weight: f64,
    /// Solve order: increasing priority, so the highest wins joints shared with other goals.
    pub priority: i32,
    /// Radians.
    pub angle_tolerance: f64,
}

/// Settings of the whole layer after binding.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LayerSettings {
    /// Rounds over all goals per frame, 1 to 100.
    pub passes: u32,
    /// A frame fails check `ik` when a goal's residual exceeds this distance (rig units); None: no
    /// limit.
    pub max_residual: Option<f64>,
    /// Radians.
    pub max_angle_residual: Option<f64>,
}

fn positive(v: Option<f64>, default: f64, field: &str) -> Result<f64> {
    match v {
        None => Ok(default),
        Some(x) if x.is_finite() && x > 0.0 => Ok(x),
        Some(x) => Err(Error::field(field, format!("must be > 0, got {x}"))),
    }
}

fn iterations(v: Option<u32>, default: u32, field: &str) -> Result<u32> {
    match v {
        None => Ok(default),
        Some(n) if (1..=100_000).contains(&n) => Ok(n),
        Some(n) => Err(Error::field(field, format!("must be between 1 and 100000, got {n}"))),
    }
}

/// Binds the goals to `skeleton`; errors name the field (`goals[1].target.keys[0].time`).
pub fn bind_goals(desc: &IkDesc, skeleton: &Skeleton) -> Result<(Vec<Goal>, LayerSettings)> {
    if desc.goals.is_empty() {
        return Err(Error::field("goals", "must list at least one goal"));
    }
    let tolerance = positive(desc.tolerance, DEFAULT_TOLERANCE, "tolerance")?;
    let angle_tolerance = positive(desc.angle_tolerance_deg, 0.1, "angle_tolerance_deg")?.to_radians();
    let passes = match desc.passes {
        None => 1,
        Some(n) if (1..=100).contains(&n) => n,
        Some(n) => return Err(Error::field("passes", format!("must be between 1 and 100, got {n}"))),
    };
    let max_residual = desc.max_residual.map(|_| positive(desc.max_residual, 0.0, "max_residual")).transpose()?;
    let max_angle = desc
        .max_angle_residual_deg
        .map(|_| positive(desc.max_angle_residual_deg, 0.0, "max_angle_residual_deg").map(f64::to_radians))
        .transpose()?;
    let mut goals: Vec<Goal> = Vec::with_capacity(desc.goals.len());
    for (gi, g) in desc.goals.iter().enumerate() {
        let at = |f: &str| format!("goals[{gi}].{f}");
        let find = |name: &str, field: &str| {
            skeleton
                .find(name)
                .ok_or_else(|| Error::not_found(at(field), format!("the rig has no joint named '{name}'")))
        };
        let effector = find(&g.effector, "effector")?;
        let root = find(&g.root, "root")?;
        let chain = chain_path(skeleton, root, effector).map_err(|e| e.under(at("root")))?;
        if let Some(other) = goals.iter().find(|o| o.chain.last() == Some(&effector)) {
            return Err(Error::field(
                at("effector"),
                format!("joint '{}' already has a goal ('{}')", g.effector, other.name),
            ));
        }
        let solver = g.solver.or(desc.solver).unwrap_or(Solver::Fabrik);
        let rest = skeleton.rest_pose();
        let mut world = Vec::new();
        crate::fk::forward_kinematics(skeleton, &rest, glam::DAffine3::IDENTITY, &mut world);
        let probe = Chain::new(skeleton, &chain, &rest, &world);
        if !(0..probe.len()).any(|i| probe.moves_effector(i)) {
            return Err(Error::field(
                at("root"),
                format!("no joint from '{}' to '{}' can move the effector (all are fixed)", g.root, g.effector),
            ));
        }
        if solver == Solver::TwoBone {
            two_bone::bones(&probe).map_err(|e| e.under(at("solver")))?;
        }
        if g.pole.is_some() && solver != Solver::TwoBone {
            return Err(Error::field(
                at("pole"),
                format!("only the two_bone solver uses a pole vector (this goal uses {})", solver.name()),
            ));
        }
        if g.orientation.is_some()
            && matches!(skeleton.joint(effector).kind, JointKind::Fixed | JointKind::Prismatic { .. })
        {
            return Err(Error::field(
                at("orientation"),
                format!(
                    "the effector '{}' is a {} joint and cannot turn",
                    g.effector,
                    skeleton.joint(effector).kind.name()
                ),
            ));
        }
        let weight = match g.weight {
            None => 1.0,
            Some(w) if (0.0..=1.0).contains(&w) => w,
            Some(w) => return Err(Error::field(at("weight"), format!("must be between 0 and 1, got {w}"))),
        };
        let params = SolveParams {
            tolerance: positive(g.tolerance, tolerance, &at("tolerance"))?,
            max_iterations: iterations(
                g.max_iterations,
                desc.max_iterations.unwrap_or(solver.default_max_iterations()),
                &at("max_iterations"),
            )?,
            pole: None,
        };
        if let Some(n) = desc.max_iterations {
            iterations(Some(n), n, "max_iterations")?;
        }
        let target = vec3_track(&g.target, &at("target"), false)?;
        let pole = g.pole.as_ref().map(|p| vec3_track(p, &at("pole"), true)).transpose()?;
        let orientation = g.orientation.as_ref().map(|o| rotation_track(o, &at("orientation"))).transpose()?;
        goals.push(Goal {
            name: g.name.clone().unwrap_or_else(|| g.effector.clone()),
            chain,
            solver,
            params,
            target,
            orientation,
            pole,
            weight,
            priority: g.priority,
            angle_tolerance,
        });
    }
    // Stable: ties keep their listed order.
    goals.sort_by_key(|g| g.priority);
    Ok((goals, LayerSettings { passes, max_residual, max_angle_residual: max_angle }))
}

/// Key times and raw values of a track description, checked.
fn keys_of(desc: &TrackDesc, field: &str) -> Result<(Vec<f64>, Vec<Vec<f64>>, Interpolation)> {
    let interpolation = match desc.interpolation {
        KeyInterpolation::Step => Interpolation::Step,
        KeyInterpolation::Linear => Interpolation::Linear,
        KeyInterpolation::Smooth => Interpolation::CubicSpline,
    };
    match (&desc.value, &desc.keys) {
        (Some(_), Some(_)) => Err(Error::field(field, "give either `value` or `keys`, not both")),
        (None, None) => Err(Error::field(field, "needs a `value` or `keys`")),
        (Some(v), None) => Ok((vec![0.0], vec![v.clone()], Interpolation::Linear)),
        (None, Some(keys)) => {
            let times = key_times(keys, &format!("{field}.keys"))?;
            let values: Vec<Vec<f64>> = keys
                .iter()
                .map(|k| match &k.value {
                    KeyValue::Array(a) => a.clone(),
                    KeyValue::Number(x) => vec![*x],
                })
                .collect();
            Ok((times, values, interpolation))
        }
    }
}

fn value_field(desc: &TrackDesc, field: &str, i: usize) -> String {
    if desc.keys.is_some() { format!("{field}.keys[{i}].value") } else { format!("{field}.value") }
}

fn vec3_track(desc: &TrackDesc, field: &str, nonzero: bool) -> Result<Track<DVec3>> {
    let (times, raw, interpolation) = keys_of(desc, field)?;
    let mut values = Vec::with_capacity(raw.len());
    for (i, v) in raw.iter().enumerate() {
        let ok = v.len() == 3 && v.iter().all(|x| x.is_finite());
        if !ok || (nonzero && DVec3::from_slice(v).length() < 1e-12) {
            let what = if nonzero { "a finite, non-zero [x, y, z]" } else { "[x, y, z] (finite numbers)" };
            return Err(Error::field(value_field(desc, field, i), format!("must be {what}")));
        }
        values.push(DVec3::from_slice(v));
    }
    let tangents = if interpolation == Interpolation::CubicSpline {
        component_tangents(&times, &values.iter().map(|v| v.to_array().to_vec()).collect::<Vec<_>>())
            .into_iter()
            .map(|(a, b)| (DVec3::from_slice(&a), DVec3::from_slice(&b)))
            .collect()
    } else {
        Vec::new()
    };
    Track::new(times, values, tangents, interpolation).map_err(|e| e.under(format!("{field}.keys")))
}

fn rotation_track(desc: &TrackDesc, field: &str) -> Result<Track<DQuat>> {
    let (times, raw, interpolation) = keys_of(desc, field)?;
    let mut values: Vec<DQuat> = Vec::with_capacity(raw.len());
    for (i, a) in raw.iter().enumerate() {
        let finite = a.iter().all(|x| x.is_finite());
        let q = match a.len() {
            3 if finite => DQuat::from_euler(EulerRot::XYZ, a[0].to_radians(), a[1].to_radians(), a[2].to_radians()),
            4 if finite && DVec4::from_slice(a).length() > 1e-9 => DQuat::from_vec4(DVec4::from_slice(a)).normalize(),
            _ => {
                return Err(Error::field(
                    value_field(desc, field, i),
                    "must be Euler angles [x, y, z] in degrees or a non-zero quaternion [x, y, z, w]",
                ));
            }
        };
        let q = match values.last() {
            Some(prev) if prev.dot(q) < 0.0 => -q,
            _ => q,
        };
        values.push(q);
    }
    let tangents = if interpolation == Interpolation::CubicSpline {
        component_tangents(&times, &values.iter().map(|q| q.to_array().to_vec()).collect::<Vec<_>>())
            .into_iter()
            .map(|(a, b)| (DQuat::from_slice(&a), DQuat::from_slice(&b)))
            .collect()
    } else {
        Vec::new()
    };
    Track::new(times, values, tangents, interpolation).map_err(|e| e.under(format!("{field}.keys")))
}

/// Catmull-Rom tangents per component.
fn component_tangents(times: &[f64], values: &[Vec<f64>]) -> Vec<(Vec<f64>, Vec<f64>)> {
    let dims = values.first().map_or(0, Vec::len);
    let mut out = vec![(vec![0.0; dims], vec![0.0; dims]); times.len()];
    for c in 0..dims {
        let comp: Vec<f64> = values.iter().map(|v| v[c]).collect();
        for (o, (a, b)) in out.iter_mut().zip(catmull_rom_tangents(times, &comp)) {
            o.0[c] = a;
            o.1[c] = b;
        }
    }
    out
}
