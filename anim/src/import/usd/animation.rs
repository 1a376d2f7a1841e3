//! `SkelAnimation` prims as clips of the rig.
//!
//! A SkelAnimation holds, per time sample, arrays of joint-local translations, rotations
//! (quatf) and scales for its own `joints` order, and `blendShapeWeights` for its
//! `blendShapes` order. Each becomes a clip that animates the skeleton's joints it names
//! (matched by joint path; joints it does not name keep their rest transforms, UsdSkel's
//! rule) and the morph targets of the meshes that name its blend shapes.
//!
//! Values are taken at the union of the attributes' time samples through openusd's
//! `SkelAnimQuery` (which interpolates linearly, rotations by slerp, as UsdSkel does); the
//! clip interpolates linearly (slerp for rotations) between them, so it equals the stage at
//! every time. A clip's time in seconds is `(timeCode - startTimeCode) / timeCodesPerSecond`.
//! Like UsdSkel (`UsdSkelAnimQuery::ComputeJointLocalTransforms`), joint transforms need
//! both translations and rotations; scales default to one.

use glam::{DQuat, DVec3};
use openusd::schemas::skel::SkelAnimQuery;
use openusd::usd::{Stage, TimeCode};

use super::skeleton::UsdSkeleton;
use super::values::{dvec3, quat, sdf_path, usd_err};
use crate::clip::gltf_clip::{GltfClip, WeightsChannel};
use crate::error::{Error, Result};
use crate::track::{Interpolation, Track};

/// The most time samples one animation may have.
const MAX_SAMPLES: usize = 1 << 20;

/// How a stage's time codes become seconds.
#[derive(Debug, Clone, Copy)]
pub(crate) struct StageTime {
    /// `timeCodesPerSecond` (else `framesPerSecond`, else 24).
    pub(crate) codes_per_second: f64,
    /// `startTimeCode` (0 when unauthored).
    pub(crate) start: f64,
}

/// Reads the SkelAnimation at `path` as a clip of a rig with `skeleton` and meshes whose
/// blend shape names are `mesh_shapes` (by rig mesh index).
pub(crate) fn read_animation(
    stage: &Stage,
    path: &str,
    skeleton: Option<&UsdSkeleton>,
    mesh_shapes: &[Vec<String>],
    time: StageTime,
    warnings: &mut Vec<String>,
) -> Result<GltfClip> {
    let at = |m: String| Error::new(format!("SkelAnimation {path}: {m}"));
    let query = SkelAnimQuery::new(stage, sdf_path(path)?)
        .map_err(|e| usd_err(&format!("SkelAnimation {path}"), e))?
        .ok_or_else(|| at("has neither joints nor blendShapes".into()))?;
    let prim = stage.prim(path);
    let mut times: Vec<f64> = Vec::new();
    let mut sampled = |name: &str| -> Result<bool> {
        let attr = prim.attribute(name);
        let t = attr.time_sample_times().map_err(|e| usd_err(&format!("{path}.{name}"), e))?;
        let authored = attr.get_at::<openusd::sdf::Value>(TimeCode::EARLIEST).ok().flatten().is_some();
        for s in t {
            if !s.is_finite() {
                return Err(at(format!("{name} has a time sample at {s}")));
            }
            times.push(s);
        }
        Ok(authored)
    };
    let has_t = sampled("translations")?;
    let has_r = sampled("rotations")?;
    sampled("scales")?;
    let has_w = sampled("blendShapeWeights")?;
    times.sort_by(f64::total_cmp);
    times.dedup();
    if times.len() > MAX_SAMPLES {
        return Err(at(format!("has {} time samples, more than {MAX_SAMPLES}", times.len())));
    }
    let codes: Vec<f64> = if times.is_empty() { vec![time.start] } else { times };
    let seconds: Vec<f64> = codes.iter().map(|c| (c - time.start) / time.codes_per_second).collect();
    let mut clip = GltfClip { mesh_count: mesh_shapes.len(), ..Default::default() };

    if let Some(skel) = skeleton
        && !query.joint_order().is_empty()
    {
        if !(has_t && has_r) {
            warnings.push(format!(
                "SkelAnimation {path} lacks {}; like UsdSkel, its joint transforms are not used",
                if has_t { "rotations" } else { "translations" }
            ));
        } else {
            let targets: Vec<Option<usize>> =
                query.joint_order().iter().map(|j| skel.index.get(j).map(|i| i + 1)).collect();
            let unknown = targets.iter().filter(|t| t.is_none()).count();
            if unknown > 0 {
                warnings
                    .push(format!("SkelAnimation {path}: {unknown} of its joints are not in the Skeleton; ignored"));
            }
            let n = targets.len();
            let mut tr: Vec<Vec<DVec3>> = vec![Vec::with_capacity(codes.len()); n];
            let mut ro: Vec<Vec<DQuat>> = vec![Vec::with_capacity(codes.len()); n];
            let mut sc: Vec<Vec<DVec3>> = vec![Vec::with_capacity(codes.len()); n];
            for &c in &codes {
                let (t, r, s) = query
                    .compute_joint_local_transform_components(stage, TimeCode::new(c))
                    .map_err(|e| usd_err(&format!("SkelAnimation {path} at time {c}"), e))?;
                for j in 0..n {
                    let q = quat(&r[j]);
                    let len = q.length();
                    if !q.is_finite() || len < 1e-6 {
                        return Err(at(format!("joint '{}' has rotation {q} at time {c}", query.joint_order()[j])));
                    }
                    tr[j].push(dvec3(&t[j]));
                    ro[j].push(q / len);
                    sc[j].push(dvec3(&s[j]));
                }
            }
            for (j, target) in targets.iter().enumerate() {
                let Some(joint) = *target else { continue };
                let track = |v| Track::new(seconds.clone(), v, Vec::new(), Interpolation::Linear);
                clip.translations.push((joint, track(std::mem::take(&mut tr[j]))?));
                clip.rotations.push((
                    joint,
                    Track::new(seconds.clone(), std::mem::take(&mut ro[j]), Vec::new(), Interpolation::Linear)?,
                ));
                clip.scales.push((joint, track(std::mem::take(&mut sc[j]))?));
            }
        }
    }

    let order = query.blend_shape_order();
    if has_w && !order.is_empty() {
        let mut weights: Vec<Vec<f64>> = vec![Vec::with_capacity(codes.len()); order.len()];
        for &c in &codes {
            let w = query
                .compute_blend_shape_weights(stage, TimeCode::new(c))
                .map_err(|e| usd_err(&format!("SkelAnimation {path} blendShapeWeights at {c}"), e))?;
            for (k, v) in w.iter().enumerate().take(order.len()) {
                weights[k].push(f64::from(*v));
            }
        }
        for (m, shapes) in mesh_shapes.iter().enumerate() {
            if shapes.is_empty() {
                continue;
            }
            let targets = shapes
                .iter()
                .map(|name| {
                    let values = match order.iter().position(|o| o == name) {
                        Some(k) => weights[k].clone(),
                        None => vec![0.0; seconds.len()],
                    };
                    Track::new(seconds.clone(), values, Vec::new(), Interpolation::Linear)
                })
                .collect::<Result<Vec<_>>>()?;
            clip.weights.push(WeightsChannel { meshes: vec![m], targets });
        }
    }
    Ok(clip)
}
