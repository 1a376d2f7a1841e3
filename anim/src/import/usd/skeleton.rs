//! A `Skeleton` prim as kinetrace joints.
//!
//! Joint 0 is the Skeleton prim itself: its rest transform is the Skeleton's local-to-world
//! transform followed by the stage's unit and axis conversion ([`super::units`]), so every
//! USD joint below it is in the Skeleton's own space, as UsdSkel defines joint transforms.
//! The USD joints follow in their `joints` order (UsdSkel requires parents before children);
//! a joint's parent is the joint whose path is its path's parent (`A/B` is the child of `A`,
//! UsdSkelTopology), and a joint without one is a child of joint 0. Names are the last path
//! element, made unique. Rest transforms are `restTransforms`, or, where it is not authored,
//! the local transforms `bindTransforms` imply (UsdSkel's fallback).

use std::collections::HashMap;

use glam::{DAffine3, DMat4};
use openusd::schemas::skel;
use openusd::usd::Stage;

use super::values::{matrices, tokens, usd_err};
use crate::error::{Error, Result};
use crate::joint::JointKind;
use crate::skeleton::{Joint, uniquify_names};
use crate::transform::Transform;

/// The most joints one Skeleton may have (UsdSkel's jointIndices are ints; this bounds the
/// work a file can ask for).
const MAX_JOINTS: usize = 65_535;

/// A Skeleton prim read as kinetrace joints (see the module docs).
pub(crate) struct UsdSkeleton {
    /// The kinetrace joints: joint 0 the Skeleton prim, then one per USD joint.
    pub(crate) joints: Vec<Joint>,
    /// The USD joint paths (tokens), in order; joint `i` is kinetrace joint `i + 1`.
    pub(crate) paths: Vec<String>,
    /// Joint path -> index into `paths`.
    pub(crate) index: HashMap<String, usize>,
    /// World-space (kinetrace's) bind matrix of each USD joint: the root's world times
    /// `bindTransforms[i]`.
    pub(crate) bind_world: Vec<DMat4>,
}

/// An affine from a 4x4 matrix whose last row must be (0, 0, 0, 1).
pub(crate) fn affine(m: &DMat4, what: &str) -> Result<DAffine3> {
    let row = m.row(3);
    if (row - glam::DVec4::W).abs().max_element() > 1e-9 || !m.is_finite() {
        return Err(Error::new(format!("{what} is not a finite affine transform (last column {row})")));
    }
    Ok(DAffine3::from_mat4(*m))
}

/// Reads the Skeleton at `path`; `root_world` is the Skeleton prim's local-to-world in
/// kinetrace's space (conversion included), `name` the name of joint 0.
pub(crate) fn read_skeleton(stage: &Stage, path: &str, root_world: DMat4, name: &str) -> Result<UsdSkeleton> {
    let at = |m: &str| Error::new(format!("Skeleton {path}: {m}"));
    let skel = skel::Skeleton::get(stage, path)
        .map_err(|e| usd_err(&format!("Skeleton {path}"), e))?
        .ok_or_else(|| at("is not a Skeleton prim"))?;
    let paths = tokens(&skel.joints_attr())?.unwrap_or_default();
    if paths.len() > MAX_JOINTS {
        return Err(at(&format!("has {} joints, more than {MAX_JOINTS}", paths.len())));
    }
    let mut index = HashMap::with_capacity(paths.len());
    for (i, p) in paths.iter().enumerate() {
        if p.is_empty() || p.starts_with('/') || p.split('/').any(str::is_empty) {
            return Err(at(&format!("joint {i} '{p}' is not a relative path like 'Hips/Spine'")));
        }
        if index.insert(p.clone(), i).is_some() {
            return Err(at(&format!("joint '{p}' is listed twice")));
        }
    }
    let n = paths.len();
    let bind = matrices(&skel.bind_transforms_attr())?;
    let rest = matrices(&skel.rest_transforms_attr())?;
    for (what, m) in [("bindTransforms", &bind), ("restTransforms", &rest)] {
        if let Some(m) = m
            && m.len() != n
        {
            return Err(at(&format!("has {} {what} for {n} joints", m.len())));
        }
    }
    let mut parents: Vec<Option<usize>> = Vec::with_capacity(n);
    for (i, p) in paths.iter().enumerate() {
        let parent = p.rsplit_once('/').and_then(|(head, _)| index.get(head).copied());
        if let Some(pi) = parent
            && pi >= i
        {
            return Err(at(&format!(
                "joint {i} '{p}' is listed before its parent '{}' (UsdSkel requires parents first)",
                paths[pi]
            )));
        }
        parents.push(parent);
    }
    let bind_skel: Vec<DMat4> = match &bind {
        Some(b) => b.clone(),
        None => {
            // Without bind transforms the rest pose is the bind pose.
            let rest = rest.as_ref().ok_or_else(|| at("has neither bindTransforms nor restTransforms"))?;
            let mut world: Vec<DMat4> = Vec::with_capacity(n);
            for i in 0..n {
                let w = parents[i].map_or(rest[i], |p| world[p] * rest[i]);
                world.push(w);
            }
            world
        }
    };
    let rest_local: Vec<DMat4> = match &rest {
        Some(r) => r.clone(),
        None => (0..n)
            .map(|i| match parents[i] {
                Some(p) => bind_skel[p].inverse() * bind_skel[i],
                None => bind_skel[i],
            })
            .collect(),
    };
    let mut names: Vec<String> = std::iter::once(name.to_string())
        .chain(paths.iter().map(|p| p.rsplit('/').next().unwrap_or(p).to_string()))
        .collect();
    uniquify_names(&mut names);
    let root_affine = affine(&root_world, &format!("the transform of Skeleton {path}"))?;
    let mut joints = Vec::with_capacity(n + 1);
    joints.push(Joint {
        name: names[0].clone(),
        parent: None,
        rest: Transform::from_affine(&root_affine),
        kind: JointKind::Free,
    });
    for i in 0..n {
        let local = affine(&rest_local[i], &format!("Skeleton {path}: the rest transform of joint '{}'", paths[i]))?;
        let rest = Transform::from_affine(&local);
        if !rest.is_finite() {
            return Err(at(&format!("joint '{}' has a non-finite rest transform", paths[i])));
        }
        joints.push(Joint {
            name: names[i + 1].clone(),
            parent: Some(parents[i].map_or(0, |p| p + 1)),
            rest,
            kind: JointKind::Free,
        });
    }
    let bind_world = bind_skel.iter().map(|b| root_world * *b).collect();
    Ok(UsdSkeleton { joints, paths, index, bind_world })
}
