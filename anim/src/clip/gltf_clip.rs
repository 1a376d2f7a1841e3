//! glTF animations bound to a rig's skeleton (glTF nodes are joints one to one).

use glam::{DQuat, DVec3};

use crate::pose::Pose;
use crate::track::Track;

/// Morph-weight tracks of one node: one scalar track per target, and the rig meshes
/// (primitives of that node's mesh) they drive.
#[derive(Debug, Clone)]
pub struct WeightsChannel {
    pub(crate) meshes: Vec<usize>,
    pub(crate) targets: Vec<Track<f64>>,
}

/// A glTF animation: translation, rotation and scale tracks by joint, and morph weights.
/// Built only by the glTF importer (fields are crate-private), which checks every track and
/// joint index, so sampling needs no checks.
#[derive(Debug, Clone, Default)]
pub struct GltfClip {
    pub(crate) translations: Vec<(usize, Track<DVec3>)>,
    pub(crate) rotations: Vec<(usize, Track<DQuat>)>,
    pub(crate) scales: Vec<(usize, Track<DVec3>)>,
    pub(crate) weights: Vec<WeightsChannel>,
    /// Number of rig meshes (so sampled morph weights can be indexed by mesh).
    pub(crate) mesh_count: usize,
}

/// One animated property of a glTF clip, as `kinetrace inspect` lists it.
#[derive(Debug, Clone, PartialEq)]
pub struct GltfChannelSummary {
    /// The joint (glTF node) it animates, by skeleton index; `None` for morph weights,
    /// which drive `meshes`.
    pub joint: Option<usize>,
    /// The rig meshes a `weights` channel drives (empty for the other properties).
    pub meshes: Vec<usize>,
    /// `translation`, `rotation`, `scale` or `weights` (glTF's `target.path`).
    pub property: &'static str,
    /// Keys of the channel (for `weights`: of its first morph target's track).
    pub keys: usize,
    /// How values between keys are computed.
    pub interpolation: crate::track::Interpolation,
}

impl GltfClip {
    /// Every animated property, in the order translation, rotation, scale, weights.
    pub fn channel_summaries(&self) -> Vec<GltfChannelSummary> {
        fn of<T: crate::track::Animatable>(joint: usize, property: &'static str, t: &Track<T>) -> GltfChannelSummary {
            GltfChannelSummary {
                joint: Some(joint),
                meshes: Vec::new(),
                property,
                keys: t.times().len(),
                interpolation: t.interpolation(),
            }
        }
        let mut out: Vec<GltfChannelSummary> = Vec::new();
        out.extend(self.translations.iter().map(|(j, t)| of(*j, "translation", t)));
        out.extend(self.rotations.iter().map(|(j, t)| of(*j, "rotation", t)));
        out.extend(self.scales.iter().map(|(j, t)| of(*j, "scale", t)));
        out.extend(self.weights.iter().filter_map(|w| {
            let t = w.targets.first()?;
            Some(GltfChannelSummary {
                joint: None,
                meshes: w.meshes.clone(),
                property: "weights",
                keys: t.times().len(),
                interpolation: t.interpolation(),
            })
        }));
        out
    }

    /// From the earliest first key to the latest last key over all channels.
    pub fn time_range(&self) -> (f64, f64) {
        let mut range = (f64::INFINITY, f64::NEG_INFINITY);
        let mut widen = |s: f64, e: f64| {
            range.0 = range.0.min(s);
            range.1 = range.1.max(e);
        };
        self.translations.iter().for_each(|(_, t)| widen(t.start(), t.end()));
        self.rotations.iter().for_each(|(_, t)| widen(t.start(), t.end()));
        self.scales.iter().for_each(|(_, t)| widen(t.start(), t.end()));
        self.weights.iter().flat_map(|w| &w.targets).for_each(|t| widen(t.start(), t.end()));
        if range.0 > range.1 { (0.0, 0.0) } else { range }
    }

    /// Overrides the animated properties of each targeted node; the rest keep their rest
    /// values (glTF: an animation channel replaces the node's property).
    pub fn sample(&self, time: f64, pose: &mut Pose) {
        for (j, t) in &self.translations {
            pose.local[*j].translation = t.sample(time);
        }
        for (j, t) in &self.rotations {
            // As stored at keys, the spec's slerp between them, normalised after CUBICSPLINE
            // (see `Animatable for DQuat`); the loader has checked the keys are near unit.
            pose.local[*j].rotation = t.sample(time);
        }
        for (j, t) in &self.scales {
            pose.local[*j].scale = t.sample(time);
        }
        if !self.weights.is_empty() {
            pose.morph_weights.resize(self.mesh_count, Vec::new());
            for w in &self.weights {
                let values: Vec<f32> = w.targets.iter().map(|t| t.sample(time) as f32).collect();
                for &m in &w.meshes {
                    pose.morph_weights[m] = values.clone();
                }
            }
        }
    }
}
