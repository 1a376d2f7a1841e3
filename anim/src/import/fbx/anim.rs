//! FBX animation stacks as the rig's embedded clips, by stack name.
//!
//! Each stack is sampled with ufbx's evaluator (`ufbx::evaluate_transform` per node and
//! `evaluate_blend_weight` per blend channel) at every frame of the file's frame rate from
//! the stack's start to its end, and stored as linear translation/scale and slerped rotation
//! keys. Why sample instead of converting curves: an FBX node's local transform is a function
//! of up to nine curves per property through pre/post rotation, rotation order (six Euler
//! orders, each curve interpolated in Euler angles, not as a rotation), pivots, offsets and
//! blended layers (additive, override, weights), which no translation-rotation-scale track
//! can represent key for key. ufbx's evaluator is the reference reading of all of that (its
//! authors test it against Autodesk's SDK on thousands of files); sampling it at the frame
//! rate the animator keyed in is exact at every frame, and between frames differs only by the
//! interpolation of the resulting transforms (what game engines' FBX importers also do).
//!
//! A node whose sampled transform equals its rest transform at every frame gets no track;
//! blend channel weights are tracks only where they change.

use std::collections::HashMap;

use glam::{DQuat, DVec3};

use super::mesh::ReadMesh;
use super::skeleton::{NodeTree, transform};
use crate::clip::Clip;
use crate::clip::gltf_clip::{GltfClip, WeightsChannel};
use crate::error::{Error, Result};
use crate::rig::NamedClip;
use crate::track::{Interpolation, Track};

/// Most samples (frames times animated nodes) over all stacks of one file: a longer
/// animation is not a character clip but a broken or hostile time range.
pub const MAX_SAMPLES: usize = 20_000_000;

/// The frame rate used when the file's is missing or absurd.
const FALLBACK_FPS: f64 = 30.0;

/// The frame rate stacks are sampled at: the file's, when it is a rate.
pub fn frame_rate(scene: &ufbx::Scene) -> f64 {
    let fps = scene.settings.frames_per_second;
    if fps.is_finite() && (1.0..=1000.0).contains(&fps) { fps } else { FALLBACK_FPS }
}

/// The sample times of a stack: every frame from its start to its end (both included).
fn sample_times(stack: &ufbx::AnimStack, fps: f64) -> Result<Vec<f64>> {
    let (begin, end) = (stack.time_begin, stack.time_end.max(stack.time_begin));
    if !begin.is_finite() || !end.is_finite() {
        return Err(Error::new(format!("animation stack '{}' has a non-finite time range", stack.element.name)));
    }
    let frames = ((end - begin) * fps).round();
    if frames > MAX_SAMPLES as f64 {
        return Err(Error::new(format!(
            "animation stack '{}' spans {:.0} frames ({begin} s to {end} s); at most {MAX_SAMPLES} are supported",
            stack.element.name, frames
        )));
    }
    let n = frames as usize;
    let mut times: Vec<f64> = (0..=n).map(|i| begin + i as f64 / fps).collect();
    if let Some(last) = times.last_mut() {
        *last = last.min(end).max(begin);
    }
    times.dedup_by(|a, b| *a <= *b);
    Ok(times)
}

/// Every animation stack of the scene as a clip of the rig.
pub(crate) fn read_stacks(scene: &ufbx::Scene, tree: &NodeTree, meshes: &[ReadMesh]) -> Result<Vec<NamedClip>> {
    let fps = frame_rate(scene);
    let joints = tree.skeleton.len();
    let total: usize = scene
        .anim_stacks
        .iter()
        .map(|s| (((s.time_end - s.time_begin).max(0.0) * fps).min(1e12) as usize + 1).saturating_mul(joints))
        .fold(0usize, usize::saturating_add);
    if total > MAX_SAMPLES {
        return Err(Error::new(format!(
            "its animation stacks need {total} samples ({joints} nodes at {fps} frames per second); at most {MAX_SAMPLES} are supported"
        )));
    }
    // Blend channels by typed_id, and which rig meshes each mesh node's parts are.
    let mut parts_of_node: HashMap<usize, (Vec<usize>, Vec<usize>)> = HashMap::new();
    for (i, m) in meshes.iter().enumerate() {
        let entry = parts_of_node.entry(m.node).or_insert_with(|| (Vec::new(), m.channels.clone()));
        entry.0.push(i);
    }
    let mut nodes_with_channels: Vec<_> = parts_of_node.into_iter().filter(|(_, (_, ch))| !ch.is_empty()).collect();
    nodes_with_channels.sort_by_key(|(node, _)| *node);

    let mut out = Vec::with_capacity(scene.anim_stacks.len());
    for (si, stack) in scene.anim_stacks.iter().enumerate() {
        let name = if stack.element.name.is_empty() { format!("stack_{si}") } else { stack.element.name.to_string() };
        let times = sample_times(stack, fps)?;
        let anim = &stack.anim;
        let mut clip = GltfClip { mesh_count: meshes.len(), ..Default::default() };
        for (joint, &id) in tree.node_of_joint.iter().enumerate() {
            let node = &scene.nodes[id];
            let rest = tree.skeleton.joint(joint).rest;
            let mut t = Vec::with_capacity(times.len());
            let mut r: Vec<DQuat> = Vec::with_capacity(times.len());
            let mut s = Vec::with_capacity(times.len());
            for &time in &times {
                let x = transform(&ufbx::evaluate_transform(anim, node, time));
                if !x.is_finite() {
                    return Err(Error::new(format!(
                        "animation stack '{name}': node '{}' has a non-finite transform at {time} s",
                        node.element.name
                    )));
                }
                // Keep consecutive keys in one hemisphere so slerp takes the short way.
                let q = x.rotation.normalize();
                let q = match r.last() {
                    Some(p) if p.dot(q) < 0.0 => -q,
                    _ => q,
                };
                t.push(x.translation);
                r.push(q);
                s.push(x.scale);
            }
            let differs_v = |v: &[DVec3], rest: DVec3| v.iter().any(|x| (*x - rest).abs().max_element() > 1e-12);
            if differs_v(&t, rest.translation) {
                clip.translations.push((joint, Track::new(times.clone(), t, Vec::new(), Interpolation::Linear)?));
            }
            if r.iter().any(|q| q.dot(rest.rotation).abs() < 1.0 - 1e-12) {
                clip.rotations.push((joint, Track::new(times.clone(), r, Vec::new(), Interpolation::Linear)?));
            }
            if differs_v(&s, rest.scale) {
                clip.scales.push((joint, Track::new(times.clone(), s, Vec::new(), Interpolation::Linear)?));
            }
        }
        for (_, (parts, channels)) in &nodes_with_channels {
            let mut targets = Vec::with_capacity(channels.len());
            let mut animated = false;
            for &ch in channels {
                let Some(channel) = scene.blend_channels.get(ch) else { continue };
                let w: Vec<f64> = times.iter().map(|&t| ufbx::evaluate_blend_weight(anim, channel, t)).collect();
                if w.iter().any(|x| !x.is_finite()) {
                    return Err(Error::new(format!(
                        "animation stack '{name}': blend channel '{}' has a non-finite weight",
                        channel.element.name
                    )));
                }
                animated |= w.iter().any(|x| (x - channel.weight).abs() > 1e-9);
                targets.push(Track::new(times.clone(), w, Vec::new(), Interpolation::Linear)?);
            }
            if animated && targets.len() == channels.len() {
                clip.weights.push(WeightsChannel { meshes: parts.clone(), targets });
            }
        }
        out.push(NamedClip { name, clip: Clip::Gltf(clip) });
    }
    Ok(out)
}
