//! Structural labelling of a humanoid skeleton: which joints are the hips, the spine, the
//! chest, the neck and head, and the two arms and legs, found from the shape of the joint
//! tree rather than from names (names decide left from right and break ties).
//!
//! Why structure: names collide between conventions. `LeftShoulder` is the collarbone in
//! HumanIK/CMU-cgspeed (`LeftShoulder`/`LeftArm`/`LeftForeArm`) and the upper arm in the
//! CMU "3dsMax-friendly" set (`LeftCollar`/`LeftShoulder`/`LeftElbow`); no alias table can
//! resolve that, the tree can (retargeting note §2.3-2.4; the same idea as Retarget BVH's
//! `findArmature` and Godot's `BoneMapper`, which search between bones already found).
//!
//! # Sites and drivers
//! Joints closer than 1e-3 of the skeleton's extent to their parent share a *site* (CMU has
//! many zero-offset joints: `LHipJoint`, `LowerBack`, `Neck`, `LeftShoulder`, `lhand`). A
//! [`Segment`] runs from one site to the next; its *driver* is the joint of the start site on
//! the path to the end site whose world rotation carries the segment (the deepest one there,
//! so its world rotation includes every co-located joint's).
//!
//! # The labelling
//! 1. **Hips**: walking from the root along the heaviest branch, the first site with three or
//!    more branches (twist/roll helpers and branches without skin joints do not count). The
//!    heaviest branch is the spine; the two branches reaching farthest from the spine's
//!    direction are the legs.
//! 2. **Chest**: the first site up the spine with three or more branches. The branch whose end
//!    rises highest along hips -> chest is the neck and head; the two heaviest others are arms.
//! 3. **Arms** end at the **wrist**, the first site that branches (fingers) or the leaf; counted
//!    back from there: forearm, upper arm, then the chest -> shoulder segment, a collarbone
//!    when it has a driver of its own rather than the chest. (Not "the two longest segments":
//!    the CMU collarbone is as long as the forearm.)
//! 4. **Legs**: hips -> hip joint (a pelvis offset, when it is short next to the thigh), thigh,
//!    shin, then the foot (ankle -> toe) and the toe when the skeleton has them.
//! 5. **Character frame**: up = hips -> head end; forward = the mean ankle -> toe direction made
//!    horizontal (else from the side names); left = up x forward. Each is snapped to the nearest
//!    world axis when within 25 degrees, so the head's forward lean does not tilt "up".
//! 6. **Sides**: names (`Left*`, `*_L`, `lhand`, ...) when they name the two limbs opposite
//!    sides, else which side of the body the limb is on. A disagreement is a warning.

use glam::{DMat3, DVec3};

use super::names::{Side, name_side};
use crate::fk::forward_kinematics;
use crate::skeleton::Skeleton;

/// One bone of the body: from a site to the next.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    /// The joint whose world rotation carries the segment.
    pub driver: usize,
    /// The first joint of the end site.
    pub end_joint: usize,
    /// Rest world positions of the two sites.
    pub from: DVec3,
    /// Rest world position of the end site.
    pub to: DVec3,
}

impl Segment {
    /// Rest length of the segment (rig units).
    pub fn length(&self) -> f64 {
        (self.to - self.from).length()
    }

    /// Unit direction, start to end.
    pub fn direction(&self) -> DVec3 {
        (self.to - self.from).normalize_or_zero()
    }
}

/// An arm or a leg.
#[derive(Debug, Clone, PartialEq)]
pub struct Limb {
    /// Which side of the body the limb is on.
    pub side: Side,
    /// Chest -> shoulder (hips -> hip joint): a collarbone or pelvis offset; its driver is the
    /// chest (hips) itself when the skeleton has no such joint. `None` when the upper arm
    /// (thigh) starts at the chest (hips) site.
    pub base: Option<Segment>,
    /// Upper arm or thigh.
    pub upper: Segment,
    /// Forearm or shin.
    pub lower: Segment,
    /// The joint that carries the hand (foot): at the wrist (ankle) site, the deepest joint
    /// above all its branches.
    pub end: usize,
    /// Legs: ankle -> toe, when the skeleton has a toe.
    pub foot: Option<Segment>,
    /// Legs: the toe joint (driver of toe -> tip, or the toe leaf).
    pub toe: Option<usize>,
}

/// The labelled skeleton.
#[derive(Debug, Clone, PartialEq)]
pub struct Body {
    /// The joint that carries the pelvis (the deepest joint of the hips site above its branches).
    pub hips: usize,
    /// The joint that carries the rib cage.
    pub chest: usize,
    /// Hips site -> chest site.
    pub spine: Vec<Segment>,
    /// Chest site -> the head's end.
    pub neck: Vec<Segment>,
    /// The joint at the head's end (a leaf).
    pub head_end: usize,
    /// `[left, right]`.
    pub arms: [Limb; 2],
    /// `[left, right]`.
    pub legs: [Limb; 2],
    /// Columns: the character's left, up and forward (unit, right-handed), in skeleton space.
    pub frame: DMat3,
    /// Rest world positions of every joint.
    pub rest: Vec<DVec3>,
    /// Name/structure disagreements worth a warning.
    pub warnings: Vec<String>,
}

impl Body {
    /// The rest world position of the hips.
    pub fn hips_position(&self) -> DVec3 {
        self.rest[self.hips]
    }

    /// Mean over both legs of thigh + shin, the body's scale for root motion.
    pub fn leg_length(&self) -> f64 {
        self.legs.iter().map(|l| l.upper.length() + l.lower.length()).sum::<f64>() / 2.0
    }
}

/// Rest world positions of every joint.
pub fn rest_positions(skeleton: &Skeleton) -> Vec<DVec3> {
    let mut world = Vec::new();
    forward_kinematics(skeleton, &skeleton.rest_pose(), glam::DAffine3::IDENTITY, &mut world);
    world.iter().map(|m| m.translation).collect()
}

/// The tree with its sites, for the walks below.
struct Tree<'a> {
    skeleton: &'a Skeleton,
    pos: Vec<DVec3>,
    site: Vec<usize>,
    children: Vec<Vec<usize>>,
    /// Counted joints in each joint's subtree (itself included).
    weight: Vec<usize>,
    /// Joints of each site, in skeleton order.
    site_joints: Vec<Vec<usize>>,
}

fn is_helper(name: &str) -> bool {
    let n = name.to_ascii_lowercase();
    n.contains("twist") || n.contains("roll")
}

impl<'a> Tree<'a> {
    fn new(skeleton: &'a Skeleton, counted: Option<&[bool]>) -> Tree<'a> {
        let n = skeleton.len();
        let pos = rest_positions(skeleton);
        let is_counted = |j: usize| counted.is_none_or(|c| c.get(j).copied().unwrap_or(true));
        let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
        for (j, p) in pos.iter().enumerate() {
            if is_counted(j) {
                lo = lo.min(*p);
                hi = hi.max(*p);
            }
        }
        let extent = if lo.x.is_finite() { (hi - lo).length() } else { 0.0 };
        let eps = (1e-3 * extent).max(1e-12);
        let mut children = vec![Vec::new(); n];
        let mut site = vec![0; n];
        let mut site_joints: Vec<Vec<usize>> = Vec::new();
        for (j, joint) in skeleton.joints().iter().enumerate() {
            match joint.parent {
                Some(p) if (pos[j] - pos[p]).length() <= eps => {
                    site[j] = site[p];
                    site_joints[site[p]].push(j);
                }
                _ => {
                    site[j] = site_joints.len();
                    site_joints.push(vec![j]);
                }
            }
            if let Some(p) = joint.parent {
                children[p].push(j);
            }
        }
        let mut weight: Vec<usize> = (0..n).map(|j| usize::from(is_counted(j))).collect();
        for j in (0..n).rev() {
            if let Some(p) = skeleton.joint(j).parent {
                weight[p] += weight[j];
            }
        }
        Tree { skeleton, pos, site, children, weight, site_joints }
    }

    /// The segments leaving a site: to children in other sites that hold counted joints and
    /// are not twist/roll helpers.
    fn edges(&self, site: usize) -> Vec<Segment> {
        let mut out = Vec::new();
        for &j in &self.site_joints[site] {
            for &c in &self.children[j] {
                if self.site[c] != site && self.weight[c] > 0 && !is_helper(&self.skeleton.joint(c).name) {
                    out.push(Segment { driver: j, end_joint: c, from: self.pos[j], to: self.pos[c] });
                }
            }
        }
        out
    }

    fn end_site(&self, s: &Segment) -> usize {
        self.site[s.end_joint]
    }

    /// The deepest joint of `site` above every edge's driver (the site's last joint when it
    /// has no edges).
    fn carrier(&self, site: usize, edges: &[Segment]) -> usize {
        let joints = &self.site_joints[site];
        let path = |mut j: usize| {
            let mut p = vec![j];
            while let Some(q) = self.skeleton.joint(j).parent.filter(|q| self.site[*q] == site) {
                p.push(q);
                j = q;
            }
            p.reverse();
            p
        };
        if edges.is_empty() {
            return *joints.last().expect("sites are never empty");
        }
        let paths: Vec<Vec<usize>> = edges.iter().map(|e| path(e.driver)).collect();
        let mut common = paths[0][0];
        for k in 0.. {
            match paths[0].get(k) {
                Some(&j) if paths.iter().all(|p| p.get(k) == Some(&j)) => common = j,
                _ => break,
            }
        }
        common
    }

    /// Lowest value of `(p - origin) . dir` over the joints below `joint`.
    fn reach(&self, joint: usize, origin: DVec3, dir: DVec3, best: fn(f64, f64) -> f64, init: f64) -> f64 {
        let mut stack = vec![joint];
        let mut r = init;
        while let Some(j) = stack.pop() {
            r = best(r, (self.pos[j] - origin).dot(dir));
            stack.extend(&self.children[j]);
        }
        r
    }

    fn heaviest(&self, edges: &[Segment]) -> Option<Segment> {
        // Ties go to the first in skeleton order (`max_by_key` keeps the last, so reverse).
        edges.iter().rev().max_by_key(|e| self.weight[e.end_joint]).copied()
    }

    fn name(&self, j: usize) -> &str {
        &self.skeleton.joint(j).name
    }
}

/// Why a skeleton could not be labelled as a humanoid (which part of the body is missing);
/// retargeting then matches joints by name and says why in a warning.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct NotHumanoid(pub String);

/// A leg's parts: pelvis offset, thigh, shin, ankle joint, foot, toe joint.
type LegParts = (Option<Segment>, Segment, Segment, usize, Option<Segment>, Option<usize>);

/// Labels `skeleton` as a humanoid. `counted` marks the joints that matter (the skin joints
/// of a glTF rig; `None`: all); other nodes are walked through but do not make branches.
/// The error says which part of the body could not be found.
pub fn label(skeleton: &Skeleton, counted: Option<&[bool]>) -> Result<Body, NotHumanoid> {
    if skeleton.is_empty() {
        return Err(NotHumanoid("the skeleton is empty".into()));
    }
    let t = Tree::new(skeleton, counted);
    let root = (0..skeleton.len())
        .filter(|&j| skeleton.joint(j).parent.is_none())
        .max_by_key(|&j| (t.weight[j], usize::MAX - j))
        .expect("a non-empty skeleton has a root");

    // 1. Hips.
    let mut site = t.site[root];
    let hips_edges = loop {
        let edges = t.edges(site);
        if edges.len() >= 3 {
            break edges;
        }
        match t.heaviest(&edges) {
            Some(e) => site = t.end_site(&e),
            None => return Err(NotHumanoid("no joint branches into a spine and two legs (hips not found)".into())),
        }
    };
    let hips = t.carrier(site, &hips_edges);
    let hips_pos = t.pos[hips];
    let spine_edge = t.heaviest(&hips_edges).expect("three edges");
    let spine_dir = (spine_edge.to - hips_pos).normalize_or_zero();
    let mut others: Vec<Segment> = hips_edges.iter().filter(|e| **e != spine_edge).copied().collect();
    others.sort_by(|a, b| {
        let ra = t.reach(a.end_joint, hips_pos, spine_dir, f64::min, f64::INFINITY);
        let rb = t.reach(b.end_joint, hips_pos, spine_dir, f64::min, f64::INFINITY);
        ra.total_cmp(&rb)
    });
    let leg_edges = [others[0], others[1]];

    // 2. Spine up to the chest.
    let mut spine = vec![spine_edge];
    let mut site = t.end_site(&spine_edge);
    let chest_edges = loop {
        let edges = t.edges(site);
        if edges.len() >= 3 {
            break edges;
        }
        match t.heaviest(&edges) {
            Some(e) => {
                spine.push(e);
                site = t.end_site(&e);
            }
            None => {
                return Err(NotHumanoid(
                    "the spine never branches into the neck and two arms (chest not found)".into(),
                ));
            }
        }
    };
    let chest = t.carrier(site, &chest_edges);
    let chest_pos = t.pos[chest];
    let up_guess = (chest_pos - hips_pos).normalize_or_zero();
    let rise = |e: &Segment| t.reach(e.end_joint, chest_pos, up_guess, f64::max, f64::NEG_INFINITY);
    let neck_edge = *chest_edges.iter().max_by(|a, b| rise(a).total_cmp(&rise(b))).expect("three edges");
    let mut arm_edges: Vec<Segment> = chest_edges.iter().filter(|e| **e != neck_edge).copied().collect();
    arm_edges.sort_by_key(|e| std::cmp::Reverse(t.weight[e.end_joint]));
    let arm_edges = [arm_edges[0], arm_edges[1]];

    // 3. Neck and head: follow the branch that rises most.
    let mut neck = vec![neck_edge];
    let mut site = t.end_site(&neck_edge);
    loop {
        let edges = t.edges(site);
        let Some(e) = edges.iter().max_by(|a, b| rise(a).total_cmp(&rise(b))).copied() else { break };
        neck.push(e);
        site = t.end_site(&e);
    }
    let head_end = t.carrier(site, &[]);

    // 4. Arms: to the wrist, then count back.
    let arm = |first: Segment| -> Result<(Option<Segment>, Segment, Segment, usize), NotHumanoid> {
        let mut segs = vec![first];
        let mut site = t.end_site(&first);
        let wrist_edges = loop {
            let edges = t.edges(site);
            if edges.len() != 1 {
                break edges;
            }
            segs.push(edges[0]);
            site = t.end_site(&edges[0]);
        };
        if segs.len() < 2 {
            return Err(NotHumanoid(format!("the arm at '{}' has fewer than two bones", t.name(first.end_joint))));
        }
        let n = segs.len();
        let base = (n >= 3).then(|| segs[n - 3]);
        Ok((base, segs[n - 2], segs[n - 1], t.carrier(site, &wrist_edges)))
    };
    // 5. Legs: the chain to the leaf.
    let leg = |first: Segment| -> Result<LegParts, NotHumanoid> {
        let mut segs = vec![first];
        let mut site = t.end_site(&first);
        while let Some(e) = t.heaviest(&t.edges(site)) {
            segs.push(e);
            site = t.end_site(&e);
        }
        let leaf = t.carrier(site, &[]);
        let has_base = segs.len() >= 3 && segs[0].length() < 0.75 * segs[1].length();
        let rest = if has_base { &segs[1..] } else { &segs[..] };
        if rest.len() < 2 {
            return Err(NotHumanoid(format!("the leg at '{}' has fewer than two bones", t.name(first.end_joint))));
        }
        let foot = rest.get(2).copied();
        let end = foot.map_or_else(|| if rest.len() == 2 { leaf } else { rest[1].end_joint }, |f| f.driver);
        let toe = match (foot, rest.get(3)) {
            (_, Some(toe)) => Some(toe.driver),
            (Some(_), None) => Some(leaf),
            (None, None) => None,
        };
        Ok((has_base.then(|| segs[0]), rest[0], rest[1], end, foot, toe))
    };
    let mut arms = Vec::new();
    for e in arm_edges {
        let (base, upper, lower, end) = arm(e)?;
        arms.push(Limb { side: Side::Centre, base, upper, lower, end, foot: None, toe: None });
    }
    let mut legs = Vec::new();
    for e in leg_edges {
        let (base, upper, lower, end, foot, toe) = leg(e)?;
        legs.push(Limb { side: Side::Centre, base, upper, lower, end, foot, toe });
    }

    // 6. Character frame and sides.
    let mut warnings = Vec::new();
    let up = snap((t.pos[head_end] - hips_pos).normalize_or_zero(), None);
    if up == DVec3::ZERO {
        return Err(NotHumanoid("the head's end is at the hips (no up direction)".into()));
    }
    let named_side = |l: &Limb| {
        let joints = [l.upper.driver, l.lower.driver, l.end];
        joints.iter().map(|&j| name_side(t.name(j))).find(|s| *s != Side::Centre).unwrap_or(Side::Centre)
    };
    let forward_from_feet: DVec3 =
        legs.iter().filter_map(|l| l.foot).map(|f| f.direction()).fold(DVec3::ZERO, |a, b| a + b);
    let horizontal = |v: DVec3| (v - up * v.dot(up)).normalize_or_zero();
    let mut forward = horizontal(forward_from_feet);
    if forward == DVec3::ZERO {
        // No feet: from the limbs the names call left and right.
        let mut left = DVec3::ZERO;
        for limbs in [&arms, &legs] {
            for l in limbs.iter() {
                match named_side(l) {
                    Side::Left => left += l.upper.from,
                    Side::Right => left -= l.upper.from,
                    Side::Centre => {}
                }
            }
        }
        forward = horizontal(horizontal(left).cross(up));
        if forward == DVec3::ZERO {
            return Err(NotHumanoid("cannot tell which way the character faces (no feet, no left/right names)".into()));
        }
    }
    let mut forward = snap(forward, Some(up));
    for (what, limbs, centre) in [("arms", &mut arms, chest_pos), ("legs", &mut legs, hips_pos)] {
        let left = up.cross(forward);
        let geometric: Vec<Side> = limbs
            .iter()
            .map(|l| if (l.upper.from - centre).dot(left) >= 0.0 { Side::Left } else { Side::Right })
            .collect();
        let named: Vec<Side> = limbs.iter().map(named_side).collect();
        let names_decide = named[0] != Side::Centre && named[1] != Side::Centre && named[0] != named[1];
        let sides = if names_decide {
            if named != geometric {
                warnings.push(format!(
                    "the {what} named left/right ('{}', '{}') are on the other sides of a body facing {}",
                    t.name(limbs[0].upper.driver),
                    t.name(limbs[1].upper.driver),
                    axis_name(forward)
                ));
            }
            named
        } else if geometric[0] != geometric[1] {
            geometric
        } else {
            return Err(NotHumanoid(format!("the two {what} are on the same side of the body")));
        };
        for (l, s) in limbs.iter_mut().zip(sides) {
            l.side = s;
        }
        limbs.sort_by_key(|l| l.side != Side::Left);
    }
    // Names that contradict the feet on both pairs mean the feet misled the facing.
    if warnings.len() == 2 {
        forward = -forward;
        warnings =
            vec![format!("the side names say the character faces {}, not where its toes point", axis_name(forward))];
    }
    let left = up.cross(forward);
    let arms: [Limb; 2] = arms.try_into().expect("two arms");
    let legs: [Limb; 2] = legs.try_into().expect("two legs");
    Ok(Body {
        hips,
        chest,
        spine,
        neck,
        head_end,
        arms,
        legs,
        frame: DMat3::from_cols(left, up, forward),
        rest: t.pos,
        warnings,
    })
}

/// `v` snapped to the nearest world axis (perpendicular to `normal`, when given) if within 25
/// degrees of it; else `v` itself.
fn snap(v: DVec3, normal: Option<DVec3>) -> DVec3 {
    let axes = [DVec3::X, DVec3::Y, DVec3::Z, -DVec3::X, -DVec3::Y, -DVec3::Z];
    let best = axes
        .iter()
        .filter(|a| normal.is_none_or(|n| a.dot(n).abs() < 1e-9))
        .max_by(|a, b| a.dot(v).total_cmp(&b.dot(v)))
        .copied();
    match best {
        Some(a) if a.dot(v) >= 25f64.to_radians().cos() => a,
        _ => v,
    }
}

fn axis_name(v: DVec3) -> String {
    for (a, n) in
        [(DVec3::X, "+X"), (DVec3::Y, "+Y"), (DVec3::Z, "+Z"), (-DVec3::X, "-X"), (-DVec3::Y, "-Y"), (-DVec3::Z, "-Z")]
    {
        if a.dot(v) > 1.0 - 1e-9 {
            return n.into();
        }
    }
    format!("({:.2}, {:.2}, {:.2})", v.x, v.y, v.z)
}
