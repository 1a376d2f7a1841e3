//! Bind time: which clip joint drives which rig joint, the rest-pose alignment `C` of each
//! (see the module docs of [`super`]), the character frames, the root and its scale, and the
//! plausibility checks. Everything here runs once per (clip, rig) pair.

use std::collections::{BTreeMap, HashMap};

use glam::{DMat3, DQuat, DVec3};

use super::RetargetOptions;
use super::body::{Body, Segment, label, rest_positions};
use super::names::{Side, body_part};
use crate::error::{Error, Result};
use crate::joint::JointKind;
use crate::skeleton::Skeleton;

/// One driven rig joint: `W = q_M * slerp(Delta_a, Delta_b, w) * q_M^-1 * align * R_r`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Link {
    pub rig: usize,
    pub a: usize,
    pub b: usize,
    pub w: f64,
    /// The rest-pose alignment `C` (world space, rig side).
    pub align: DQuat,
}

pub(super) struct Binding {
    pub links: Vec<Link>,
    pub root: Option<(usize, usize)>,
    pub root_scale: f64,
    /// Source character frame to rig character frame.
    pub frame: DMat3,
    pub method: &'static str,
    pub notes: Vec<String>,
}

/// Whether joint `j` has a rotation of its own to drive (fixed joints and End Sites do not).
pub(super) fn has_rotation(skeleton: &Skeleton, j: usize) -> bool {
    !matches!(skeleton.joint(j).kind, JointKind::Fixed)
}

/// Proportions beyond these ratios (rig over clip, each relative to its leg length) are a
/// warning, and beyond the second an error.
const WARN_RATIO: f64 = 2.5;
const REFUSE_RATIO: f64 = 4.0;

/// Rest alignments above this angle are reported: the shortest arc is ill-defined near 180°.
const LARGE_ALIGN_DEG: f64 = 150.0;

pub(super) fn bind(source: &Skeleton, rig: &Skeleton, options: &RetargetOptions) -> Result<Binding> {
    let src_body = label(source, None);
    let rig_body = label(rig, options.rig_joints.as_deref());
    match (&options.joint_map, &src_body, &rig_body) {
        (Some(map), ..) => {
            let pairs = explicit_pairs(source, rig, map)?;
            paired(
                source,
                rig,
                &pairs,
                src_body.as_ref().ok(),
                rig_body.as_ref().ok(),
                "joint_map",
                Vec::new(),
                options,
            )
        }
        (None, Ok(s), Ok(r)) => structural(source, rig, s, r, options),
        (None, s, r) => {
            let mut notes = Vec::new();
            for (what, b) in [("clip", s), ("rig", r)] {
                if let Err(e) = b {
                    notes.push(format!("the {what} is not a humanoid skeleton ({e}); joints matched by name"));
                }
            }
            let pairs = matched_pairs(source, rig, options.rig_joints.as_deref());
            if pairs.is_empty() {
                return Err(Error::new(
                    "no clip joint matches a rig joint (by structure, name or a common alias); give a joint_map",
                ));
            }
            paired(source, rig, &pairs, s.as_ref().ok(), r.as_ref().ok(), "names", notes, options)
        }
    }
}

/// `M = F_rig * F_clip^T`: the clip's (left, up, forward) onto the rig's.
fn frame_map(src: &Body, rig: &Body) -> DMat3 {
    rig.frame * src.frame.transpose()
}

/// The shortest arc taking the rig's rest bone direction `d_rig` onto the clip's `M * d_src`.
fn alignment(m: &DMat3, d_rig: DVec3, d_src: DVec3, what: &str, notes: &mut Vec<String>) -> DQuat {
    let (a, b) = (d_rig.normalize_or_zero(), (*m * d_src).normalize_or_zero());
    if a == DVec3::ZERO || b == DVec3::ZERO {
        return DQuat::IDENTITY;
    }
    let angle = a.dot(b).clamp(-1.0, 1.0).acos().to_degrees();
    if angle > LARGE_ALIGN_DEG {
        notes.push(format!("the rest poses differ by {angle:.0} degrees at the {what}; its alignment is uncertain"));
    }
    DQuat::from_rotation_arc(a, b).normalize()
}

/// Rig joints in the order links are made, skipping those already driven or without a rotation.
struct Links<'a> {
    rig: &'a Skeleton,
    counted: Option<&'a [bool]>,
    links: Vec<Link>,
    taken: Vec<bool>,
}

impl Links<'_> {
    fn push(&mut self, rig: usize, a: usize, b: usize, w: f64, align: DQuat) {
        if self.taken[rig] || !has_rotation(self.rig, rig) || self.counted.is_some_and(|c| !c[rig]) {
            return;
        }
        self.taken[rig] = true;
        self.links.push(Link { rig, a, b, w, align });
    }

    fn align_of(&self, rig: usize) -> Option<DQuat> {
        self.links.iter().find(|l| l.rig == rig).map(|l| l.align)
    }
}

/// Normalised arc-length positions of the segments' midpoints along a chain.
fn midpoints(segs: &[Segment]) -> Vec<f64> {
    let total: f64 = segs.iter().map(Segment::length).sum();
    let mut acc = 0.0;
    segs.iter()
        .enumerate()
        .map(|(i, s)| {
            let u = if total > 0.0 { (acc + 0.5 * s.length()) / total } else { (i as f64 + 0.5) / segs.len() as f64 };
            acc += s.length();
            u
        })
        .collect()
}

/// The two clip chain drivers bracketing position `u`, and the weight of the second.
fn bracket(src: &[Segment], u_src: &[f64], u: f64) -> (usize, usize, f64) {
    let n = src.len();
    if u <= u_src[0] {
        return (src[0].driver, src[0].driver, 0.0);
    }
    if u >= u_src[n - 1] {
        return (src[n - 1].driver, src[n - 1].driver, 0.0);
    }
    let i = (0..n - 1).find(|&i| u < u_src[i + 1]).unwrap_or(n - 2);
    let w = (u - u_src[i]) / (u_src[i + 1] - u_src[i]);
    (src[i].driver, src[i + 1].driver, w)
}

/// Spine or neck: every rig chain joint follows the clip chain at the same normalised arc
/// length; `leaf` (the head's end) follows the chain's end.
fn chain(links: &mut Links, rig: &[Segment], src: &[Segment], leaf: Option<usize>) {
    let (u_rig, u_src) = (midpoints(rig), midpoints(src));
    for (seg, u) in rig.iter().zip(u_rig) {
        let (a, b, w) = bracket(src, &u_src, u);
        links.push(seg.driver, a, b, w, DQuat::IDENTITY);
    }
    if let Some(leaf) = leaf {
        let (a, b, w) = bracket(src, &u_src, 1.0);
        links.push(leaf, a, b, w, DQuat::IDENTITY);
    }
}

fn structural(source: &Skeleton, rig: &Skeleton, src: &Body, tgt: &Body, options: &RetargetOptions) -> Result<Binding> {
    let m = frame_map(src, tgt);
    let mut notes: Vec<String> = Vec::new();
    notes.extend(src.warnings.iter().map(|w| format!("clip: {w}")));
    notes.extend(tgt.warnings.iter().map(|w| format!("rig: {w}")));
    check_proportions(src, tgt, &mut notes)?;
    let mut links =
        Links { rig, counted: options.rig_joints.as_deref(), links: Vec::new(), taken: vec![false; rig.len()] };
    links.push(tgt.hips, src.hips, src.hips, 0.0, DQuat::IDENTITY);
    links.push(tgt.chest, src.chest, src.chest, 0.0, DQuat::IDENTITY);
    chain(&mut links, &tgt.spine, &src.spine, None);
    chain(&mut links, &tgt.neck, &src.neck, Some(tgt.head_end));
    for side in 0..2 {
        let side_name = if side == 0 { "left" } else { "right" };
        let (ta, sa) = (&tgt.arms[side], &src.arms[side]);
        if let Some(tb) = ta.base.filter(|b| b.driver != tgt.chest) {
            // A collarbone: driven by the clip's (or, without one, the chest), aligned to the
            // clip's chest -> shoulder direction.
            let (driver, dir) = match sa.base {
                Some(sb) => (sb.driver, sb.direction()),
                None => (src.chest, DVec3::ZERO),
            };
            let c = alignment(&m, tb.direction(), dir, &format!("{side_name} collarbone"), &mut notes);
            links.push(tb.driver, driver, driver, 0.0, c);
        }
        let cu =
            alignment(&m, ta.upper.direction(), sa.upper.direction(), &format!("{side_name} upper arm"), &mut notes);
        links.push(ta.upper.driver, sa.upper.driver, sa.upper.driver, 0.0, cu);
        let cl = alignment(&m, ta.lower.direction(), sa.lower.direction(), &format!("{side_name} forearm"), &mut notes);
        links.push(ta.lower.driver, sa.lower.driver, sa.lower.driver, 0.0, cl);
        links.push(ta.end, sa.end, sa.end, 0.0, cl);

        let (tl, sl) = (&tgt.legs[side], &src.legs[side]);
        if let Some(tb) = tl.base.filter(|b| b.driver != tgt.hips) {
            let driver = sl.base.map_or(src.hips, |b| b.driver);
            links.push(tb.driver, driver, driver, 0.0, DQuat::IDENTITY);
        }
        let cu = alignment(&m, tl.upper.direction(), sl.upper.direction(), &format!("{side_name} thigh"), &mut notes);
        links.push(tl.upper.driver, sl.upper.driver, sl.upper.driver, 0.0, cu);
        let cl = alignment(&m, tl.lower.direction(), sl.lower.direction(), &format!("{side_name} shin"), &mut notes);
        links.push(tl.lower.driver, sl.lower.driver, sl.lower.driver, 0.0, cl);
        links.push(tl.end, sl.end, sl.end, 0.0, DQuat::IDENTITY);
        if let (Some(tt), Some(st)) = (tl.toe, sl.toe) {
            links.push(tt, st, st, 0.0, DQuat::IDENTITY);
        }
    }
    // Joints structure does not label (fingers, helpers) pair by identical names, aligned
    // like their nearest driven ancestor.
    let labelled_src: Vec<bool> = (0..source.len()).map(|s| links.links.iter().any(|l| l.a == s || l.b == s)).collect();
    for r in 0..rig.len() {
        if links.taken[r] {
            continue;
        }
        let Some(s) = source.find(&rig.joint(r).name).filter(|&s| !labelled_src[s]) else { continue };
        let mut anc = rig.joint(r).parent;
        let align = loop {
            match anc {
                Some(p) => match links.align_of(p) {
                    Some(c) => break c,
                    None => anc = rig.joint(p).parent,
                },
                None => break DQuat::IDENTITY,
            }
        };
        links.push(r, s, s, 0.0, align);
    }
    let root_scale = tgt.leg_length() / src.leg_length();
    if !(root_scale.is_finite() && root_scale > 0.0) {
        return Err(Error::new("the clip's legs have no length (cannot scale its root motion)"));
    }
    Ok(Binding {
        links: links.links,
        root: Some((src.hips, tgt.hips)),
        root_scale,
        frame: m,
        method: "structure",
        notes,
    })
}

/// Compares limb proportions (each bone over its skeleton's leg length) between the two.
fn check_proportions(src: &Body, tgt: &Body, notes: &mut Vec<String>) -> Result<()> {
    type Measure = fn(&Body, usize) -> f64;
    let measures: [(&str, Measure); 5] = [
        ("upper arm", |b, s| b.arms[s].upper.length()),
        ("forearm", |b, s| b.arms[s].lower.length()),
        ("thigh", |b, s| b.legs[s].upper.length()),
        ("shin", |b, s| b.legs[s].lower.length()),
        ("torso (hips to shoulders)", |b, _| {
            (0.5 * (b.arms[0].upper.from + b.arms[1].upper.from) - b.rest[b.hips]).length()
        }),
    ];
    let (ls, lt) = (src.leg_length(), tgt.leg_length());
    for (what, f) in measures {
        for side in 0..2 {
            let (a, b) = (f(tgt, side) / lt, f(src, side) / ls);
            let q = a / b;
            let side_name = if what.starts_with("torso") {
                String::new()
            } else if side == 0 {
                "left ".into()
            } else {
                "right ".into()
            };
            let msg = format!(
                "the rig's {side_name}{what} is {q:.2}x the clip's, relative to the legs ({a:.3} vs {b:.3} leg lengths)"
            );
            if !(q.is_finite() && (1.0 / REFUSE_RATIO..=REFUSE_RATIO).contains(&q)) {
                return Err(Error::new(format!("implausible mapping: {msg}; give a joint_map if it is meant")));
            }
            if !(1.0 / WARN_RATIO..=WARN_RATIO).contains(&q) {
                notes.push(format!("implausible proportions: {msg}"));
            }
            if what.starts_with("torso") {
                break;
            }
        }
    }
    Ok(())
}

/// What a rig joint is, for the alignment of explicit and name-matched pairs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Role {
    /// Collarbone, upper arm, forearm, thigh or shin: aligned by bone direction.
    Limb,
    /// Inherits its parent's alignment.
    Hand,
    Other,
}

fn role(rig: &Skeleton, body: Option<&Body>, r: usize) -> Role {
    if let Some(b) = body {
        for a in &b.arms {
            if a.base.is_some_and(|s| s.driver == r && r != b.chest) || a.upper.driver == r || a.lower.driver == r {
                return Role::Limb;
            }
            if a.end == r {
                return Role::Hand;
            }
        }
        for l in &b.legs {
            if l.upper.driver == r || l.lower.driver == r {
                return Role::Limb;
            }
        }
    }
    match body_part(&rig.joint(r).name) {
        Some((_, "shoulder" | "upperarm" | "forearm" | "upperleg" | "lowerleg")) => Role::Limb,
        Some((_, "hand")) => Role::Hand,
        _ => Role::Other,
    }
}

/// The mapped joints right below `r` (no mapped joint in between).
fn next_mapped(rig: &Skeleton, r: usize, mapped: &HashMap<usize, usize>) -> Vec<usize> {
    let mut out = Vec::new();
    let mut stack: Vec<usize> = (r + 1..rig.len()).filter(|&c| rig.joint(c).parent == Some(r)).collect();
    while let Some(j) = stack.pop() {
        if mapped.contains_key(&j) {
            out.push(j);
        } else {
            stack.extend((j + 1..rig.len()).filter(|&c| rig.joint(c).parent == Some(j)));
        }
    }
    out
}

/// Links for explicit pairs (or pairs matched by name), aligned where the rig joint is a limb
/// bone with one mapped joint below it.
#[allow(clippy::too_many_arguments)]
fn paired(
    source: &Skeleton,
    rig: &Skeleton,
    pairs: &[(usize, usize)],
    src_body: Option<&Body>,
    rig_body: Option<&Body>,
    method: &'static str,
    mut notes: Vec<String>,
    options: &RetargetOptions,
) -> Result<Binding> {
    let m = match (src_body, rig_body) {
        (Some(s), Some(r)) => frame_map(s, r),
        _ => DMat3::IDENTITY,
    };
    let (ps, pr) = (rest_positions(source), rest_positions(rig));
    let src_of: HashMap<usize, usize> = pairs.iter().map(|&(s, r)| (r, s)).collect();
    let depth = |sk: &Skeleton, mut j: usize| {
        let mut d = 0;
        while let Some(p) = sk.joint(j).parent {
            d += 1;
            j = p;
        }
        d
    };
    let root = pairs.iter().min_by_key(|(s, _)| (depth(source, *s), *s)).copied();
    let root_scale = match (src_body, rig_body) {
        (Some(s), Some(r)) => r.leg_length() / s.leg_length(),
        _ => leg_ratio(source, rig, pairs, root),
    };
    let mut sorted = pairs.to_vec();
    sorted.sort_by_key(|&(_, r)| r);
    let mut links: Vec<Link> = Vec::with_capacity(sorted.len());
    for (s, r) in sorted {
        let field = format!("joint_map.{}", source.joint(s).name);
        let align = match role(rig, rig_body, r) {
            Role::Limb => match next_mapped(rig, r, &src_of).as_slice() {
                [n] => {
                    let (d_rig, d_src) = (pr[*n] - pr[r], ps[src_of[n]] - ps[s]);
                    let q = d_rig.length() / d_src.length() / root_scale;
                    if d_rig.length() > 1e-12 && d_src.length() > 1e-12 {
                        let msg = format!(
                            "rig bone '{}' -> '{}' is {q:.2}x the length of clip bone '{}' -> '{}' (scaled by the legs)",
                            rig.joint(r).name,
                            rig.joint(*n).name,
                            source.joint(s).name,
                            source.joint(src_of[n]).name
                        );
                        if !(1.0 / REFUSE_RATIO..=REFUSE_RATIO).contains(&q) {
                            return Err(Error::field(field, format!("implausible mapping: {msg}")));
                        }
                        if !(1.0 / WARN_RATIO..=WARN_RATIO).contains(&q) {
                            notes.push(format!("implausible proportions: {msg}"));
                        }
                    }
                    alignment(&m, d_rig, d_src, &format!("joint '{}'", rig.joint(r).name), &mut notes)
                }
                _ => DQuat::IDENTITY,
            },
            Role::Hand => {
                let mut anc = rig.joint(r).parent;
                loop {
                    match anc {
                        Some(p) if src_of.contains_key(&p) => {
                            break links.iter().find(|l| l.rig == p).map_or(DQuat::IDENTITY, |l| l.align);
                        }
                        Some(p) => anc = rig.joint(p).parent,
                        None => break DQuat::IDENTITY,
                    }
                }
            }
            Role::Other => DQuat::IDENTITY,
        };
        if options.rig_joints.as_ref().is_some_and(|c| !c[r]) && method == "names" {
            continue;
        }
        links.push(Link { rig: r, a: s, b: s, w: 0.0, align });
    }
    Ok(Binding { links, root, root_scale, frame: m, method, notes })
}

fn explicit_pairs(source: &Skeleton, rig: &Skeleton, map: &BTreeMap<String, String>) -> Result<Vec<(usize, usize)>> {
    let mut pairs = Vec::with_capacity(map.len());
    let mut used = HashMap::new();
    for (from, to) in map {
        let field = format!("joint_map.{from}");
        let s = source.find(from).ok_or_else(|| Error::not_found(&field, format!("the clip has no joint '{from}'")))?;
        let r = rig.find(to).ok_or_else(|| Error::not_found(&field, format!("the rig has no joint '{to}'")))?;
        if let Some(other) = used.insert(r, from) {
            return Err(Error::field(field, format!("rig joint '{to}' is already driven by clip joint '{other}'")));
        }
        pairs.push((s, r));
    }
    Ok(pairs)
}

/// Pairs by exact name first, then by body part where both sides name it exactly once.
fn matched_pairs(source: &Skeleton, rig: &Skeleton, counted: Option<&[bool]>) -> Vec<(usize, usize)> {
    let counts = |r: usize| counted.is_none_or(|c| c[r]);
    let mut rig_parts: HashMap<(Side, &'static str), Vec<usize>> = HashMap::new();
    for (r, j) in rig.joints().iter().enumerate() {
        if let Some(key) = body_part(&j.name).filter(|_| counts(r)) {
            rig_parts.entry(key).or_default().push(r);
        }
    }
    let mut src_parts: HashMap<(Side, &'static str), usize> = HashMap::new();
    for j in source.joints() {
        if let Some(key) = body_part(&j.name) {
            *src_parts.entry(key).or_default() += 1;
        }
    }
    let mut taken = vec![false; rig.len()];
    let mut pairs = Vec::new();
    let mut by_part = Vec::new();
    for (s, j) in source.joints().iter().enumerate() {
        if let Some(r) = rig.find(&j.name).filter(|&r| counts(r)) {
            taken[r] = true;
            pairs.push((s, r));
        } else {
            by_part.push(s);
        }
    }
    for s in by_part {
        let Some(key) = body_part(&source.joint(s).name) else { continue };
        if let (Some([r]), Some(1)) = (rig_parts.get(&key).map(Vec::as_slice), src_parts.get(&key))
            && !taken[*r]
        {
            taken[*r] = true;
            pairs.push((s, *r));
        }
    }
    pairs
}

/// Rig leg length over clip leg length (see the module docs).
fn leg_ratio(source: &Skeleton, rig: &Skeleton, pairs: &[(usize, usize)], root: Option<(usize, usize)>) -> f64 {
    let (ps, pr) = (rest_positions(source), rest_positions(rig));
    // Length of the chain from `top` down to `bottom` (a descendant) on one skeleton.
    let chain = |sk: &Skeleton, pos: &[DVec3], top: usize, bottom: usize| -> Option<f64> {
        let (mut j, mut len) = (bottom, 0.0);
        while j != top {
            let p = sk.joint(j).parent?;
            len += (pos[j] - pos[p]).length();
            j = p;
        }
        Some(len)
    };
    let rig_of = |s: usize| pairs.iter().find(|(ps, _)| *ps == s).map(|(_, r)| *r);
    let mut ratios = Vec::new();
    for side in [Side::Left, Side::Right] {
        let find = |part: &str| {
            let s = source.joints().iter().position(|j| body_part(&j.name) == Some((side, part)))?;
            Some((s, rig_of(s)?))
        };
        if let (Some((s_top, r_top)), Some((s_foot, r_foot))) = (find("upperleg"), find("foot"))
            && let (Some(ls), Some(lr)) = (chain(source, &ps, s_top, s_foot), chain(rig, &pr, r_top, r_foot))
            && ls > 1e-12
            && lr > 1e-12
        {
            ratios.push(lr / ls);
        }
    }
    if !ratios.is_empty() {
        return ratios.iter().sum::<f64>() / ratios.len() as f64;
    }
    // No legs: root height above the lowest joint, when both have one.
    let height = |pos: &[DVec3], root: usize| pos[root].y - pos.iter().map(|p| p.y).fold(f64::INFINITY, f64::min);
    match root {
        Some((s, r)) if height(&ps, s) > 1e-12 && height(&pr, r) > 1e-12 => height(&pr, r) / height(&ps, s),
        _ => 1.0,
    }
}
